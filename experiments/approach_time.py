"""Where the approach's time goes, on sweep scenarios (planned guidance).

For each scenario of ``generate("sweep", count, seed)`` the script runs the
mission (600 s, the sweep's own settings) and prints, for the first attempt:

* ``chord``: the straight distance from the start barycenter to the object's
  first position [m]; ``path``: the first approach path's length [m] (the
  planner's choice: a U-turn for an object behind) and the ratio path / chord;
* ``t_app``: APPROACH -> OVERTAKE [s] and ``t_ovt``: OVERTAKE -> TRANSPORT [s];
* ``v_path``: the first path's length over t_app [m/s] (the speed made along
  it; the object's drift and re-plans blur it) and ``v_bary``: the true
  barycenter's mean speed over ground in APPROACH [m/s];
* ``mg``: the summary's approach made good (start -> object at TRANSPORT entry,
  over APPROACH -> TRANSPORT) [m/s];
* the share of the approach ticks in which a boat's command was at the
  merger's speed bound (``sat``) and in which the port boat's commanded speed
  was under 0.3 m/s (``slow``: the inner boat of a tight turn);
* ``bearing`` of the object from the formation's heading [deg] and the
  approach heading's deviation from the bearing object -> goal [deg].

Medians over the runs that reached TRANSPORT close the table.

Usage: ``PYTHONPATH=. python experiments/approach_time.py [--count 12]
[--seed 0] [--controller hqp] [--set guidance.approach_turning_radius_m=8]``
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from typing import Any

import numpy as np

from hqp_caging.app.campaign.generators import generate
from hqp_caging.app.runner import run_mission
from hqp_caging.interfaces.phase import Phase


def _override(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, value = item.split("=", 1)
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = json.loads(value)
    return out


def main() -> None:
    """Run the scenarios and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=12)
    ap.add_argument("--first", type=int, default=0, help="first scenario index")
    ap.add_argument("--seed", type=int, default=0, help="generator seed")
    ap.add_argument("--controller", default="hqp")
    ap.add_argument("--set", action="append", default=[], help="override KEY=JSON")
    args = ap.parse_args()
    scns = generate("sweep", args.first + args.count, args.seed, _override(args.set) or None)
    cols = "name chord path ratio t_app t_ovt v_path v_bary mg sat slow bearing dev success"
    print(cols)
    rows: list[dict[str, float]] = []
    for scn in scns[args.first :]:
        res = run_mission(scn, controller=args.controller, progress=None)
        s = res.summary
        first = {
            ph: min((r.t for r in res.transitions if r.state == ph), default=math.nan)
            for ph in Phase.__members__
        }
        t_a, t_o, t_t = first["APPROACH"], first["OVERTAKE"], first["TRANSPORT"]
        rec = next((r for v, r in res.plans if v == "port" and r.phase is Phase.APPROACH), None)
        obj = scn.local(scn.target)
        goal = scn.local(scn.goal)
        port, stbd = res.truth["port"], res.truth["starboard"]
        n = min(len(port), len(stbd))
        bary = 0.5 * (port[:n, 1:3] + stbd[:n, 1:3])
        tt = port[:n, 0]
        b0 = bary[int(np.searchsorted(tt, t_a))] if math.isfinite(t_a) else bary[0]
        chord = math.dist(tuple(b0), obj)
        path = rec.length if rec is not None else math.nan
        app = (tt >= t_a) & (tt < t_o) if math.isfinite(t_o) else np.zeros(n, bool)
        steps = np.hypot(*np.diff(bary, axis=0).T)
        dist = float(steps[app[1:]].sum()) if app.any() else math.nan
        t_span = (t_o - t_a) if math.isfinite(t_o) else math.nan
        ticks = [r for r in res.ticks if r.phase == "APPROACH"]
        sat = sum(r.saturated for r in ticks) / max(len(ticks), 1)
        slow = sum(r.cmd_speed < 0.3 for r in ticks if r.vessel == "port") / max(
            sum(r.vessel == "port" for r in ticks), 1
        )
        # clockwise from north (the formation's start heading)
        bearing = math.degrees(math.atan2(obj[0], obj[1]))
        dev = math.nan
        if rec is not None:
            want = math.atan2(goal[1] - obj[1], goal[0] - obj[0])
            dev = math.degrees(math.remainder(rec.heading - want, 2 * math.pi))
        row = {
            "chord": chord,
            "path": path,
            "ratio": path / chord,
            "t_app": t_o - t_a,
            "t_ovt": t_t - t_o,
            "v_path": path / (t_o - t_a),
            "v_bary": dist / t_span,
            "mg": s.approach_made_good_mps,
            "sat": sat,
            "slow": slow,
            "bearing": bearing,
            "dev": dev,
        }
        ok = math.isfinite(t_t)
        if ok:
            rows.append(row)
        print(
            scn.name,
            " ".join(f"{row[c]:.2f}" for c in cols.split()[1:-1]),
            s.success,
            flush=True,
        )
    if rows:
        print(
            "median",
            " ".join(f"{statistics.median(r[c] for r in rows):.2f}" for c in cols.split()[1:-1]),
            f"{len(rows)} captured",
        )


if __name__ == "__main__":
    main()
