"""How much does a stale own estimate hurt the mission? (why the node extrapolates telemetry).

On a boat the node's own state arrives from the autopilot: the estimate of
its last 10 Hz update, plus the link delay. The simulator's mission runner
gives each agent the estimate of the same instant. This study runs the
simulator's mission (``hqp_caging.app.runner.run_mission``) three ways, over
several seeds:

* ``fresh``: as the simulator does;
* ``lag``: every agent sees the estimate of the previous estimator update
  (0.1 s old), as the node would without compensation;
* ``lag+extrapolated``: the same old estimate moved forward to the tick time
  with its velocity and yaw rate, as :func:`boats.driver.estimate_from_state`
  does.

It patches two private names of :mod:`hqp_caging.app.runner` for the duration of
the study (an experiment, not a library use).

Run: ``PYTHONPATH=. python experiments/rehearsal_latency.py --seeds 6``
"""

from __future__ import annotations

import argparse
import math
import statistics
from typing import Any

import hqp_caging.app.runner as mission
from hqp_caging.app.scenario import default_scenario
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.sim.simulation import Boat


def run(mode: str, seeds: int) -> list[dict[str, Any]]:
    """Run ``seeds`` missions with the estimate ``mode``; one row per seed."""
    previous: dict[str, StateEstimate] = {}
    original_layer = Boat.estimator_layer
    original_estimate = mission._estimate

    def estimator_layer(self: Boat, t: float) -> Any:
        previous[self.name] = self.estimator.estimate  # the estimate before this update
        return original_layer(self, t)

    def estimate(boat: Boat) -> StateEstimate:
        e = previous.get(boat.name, boat.estimate)
        if mode == "lag+extrapolated":
            dt = boat.estimate.t - e.t
            e = e._replace(x=e.x + e.vx * dt, y=e.y + e.vy * dt, psi=e.psi + e.r * dt)
        return e

    rows = []
    if mode != "fresh":
        Boat.estimator_layer = estimator_layer  # type: ignore[method-assign]
        mission._estimate = estimate
    try:
        for seed in range(seeds):
            previous.clear()
            s = mission.run_mission(default_scenario(), seed=seed, progress=None).summary
            overtake = min((t.t for t in s.transitions if t.state == "OVERTAKE"), default=math.nan)
            rows.append(
                {
                    "seed": seed,
                    "success": s.success,
                    "crossed": s.crossed,
                    "overtake_s": overtake,
                    "duration_s": s.duration_s,
                }
            )
    finally:
        Boat.estimator_layer = original_layer  # type: ignore[method-assign]
        mission._estimate = original_estimate
    return rows


def main() -> None:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=6)
    args = p.parse_args()
    print(f"default scenario, HQP, seeds 0-{args.seeds - 1}")
    print(
        f"{'estimate':<18} {'success':>7} {'crossed':>7} {'approach [s]':>13} {'duration [s]':>13}"
    )
    for mode in ("fresh", "lag", "lag+extrapolated"):
        rows = run(mode, args.seeds)
        ok = sum(r["success"] for r in rows)
        crossed = sum(r["crossed"] for r in rows)
        approach = statistics.mean(r["overtake_s"] for r in rows)
        duration = statistics.median(r["duration_s"] for r in rows)
        print(
            f"{mode:<18} {ok:>4}/{len(rows):<2} {crossed:>7} {approach:>10.0f} mean "
            f"{duration:>7.0f} median"
        )
        print(
            "    per seed (approach, duration):",
            ", ".join(f"{r['overtake_s']:.0f}/{r['duration_s']:.0f}" for r in rows),
        )


if __name__ == "__main__":
    main()
