"""The rope's effect on the low-level loop, the feed-forward compensation, and a campaign.

Part 1 (``--part tracking``): the default mission (rope and object) with the
feed-forward of the stern load cell on and off, and without a rope; prints,
per vessel and during TRANSPORT, the RMS heading error [deg], the RMS surge
tracking error |speed_ref - u| [m/s], the mean surge speed [m/s] and the mission
time, over several seeds.

Part 2 (``--part campaign``): a seeded set of sweep scenarios with the rope
(targets all around, currents up to 0.2 m/s, wind up to 5 m/s, GPS noise,
link loss), NSB and HQP, compensation on and off; prints the success table
(delivered and never lost) and writes ``out/rope_study/campaign.csv``.

Usage: ``python experiments/rope_study.py [--part tracking|campaign|both] [--count N]
[--generator-seed S]``
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from hqp_caging.app.campaign.generators import generate
from hqp_caging.app.runner import run_mission
from hqp_caging.app.scenario import Scenario, parse_scenario
from hqp_caging.control.lowlevel import TELEMETRY_COLUMNS, LowLevelController
from hqp_caging.sim import Priority, Simulation
from hqp_caging.sim.floating_object import ObjectConfig
from hqp_caging.sim.rope import RopeConfig, RopeCoupling

COL = {c: i for i, c in enumerate(TELEMETRY_COLUMNS)}


def variant(scn: Scenario, rope: bool, feedforward: bool) -> Scenario:
    d = scn.model_dump()
    d["origin"] = {"lat": d["origin"][0], "lon": d["origin"][1]}
    d["rope"]["enabled"] = rope
    d["rope"]["feedforward"] = feedforward
    return parse_scenario(d, scn.name)


def maneuver(rope: bool, feedforward: bool, seed: int, speed: float = 0.6) -> dict[str, float]:
    """Two boats 10 m apart towing the rope and the object, 60 s north, 60 s at 45 deg.

    The object starts caged in the rope's U; the commanded speed is ``speed``.

    The same constant velocity command for both boats (no merger), so the
    numbers are the low-level loop's own tracking with and without the rope.
    """
    sim = Simulation(dt=0.1, seed=seed)
    port = sim.add_boat("port", (-5.0, 0.0, math.pi / 2), controller=LowLevelController.factory())
    stbd = sim.add_boat(
        "starboard", (5.0, 0.0, math.pi / 2), controller=LowLevelController.factory()
    )
    rig = None
    if rope:
        cfg = RopeConfig()  # the mission's line
        rig = RopeCoupling(
            sim.world, "port", "starboard", cfg, obj=ObjectConfig(), object_position=(0.0, -5.0)
        ).install()
    boats = (port, stbd)

    def command(t: float) -> None:
        course = math.pi / 2 if t < 60.0 else math.pi / 4
        for k, b in enumerate(boats):
            b.command(t, speed * math.cos(course), speed * math.sin(course))
            if rig is not None and feedforward:
                x_, _, n_ = rig.body_wrench(k, b.vessel.state[2])
                b.loop.set_feedforward(x_, n_)

    sim.add_layer("cmd", 10.0, command, priority=Priority.ESTIMATOR, record=False)
    sim.run(120.0)
    head, surge = [], []
    for b in boats:
        tel = sim.series(f"{b.name}.lowlevel").array()
        m = (tel[:, 0] > 10.0) & (tel[:, COL["mode"]] == 0.0)
        head.append(np.degrees(tel[m, COL["heading_error"]]))
        surge.append(speed - tel[m, COL["speed"]])
    h, e = np.concatenate(head), np.concatenate(surge)
    return {
        "heading_rms_deg": float(np.sqrt(np.mean(h**2))),
        "surge_rms_mps": float(np.sqrt(np.mean(e**2))),
        "surge_mean_mps": float(speed - np.mean(e)),
        "tension_n": float(rig.peak_tension) if rig is not None else 0.0,
    }


def part_tracking(seeds: int) -> None:
    cases = {
        "no rope": (False, False),
        "rope, no compensation": (True, False),
        "rope, load-cell feed-forward": (True, True),
    }
    for speed in (0.6, 0.9):
        print(
            f"two boats towing rope and object, command {speed} m/s north then 45 deg, "
            f"seeds 0..{seeds - 1}, after 10 s"
        )
        print(
            "| case | heading error RMS [deg] | surge error RMS [m/s] | mean surge [m/s] | "
            "peak tension [N] |"
        )
        print("|---|---:|---:|---:|---:|")
        for name, (rope, ff) in cases.items():
            rows = [maneuver(rope, ff, s, speed) for s in range(seeds)]
            mean = {k: statistics.mean(r[k] for r in rows) for k in rows[0]}
            print(
                f"| {name} | {mean['heading_rms_deg']:.2f} | {mean['surge_rms_mps']:.3f} | "
                f"{mean['surge_mean_mps']:.2f} | {mean['tension_n']:.1f} |"
            )


def _run(args: tuple[Scenario, str, bool]) -> dict[str, Any]:
    scn, controller, ff = args
    s = run_mission(variant(scn, True, ff), controller=controller, seed=0, progress=None).summary
    obj = s.object
    return {
        "scenario": scn.name,
        "controller": controller,
        "feedforward": ff,
        "success": s.success,
        "captured": s.captured,
        "delivered": s.delivered,
        "lost": s.lost,
        "recaptures": sum(
            1 for t in s.transitions if t.vessel == "port" and "recapture" in t.reason
        ),
        "duration_s": s.duration_s,
        "object_goal_distance_m": round(obj.object_goal_distance_m, 2) if obj else math.nan,
        "max_rope_tension_n": round(obj.max_rope_tension_n, 1) if obj else math.nan,
        "realtime_factor": round(s.realtime_factor, 1),
    }


def part_campaign(count: int, jobs: int, generator_seed: int = 0) -> None:
    scenarios = generate(
        "sweep", count, generator_seed, overrides={"mission": {"duration_s": 900.0}}
    )
    work = [(s, c, ff) for ff in (True, False) for c in ("hqp", "nsb") for s in scenarios]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        rows = list(pool.map(_run, work, chunksize=2))
    wall = time.perf_counter() - t0
    out = Path("out/rope_study")
    out.mkdir(parents=True, exist_ok=True)
    with (out / "campaign.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(
        f"rope campaign: {count} sweep scenarios (generator seed {generator_seed}) x 2 "
        f"controllers x compensation on/off, {wall:.0f} s wall ({jobs} jobs)"
    )
    print(
        "| controller | feed-forward | success | lost (never recaptured) | runs with a "
        "recapture | median mission [s] | median RT factor |"
    )
    print("|---|---|---:|---:|---:|---:|---:|")
    for ff in (True, False):
        for c in ("hqp", "nsb"):
            rs = [r for r in rows if r["controller"] == c and r["feedforward"] == ff]
            ok = sum(r["success"] for r in rs)
            lost = sum(1 for r in rs if r["lost"] and not r["delivered"])
            rec = sum(1 for r in rs if r["recaptures"])
            dur = statistics.median(r["duration_s"] for r in rs)
            rtf = statistics.median(r["realtime_factor"] for r in rs)
            print(
                f"| {c} | {'on' if ff else 'off'} | {ok}/{len(rs)} | {lost} | {rec} | "
                f"{dur:.0f} | {rtf:.0f}x |"
            )
    failed = [r for r in rows if r["controller"] == "hqp" and r["feedforward"] and not r["success"]]
    for r in failed:
        print(
            f"HQP (feed-forward on) failed: {r['scenario']}: object "
            f"{r['object_goal_distance_m']} m from the goal at {r['duration_s']:.0f} s"
            + (" (time limit)" if r["duration_s"] >= 900.0 else " (released outside the radius)")
        )
    print(f"wrote {out / 'campaign.csv'}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("tracking", "campaign", "both"), default="both")
    ap.add_argument("--count", type=int, default=50)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--generator-seed", type=int, default=0, help="seed of the sweep generator")
    args = ap.parse_args()
    if args.part in ("tracking", "both"):
        part_tracking(args.seeds)
    if args.part in ("campaign", "both"):
        part_campaign(args.count, args.jobs, args.generator_seed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
