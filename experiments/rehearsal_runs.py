"""Repeat the software-in-the-loop rehearsal and tabulate its outcomes.

Each run is ``hqp-caging rehearse`` (vehicle simulator + two boat nodes, three
processes on UDP 127.0.0.1) on the given scenario (default: the built-in one,
with rope and object); the rehearsal is not bit-for-bit repeatable (the
processes share the wall clock), so the same command is run several times.
Prints one line per run and a table per controller: successes, captures,
object lost, mission time [s, simulated] and wall time [s] of the whole
rehearsal.

Usage: ``python experiments/rehearsal_runs.py [--hqp 6] [--nsb 3] [--speedup 10]
[--scenario FILE] [--out DIR]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from boats.rehearse import RehearsalOptions, rehearse


def run(scenario: Path | None, out: Path, controller: str, speedup: float) -> dict[str, Any]:
    """One rehearsal; the summary's key figures and the wall time [s]."""
    t0 = time.monotonic()
    res = rehearse(scenario, out, RehearsalOptions(speedup=speedup, controller=controller))
    s = res.summary
    return {
        "controller": controller,
        "success": bool(s.success),
        "captured": bool(s.captured),
        "lost": bool(s.lost),
        "crossed": bool(s.crossed),
        "duration_s": float(s.duration_s),
        "object_goal_m": s.object.object_goal_distance_m if s.object else float("nan"),
        "stop_reason": str(s.stop_reason),
        "wall_s": time.monotonic() - t0,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hqp", type=int, default=6, help="HQP rehearsals")
    ap.add_argument("--nsb", type=int, default=3, help="NSB rehearsals")
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--scenario", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=Path("out/rehearsal_runs"))
    args = ap.parse_args(argv)
    rows: list[dict[str, Any]] = []
    plan = [("hqp", k) for k in range(args.hqp)] + [("nsb", k) for k in range(args.nsb)]
    for i, (controller, k) in enumerate(plan, 1):
        row = run(args.scenario, args.out / f"{controller}-{k}", controller, args.speedup)
        rows.append(row)
        print(
            f"[{i}/{len(plan)}] {controller} run {k}: success={row['success']} "
            f"captured={row['captured']} lost={row['lost']} crossed={row['crossed']} "
            f"mission {row['duration_s']:.0f} s, object {row['object_goal_m']:.2f} m from goal, "
            f"wall {row['wall_s']:.0f} s ({row['stop_reason']})",
            flush=True,
        )
    print(f"\nrehearsals at {args.speedup:g}x, scenario {args.scenario or 'built-in'}")
    print("| controller | runs | success | captured | lost | mission [s] | wall [s] |")
    print("|---|---:|---:|---:|---:|---|---|")
    for controller in ("hqp", "nsb"):
        sel = [r for r in rows if r["controller"] == controller]
        if not sel:
            continue
        dur = [r["duration_s"] for r in sel]
        wall = [r["wall_s"] for r in sel]
        print(
            f"| {controller} | {len(sel)} | {sum(r['success'] for r in sel)} | "
            f"{sum(r['captured'] for r in sel)} | {sum(r['lost'] for r in sel)} | "
            f"{min(dur):.0f}-{max(dur):.0f} (median {statistics.median(dur):.0f}) | "
            f"{min(wall):.0f}-{max(wall):.0f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
