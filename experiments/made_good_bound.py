"""Speeds made good on generated scenarios beside a perfect follower of their plans.

For each generated scenario the script runs the mission (``run_mission``,
mission seed 0, as ``hqp-caging compare --generator GENERATOR`` does) and
reads, besides the measured speeds made good (:func:`made_good`), the first
planned APPROACH path and the first planned TRANSPORT path. It then times a
perfect follower on each: one that is on the path from the first tick and
flies it at exactly the planned speed (the phase's speed profile, with the
outer boat within the boats' speed on the planned curvature), never slowed
by the start from rest, the capture, the rope or a re-plan. Its speed made good is the same straight
line as the measured one (the barycenter at the start of APPROACH to the
object when TRANSPORT began; from there to the goal) over the path's flying
time. The ratio of the bound to the straight line's speed says how much of
the planned speed the path's detour and turn caps take away; the ratio of the
measured to the bound, how much the formation's flight takes away.

Prints per generator seed the medians over the delivered runs of the
measured speed made good, the perfect follower's, the path length over the
straight line, and the fraction of the planned time the formation needed
more than the perfect follower.

Usage: ``PYTHONPATH=. python experiments/made_good_bound.py [--generator sweep]
[--count 100] [--seeds 0,1,2] [--controller hqp] [--workers 2]``
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from hqp_caging.app.campaign.generators import generate
from hqp_caging.app.results import phase_tracks
from hqp_caging.app.runner import run_mission
from hqp_caging.app.scenario import Scenario
from hqp_caging.guidance import SpeedProfile
from hqp_caging.interfaces.phase import Phase


def flying_time(
    points: np.ndarray, profile: SpeedProfile, boat_speed_mps: float, half_width_m: float
) -> float:
    """Time [s] to fly the polyline ``points`` (rows x, y [m]) at ``profile``'s speed.

    The curvature kappa of each segment is the heading change at its ends
    over its length (the mean of the two); the speed is the profile's at the
    segment's distance to go and that curvature, and at most
    ``boat_speed_mps`` / (1 + kappa ``half_width_m``): the outer boat, half
    the formation's width [m] out, within the boats' speed [m/s] (what the
    reference governor enforces; the approach profile, whose arrival speed is
    its cruise speed, does not cap its turns itself).
    """
    seg = np.diff(points, axis=0)
    ds = np.hypot(seg[:, 0], seg[:, 1])
    keep = ds > 1e-9
    seg, ds = seg[keep], ds[keep]
    if len(ds) == 0:
        return 0.0
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
    kappa = np.zeros(len(ds))
    if len(ds) > 1:
        k_joint = turn / (0.5 * (ds[1:] + ds[:-1]))
        kappa[1:] += 0.5 * k_joint
        kappa[:-1] += 0.5 * k_joint
    to_go = float(ds.sum()) - np.cumsum(ds) + 0.5 * ds
    speed = [
        min(profile.speed(float(g), float(k)), boat_speed_mps / (1.0 + float(k) * half_width_m))
        for g, k in zip(to_go, kappa, strict=True)
    ]
    return float(np.sum(ds / np.asarray(speed)))


def run_one(job: tuple[Scenario, str]) -> dict[str, Any] | None:
    """One scenario's measured and perfect-follower speeds made good (None: not delivered)."""
    scn, controller = job
    r = run_mission(scn, controller=controller, progress=None, deadline_s=120.0)
    s = r.summary
    if not s.success:
        return None
    first, _, _ = phase_tracks(r)
    plans = [p for v, p in r.plans if v == "port" and len(p.points) > 1]
    appr = next((p for p in plans if p.phase is Phase.APPROACH), None)
    tran = next((p for p in plans if p.phase is Phase.TRANSPORT), None)
    if appr is None or tran is None:
        return None
    c = scn.guidance.params
    t_a, t_t, t_r = first["APPROACH"], first["TRANSPORT"], first["RELEASE"]
    # the straight lines of the measured speeds made good (results.made_good)
    d_a = s.approach_made_good_mps * (t_t - t_a)
    d_t = s.transport_made_good_mps * (t_r - t_t)
    w = c.formation_half_width_m
    ta_plan = flying_time(
        np.asarray(appr.points), SpeedProfile.approach_from_config(c), c.approach_boat_speed_mps, w
    )
    tt_plan = flying_time(np.asarray(tran.points), SpeedProfile.from_config(c), c.boat_speed_mps, w)
    return {
        "approach_mg": s.approach_made_good_mps,
        "transport_mg": s.transport_made_good_mps,
        "approach_bound": d_a / ta_plan if ta_plan > 0 else math.nan,
        "transport_bound": d_t / tt_plan if tt_plan > 0 else math.nan,
        "approach_detour": appr.length / d_a if d_a > 0 else math.nan,
        "transport_detour": tran.length / d_t if d_t > 0 else math.nan,
        "approach_slow": (t_t - t_a) / ta_plan if ta_plan > 0 else math.nan,
    }


def _median(rows: list[dict[str, Any]], key: str) -> float:
    vals = [r[key] for r in rows if math.isfinite(r[key])]
    return statistics.median(vals) if vals else math.nan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generator", default="sweep")
    ap.add_argument("--count", type=int, default=100)
    ap.add_argument("--seeds", default="0,1,2", help="generator seeds, comma-separated")
    ap.add_argument("--controller", default="hqp", choices=("hqp", "nsb"))
    ap.add_argument("--workers", type=int, default=2, help="local processes")
    args = ap.parse_args(argv)
    every: list[dict[str, Any]] = []
    for seed in (int(x) for x in args.seeds.split(",")):
        jobs = [(scn, args.controller) for scn in generate(args.generator, args.count, seed)]
        with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
            rows = [r for r in pool.map(run_one, jobs) if r is not None]
        every += rows
        print(f"seed {seed}: {len(rows)} delivered runs", flush=True)
    print("medians over the delivered runs       approach  transport")
    print(
        f"  measured made good [m/s]            {_median(every, 'approach_mg'):8.2f}"
        f"  {_median(every, 'transport_mg'):9.2f}"
    )
    print(
        f"  perfect follower of the plan [m/s]  {_median(every, 'approach_bound'):8.2f}"
        f"  {_median(every, 'transport_bound'):9.2f}"
    )
    print(
        f"  planned path / straight line [-]    {_median(every, 'approach_detour'):8.2f}"
        f"  {_median(every, 'transport_detour'):9.2f}"
    )
    print(f"  approach time / perfect follower's  {_median(every, 'approach_slow'):8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
