"""Bounded planning work on crowded scenarios: load time, tick time and outcome.

Builds, from the built-in scenario (Echo Park's starts, object and goal),
fields of small buoys scattered over the mission area (seeded, kept 12 m
from the starts, the object and the goal), and optionally a wavy shore of
many vertices, then for each: the time to load the scenario (its check plans
the first approach and transport), and with ``--run`` the mission's outcome,
the supervisor + merger tick median and how many plans failed on the search
budget. Absolute times are this machine's; compare rows of one run.

Usage: ``PYTHONPATH=. python experiments/planner_stress.py [--buoys 10 25 100]
[--shore 200 1000] [--run] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import math
import time
import tomllib
from typing import Any

import numpy as np

from hqp_caging.app.runner import run_mission
from hqp_caging.app.scenario import parse_scenario
from hqp_caging.errors import HqpCagingError
from tests.scenario_text import scenario_toml

#: Places the buoys keep 12 m from: the starts, the object, the goal [m].
KEEP_CLEAR = ((-5.0, 0.0), (5.0, 0.0), (8.0, 40.0), (40.0, 75.0))
#: The shore's mean radius about its centre [m].
SHORE_RADIUS_M = 90.0
SHORE_CENTRE = (25.0, 50.0)


def buoy_field(
    n: int, seed: int, spread: tuple[float, float, float, float]
) -> list[dict[str, float]]:
    """``n`` buoys of radius 0.5 m in the box (x0, x1, y0, y1) [m], clear of KEEP_CLEAR."""
    rng = np.random.default_rng(seed)
    out: list[dict[str, float]] = []
    while len(out) < n:
        x, y = rng.uniform(spread[0], spread[1]), rng.uniform(spread[2], spread[3])
        if min(math.dist((x, y), p) for p in KEEP_CLEAR) >= 12.0:
            out.append({"x": round(float(x), 1), "y": round(float(y), 1), "radius_m": 0.5})
    return out


def wavy_shore(n: int) -> list[list[float]]:
    """A closed shore of ``n`` vertices, its radius waving by 3 m seven times round."""
    out = []
    for k in range(n):
        t = 2.0 * math.pi * k / n
        r = SHORE_RADIUS_M + 3.0 * math.sin(7.0 * t)
        out.append([SHORE_CENTRE[0] + r * math.cos(t), SHORE_CENTRE[1] + r * math.sin(t)])
    return out


def measure(name: str, data: dict[str, Any], run: bool) -> str:
    """One table row: load time, and the mission's outcome with ``run``."""
    t0 = time.perf_counter()
    try:
        scn = parse_scenario(data)
    except HqpCagingError as exc:
        return f"| {name} | refused: {str(exc)[:60]} | | | | |"
    load = time.perf_counter() - t0
    if not run:
        return f"| {name} | {load:.2f} | | | | |"
    res = run_mission(scn, controller="hqp", progress=None)
    s = res.summary
    spent = sum(1 for r in s.replans or [] if "search budget" in r.reason)
    obj = s.object.object_goal_distance_m if s.object is not None else math.nan
    ticks = s.tick_us
    return (
        f"| {name} | {load:.2f} | {'yes' if s.success else 'no'} ({obj:.1f} m) | "
        f"{ticks:.0f} | {spent} | {s.duration_s:.0f} |"
    )


def main() -> None:
    """Print one row per field."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--buoys", type=int, nargs="*", default=[10, 25, 100])
    ap.add_argument("--shore", type=int, nargs="*", default=[200, 1000])
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--run", action="store_true", help="also fly each mission (HQP)")
    args = ap.parse_args()
    base = tomllib.loads(scenario_toml())
    print(
        "| field | load [s] | delivered (object to goal) | tick median [us] "
        "| plans out of budget | mission [s] |"
    )
    print("|---|---:|---|---:|---:|---:|")
    for n in args.buoys:
        # a few buoys crowd the mission's own area; many spread over the lake
        spread = (-40.0, 90.0, -15.0, 120.0) if n <= 50 else (-44.0, 94.0, -19.0, 124.0)
        data = {**base, "obstacles": buoy_field(n, args.seed, spread)}
        print(measure(f"{n} buoys", data, args.run), flush=True)
    for n in args.shore:
        data = {**base, "boundary": {"vertices": wavy_shore(n)}}
        print(measure(f"shore of {n} vertices", data, args.run), flush=True)


if __name__ == "__main__":
    main()
