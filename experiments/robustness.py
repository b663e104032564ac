"""Robustness of the mission on scenarios it was not tuned on (issue: mission end to end).

A seeded set of scenarios: targets in every direction from the start (behind
the boats included, which forces a turn), start distances 9-19 m, currents
up to 0.2 m/s from any direction, wind up to 3 m/s, 30 % message loss with
0.5 s latency. Each scenario runs with HQP and with NSB; the script prints the
success table and the failures with their reasons, and writes
``out/robustness/results.csv``.

Usage: ``python experiments/robustness.py [N] [SEED] [--jobs J]``
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from hqp_caging.mission import run_mission
from hqp_caging.scenario import Scenario, parse_scenario


def robustness_scenarios(n: int, seed: int) -> list[Scenario]:
    """``n`` seeded scenarios of the robustness set (see module docstring)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        heading = float(rng.uniform(0.0, 360.0))  # compass [deg]
        yaw = math.radians(90.0 - heading)
        sep = float(rng.uniform(9.0, 19.0))
        right = (math.sin(yaw), -math.cos(yaw))  # starboard side of the heading
        bearing = yaw + 2.0 * math.pi * k / n + float(rng.uniform(-0.1, 0.1))
        reach = float(rng.uniform(25.0, 45.0))
        target = (reach * math.cos(bearing), reach * math.sin(bearing))
        gdir = float(rng.uniform(-math.pi, math.pi))
        glen = float(rng.uniform(30.0, 50.0))
        goal = (target[0] + glen * math.cos(gdir), target[1] + glen * math.sin(gdir))
        cur = float(rng.uniform(0.0, 0.2))
        cdir = float(rng.uniform(-math.pi, math.pi))
        wind = float(rng.uniform(0.0, 3.0))
        wdir = float(rng.uniform(-math.pi, math.pi))
        out.append(
            parse_scenario(
                {
                    "port": {
                        "x": -0.5 * sep * right[0],
                        "y": -0.5 * sep * right[1],
                        "heading_deg": heading,
                    },
                    "starboard": {
                        "x": 0.5 * sep * right[0],
                        "y": 0.5 * sep * right[1],
                        "heading_deg": heading,
                    },
                    "target": {"x": target[0], "y": target[1]},
                    "goal": {"x": goal[0], "y": goal[1]},
                    "environment": {
                        "current": [cur * math.cos(cdir), cur * math.sin(cdir)],
                        "wind": [wind * math.cos(wdir), wind * math.sin(wdir)],
                    },
                    "link": {"loss": 0.3, "latency_s": 0.5, "jitter_s": 0.1},
                    "mission": {"duration_s": 900.0},
                },
                name=f"robust-{seed}-{k:03d}",
            )
        )
    return out


def _run(args: tuple[Scenario, str, int]) -> dict[str, Any]:
    scn, controller, seed = args
    s = run_mission(scn, controller=controller, seed=seed, progress=None).summary
    port = scn.local(scn.port)
    stbd = scn.local(scn.starboard)
    tgt = scn.local(scn.target)
    mid = ((port[0] + stbd[0]) / 2, (port[1] + stbd[1]) / 2)
    head = math.radians(90.0 - scn.port.heading_deg)
    rel = math.degrees(
        math.remainder(math.atan2(tgt[1] - mid[1], tgt[0] - mid[0]) - head, 2 * math.pi)
    )
    return {
        "scenario": scn.name,
        "controller": controller,
        "target_bearing_deg": round(rel, 1),
        "start_distance_m": round(math.dist(port, stbd), 2),
        "current_mps": round(math.hypot(*scn.environment.current), 3),
        "success": s["success"],
        "captured": s["captured"],
        "delivered": s["delivered"],
        "crossed": s["crossed"],
        "duration_s": s["duration_s"],
        "min_distance_m": round(s["min_distance_m"], 2),
        "max_distance_m": round(s["max_distance_m"], 2),
        "max_speed_mps": round(s["max_speed_mps"], 4),
        "max_backward_speed_mps": round(s["max_backward_speed_mps"], 4),
        "stop_reason": s["stop_reason"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", nargs="?", type=int, default=50)
    ap.add_argument("seed", nargs="?", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--controllers", default="hqp,nsb")
    args = ap.parse_args()
    scenarios = robustness_scenarios(args.n, args.seed)
    work = [(s, c, args.seed) for c in args.controllers.split(",") for s in scenarios]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(_run, work, chunksize=2))
    wall = time.perf_counter() - t0
    out = Path("out/robustness")
    out.mkdir(parents=True, exist_ok=True)
    with (out / "results.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"{len(scenarios)} scenarios x {args.controllers}: {wall:.0f} s wall, {args.jobs} jobs")
    print("| controller | success | crossed | min / max distance [m] | max backward [m/s] |")
    print("|---|---:|---:|---:|---:|")
    for c in args.controllers.split(","):
        rs = [r for r in rows if r["controller"] == c]
        ok = sum(r["success"] for r in rs)
        lo = min(r["min_distance_m"] for r in rs)
        hi = max(r["max_distance_m"] for r in rs)
        back = max(r["max_backward_speed_mps"] for r in rs)
        crossed = sum(r["crossed"] for r in rs)
        print(f"| {c} | {ok}/{len(rs)} | {crossed} | {lo:.1f} / {hi:.1f} | {back:.2f} |")
    for r in rows:
        if not r["success"]:
            print(
                f"  FAIL {r['controller']} {r['scenario']} bearing "
                f"{r['target_bearing_deg']:+.0f} deg, sep {r['start_distance_m']} m, current "
                f"{r['current_mps']} m/s: crossed={r['crossed']} delivered={r['delivered']} "
                f"({r['stop_reason']}, {r['duration_s']:.0f} s)"
            )
    print(f"wrote {out / 'results.csv'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
