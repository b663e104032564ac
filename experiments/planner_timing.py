"""Time the planner on a scenario: the load-time check and mid-mission re-plans.

Loads the scenario (its check plans the first approach and transport), then
plans, from four formation poses, the transport to the goal (tow depth 5 m)
and the approach to an object moved 1-3 m from the last one, as the
supervisor does (:func:`plan_transport`, :func:`plan_approach`). Prints each
plan's length and wall time.

Usage: ``PYTHONPATH=. python experiments/planner_timing.py [SCENARIO]``
(default ``scenarios/obstacles.toml``).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from hqp_caging.app.scenario import guidance_setup, load_scenario
from hqp_caging.errors import GuidanceError
from hqp_caging.guidance import PlannedPath, formation_pose
from hqp_caging.mission.supervisor.guided import plan_approach, plan_transport, shared_pose

#: (port x, port y, starboard x, starboard y) [m] and the object's position [m].
POSES: tuple[tuple[tuple[float, float, float, float], tuple[float, float]], ...] = (
    ((12.33, 44.57, 25.62, 39.63), (20.0, 38.0)),  # at the transport entry, facing the buoy
    ((10.0, 20.0, 20.0, 22.0), (21.0, 39.0)),
    ((-40.0, 10.0, -30.0, 12.0), (22.0, 40.0)),
    ((0.0, 50.0, 10.0, 45.0), (23.0, 41.0)),
)


def main() -> None:
    """Print the load time and each re-plan's length and time."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("scenario", nargs="?", default="scenarios/obstacles.toml")
    args = ap.parse_args()
    t0 = time.perf_counter()
    scn = load_scenario(args.scenario)
    print(f"load {time.perf_counter() - t0:.3f} s")
    g = guidance_setup(scn)
    goal = scn.local(scn.goal)
    for p, obj in POSES:
        start = shared_pose(formation_pose(np.array(p, dtype=float)))

        jobs: tuple[tuple[str, Callable[[], PlannedPath]], ...] = (
            ("transport", partial(plan_transport, g, start, (18.0, 40.0), goal, 5.0)),
            ("approach", partial(plan_approach, g, start, obj, goal)),
        )
        for name, job in jobs:
            t = time.perf_counter()
            try:
                out = f"{job().path.length:.2f} m"
            except GuidanceError as exc:
                out = "no path: " + exc.reason[:40]
            dt = time.perf_counter() - t
            print(f"{name:9s} from ({start.x:6.1f}, {start.y:6.1f}): {out:>14s}  {dt:.3f} s")


if __name__ == "__main__":
    main()
