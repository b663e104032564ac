"""End-to-end wall time of ``hqp-caging run`` against its own mission loop.

Runs the command as a new user would (a fresh interpreter each time, default
mission, into a temporary directory) and prints, per repeat, the process's
wall time, the mission loop's wall time (``wall_s`` of its summary) and their
ratio ``run_over_loop`` (1.0 would mean importing, building the world and
writing the outputs cost nothing).

Usage::

    PYTHONPATH=. python experiments/run_overhead.py [--repeats 3] [--json FILE]

This is a benchmark, not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def one_run(extra: list[str]) -> tuple[float, float]:
    """(process wall time, mission loop wall time) of one ``hqp-caging run`` [s]."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "hqp_caging", "run", "--out", str(out), *extra],
            check=True,
            stdout=subprocess.DEVNULL,
            env=dict(os.environ),
        )
        wall = time.perf_counter() - t0
        loop = float(json.loads((out / "summary.json").read_text())["wall_s"])
    return wall, loop


def main() -> None:
    """Print the measurement (and write it as JSON with ``--json``)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--controller", choices=("nsb", "hqp"), default=None)
    args = parser.parse_args()
    extra = ["--controller", args.controller] if args.controller else []
    one_run(extra)  # warm the compiled-code cache and the file system
    rows = [one_run(extra) for _ in range(max(1, args.repeats))]
    ratios = [w / lp for w, lp in rows]
    for w, lp in rows:
        print(f"run {w:.2f} s, mission loop {lp:.2f} s, run_over_loop {w / lp:.2f}")
    med = statistics.median(ratios)
    print(f"run_over_loop median {med:.2f}")
    if args.json is not None:
        args.json.write_text(
            json.dumps(
                {"runs": [{"run_s": w, "loop_s": lp} for w, lp in rows], "run_over_loop": med},
                indent=2,
            )
            + "\n"
        )
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
