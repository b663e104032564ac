"""What one mission produced, and its summary (``summary.json``).

Computed from the recorded true states and the agents' tick rows; shared by
the simulated mission (:mod:`hqp_caging.app.runner`) and the on-board node
(``boats.node``), which summarises its own belief. Imports no simulator
module.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from hqp_caging._types import FloatArray
from hqp_caging.app.scenario import Scenario
from hqp_caging.interfaces.phase import MOVING_PHASES, Phase
from hqp_caging.mission.agent import Agent
from hqp_caging.mission.supervisor import twisted
from hqp_caging.mission.supervisor.state import PathRecord

__all__ = ["MissionResult", "replan_rows", "summarize"]


@dataclass
class MissionResult:
    """Everything a run produced.

    Attributes:
        scenario: the scenario that ran.
        summary: the ``summary.json`` content (see :func:`summarize`).
        ticks: one row per merger tick per vessel.
        truth: recorded series: ``"port"``/``"starboard"`` (true states, columns
            :data:`hqp_caging.sim.simulation.TRUTH_COLUMNS`), ``"<role>.lowlevel"``
            (:data:`hqp_caging.control.lowlevel.TELEMETRY_COLUMNS`) and, with a rope,
            ``"rope"`` (:attr:`RopeCoupling.columns`) and ``"rope_nodes"``.
        transitions: ``[{t, vessel, state, reason}]``.
        diverged: the simulation stopped on a non-finite state (``summary["stop_reason"]``
            says where).
        plans: planned guidance's paths, (vessel, record) in time order
            (empty with point guidance).
    """

    scenario: Scenario
    summary: dict[str, Any]
    ticks: list[dict[str, Any]]
    truth: dict[str, FloatArray]
    transitions: list[dict[str, Any]]
    diverged: bool = False
    plans: list[tuple[str, PathRecord]] = field(default_factory=list)


def replan_rows(plans: list[tuple[str, PathRecord]]) -> list[dict[str, Any]]:
    """The ``replans`` of ``summary.json``: ``[{t, vessel, phase, attempt, reason}]``.

    Every path planned within a phase or on a recapture (and every plan that
    failed), in time order.
    """
    return [
        {
            "t": round(r.t, 3),
            "vessel": vessel,
            "phase": r.phase.name,
            "attempt": r.attempt,
            "reason": r.reason,
        }
        for vessel, r in plans
        if r.replan
    ]


def summarize(
    scenario: Scenario,
    controller: str,
    solver: str,
    agents: dict[str, Agent],
    truth: dict[str, FloatArray],
    transitions: list[dict[str, Any]],
    stop_reason: str,
    duration: float,
    wall: float,
    goal: tuple[float, float],
    seed: int,
) -> dict[str, Any]:
    """The ``summary.json`` of a run (keys documented in docs/mission.md)."""
    port, stbd = truth["port"], truth["starboard"]
    n = min(len(port), len(stbd))
    port, stbd = port[:n], stbd[:n]
    sep = np.hypot(stbd[:, 1] - port[:, 1], stbd[:, 2] - port[:, 2])
    bary = 0.5 * (port[:, 1:3] + stbd[:, 1:3])
    final_goal = float(np.hypot(*(bary[-1] - np.asarray(goal))))
    # nu is over ground (Fossen): |(u, v)| is the speed over ground, current included
    sog = [np.hypot(arr[:, 4], arr[:, 5]) for arr in (port, stbd)]
    first = {
        ph: min((r["t"] for r in transitions if r["state"] == ph), default=math.nan)
        for ph in Phase.__members__
    }
    # Crossing, on the true state, while the formation moves: starboard on port's left.
    moving = np.zeros(n, dtype=bool)
    t_truth = port[:, 0]
    start, end = first["APPROACH"], first["RELEASE"]
    if math.isfinite(start):
        moving = (t_truth >= start) & (t_truth < (end if math.isfinite(end) else math.inf))
    margin = scenario.supervisor.cross_margin_m
    twist = (
        np.array(
            [
                twisted(
                    np.array([port[i, 1], port[i, 2], stbd[i, 1], stbd[i, 2]]),
                    port[i, 3],
                    stbd[i, 3],
                    margin,
                )
                for i in range(n)
            ]
        )
        & moving
    )
    # crossed: twisted (each boat sees the other on the wrong side) for 2 s or more
    dt_truth = float(t_truth[1] - t_truth[0]) if n > 1 else 0.1
    crossed = _longest_run(twist) * dt_truth >= 2.0
    ticks = [row for a in agents.values() for row in a.ticks]
    transport = [r for r in ticks if r["phase"] == "TRANSPORT"]
    merge_us = [x for a in agents.values() for x in a.merge_us]
    captured = math.isfinite(first["TRANSPORT"])
    released = math.isfinite(first["RELEASE"])
    # Delivered: the (true) barycenter is within the goal radius when the vessels release.
    k_rel = min(int(np.searchsorted(t_truth, first["RELEASE"])), n - 1) if released else n - 1
    release_goal = float(np.hypot(*(bary[k_rel] - np.asarray(goal))))
    delivered = captured and released and release_goal <= scenario.goal.radius_m
    after = sep[moving] if moving.any() else sep
    sync = _sync_gaps(transitions)
    fallbacks = sum(1 for r in ticks if r["fallback"])
    return {
        "scenario": scenario.name,
        "controller": controller,
        "solver": solver if controller == "hqp" else "",
        "seed": seed,
        "success": bool(delivered and not crossed),
        "captured": captured,
        "delivered": delivered,
        "lost": False,
        "stop_reason": stop_reason,
        "duration_s": round(duration, 3),
        "time_to_deliver_s": first["RELEASE"],
        "final_goal_distance_m": final_goal,
        "release_goal_distance_m": release_goal,
        "min_distance_m": float(after.min()),
        "max_distance_m": float(after.max()),
        "crossed": crossed,
        "max_speed_mps": max((r["cmd_speed"] for r in ticks), default=0.0),
        "max_backward_speed_mps": max((r["cmd_backward"] for r in transport), default=0.0),
        "max_sog_mps": float(max(s.max() for s in sog)),
        "transitions": transitions,
        "max_switch_gap_s": sync,
        "tick_us": statistics.median(merge_us) if merge_us else math.nan,
        "merger_fallbacks": fallbacks,
        "wall_s": round(wall, 3),
        "realtime_factor": duration / wall if wall > 0 else math.inf,
    }


def _longest_run(mask: npt.NDArray[np.bool_]) -> int:
    best = run = 0
    for m in mask.tolist():
        run = run + 1 if m else 0
        best = max(best, run)
    return best


def _sync_gaps(transitions: list[dict[str, Any]]) -> float:
    """Largest time between the two vessels entering the same mission phase [s]."""
    gaps = []
    for ph in (phase.name for phase in (*MOVING_PHASES, Phase.RELEASE)):
        ts = {r["vessel"]: r["t"] for r in transitions if r["state"] == ph}
        if len(ts) == 2:
            gaps.append(abs(ts["port"] - ts["starboard"]))
    return max(gaps, default=0.0)
