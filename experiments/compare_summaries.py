"""Compare two missions' ``summary.json`` files, leaving out the wall-clock keys.

Speed work must not change what a mission does: this prints ``IDENTICAL``
when the two summaries agree in every key that is not a timing (keys
containing ``_us``, ``wall``, ``realtime`` or ``real_time``: the merge and
tick times, wall seconds, real-time factors), and one ``DIFF key: a != b``
line per differing key otherwise (exit status 1).

Usage: ``python experiments/compare_summaries.py A/summary.json B/summary.json``
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

#: Substrings of the keys that hold wall-clock measurements.
TIMING_MARKERS = ("_us", "wall", "realtime", "real_time")


def without_timing(value: object) -> object:
    """``value`` with every dictionary key that holds a timing removed, recursively."""
    if isinstance(value, dict):
        return {
            k: without_timing(v)
            for k, v in value.items()
            if not any(m in str(k) for m in TIMING_MARKERS)
        }
    if isinstance(value, list):
        return [without_timing(v) for v in value]
    return value


def differences(a: object, b: object, path: str = "") -> list[str]:
    """One line per differing leaf of ``a`` and ``b`` (dotted key path)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b), key=str):
            out += differences(a.get(k), b.get(k), f"{path}.{k}" if path else str(k))
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in differences(x, y, f"{path}[{i}]")
        ]
    return [] if a == b else [f"DIFF {path}: {str(a)[:120]} != {str(b)[:120]}"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path, help="first summary.json")
    ap.add_argument("b", type=Path, help="second summary.json")
    args = ap.parse_args(argv)
    try:
        a, b = (without_timing(json.loads(p.read_text(encoding="utf-8"))) for p in (args.a, args.b))
    except (OSError, json.JSONDecodeError) as exc:
        print(f"compare_summaries: error: {exc}", file=sys.stderr)
        return 2
    lines = differences(a, b)
    print("\n".join(lines) if lines else "IDENTICAL")
    return 1 if lines else 0


if __name__ == "__main__":
    raise SystemExit(main())
