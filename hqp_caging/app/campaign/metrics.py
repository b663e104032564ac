"""Per-run metrics computed from a :class:`~hqp_caging.app.runner.MissionResult`.

One row of the results table per run. :data:`METRICS` names every metric
column, its unit, its type and how the report aggregates it; the command
line's ``--metrics`` option picks from these names. Definitions:

* ``path_length_m``: length of both boats' true paths, summed [m];
* ``approach_s`` / ``transport_s``: APPROACH -> TRANSPORT and TRANSPORT ->
  the first RELEASE [s] (the phases of the speeds made good);
  ``approach_along_mps`` / ``transport_along_mps``: the track flown over
  that time (the barycenter's, then the object's) [m/s], beside the
  straight-line speeds made good
  (:func:`~hqp_caging.app.results.made_good_along`);
* ``energy_J``: energy from thrust, both boats [J]. Propeller law: the shaft
  power of one thruster is ``P = P_full |n|^3`` with ``n`` the normalised
  motor speed (truth columns ``motor_port``, ``motor_starboard``) and
  ``P_full = T_forward U_top`` (4.9 N x 1.5 m/s = 7.35 W, from
  :func:`hqp_caging.interfaces.hull.qboat_params`: the thrust power at the design
  point). A proxy that ranks controllers by thrust effort, not an electrical
  energy;
* ``speed_violations``: merger ticks whose commanded speed exceeds
  ``v_max + 1e-6`` [m/s] (both boats);
* ``backward_ticks``: TRANSPORT ticks whose commanded velocity against the
  advancing direction exceeds 0.05 m/s; ``max_backward_speed_mps`` from the
  summary;
* ``set_activations`` / ``set_deactivations``: per boat, in tick order, the
  number of times a set-based task (collision, distance, cross, obstacle)
  enters / leaves the ``active`` list of the merge (a chattering measure;
  starts from an empty set). NSB reports a set-based task when it switched
  it on, HQP when its inequality is active at the answer;
* ``close_s`` / ``far_s``: time with the true inter-boat distance below the
  collision bound (8 m) / above the rope length (20 m) while the formation
  moves (first APPROACH to first RELEASE) [s]; ``close`` / ``far`` whether
  it happened at all;
* ``solver_fallbacks``: HQP ticks whose answer did not come from the chosen
  backend (it failed or broke a bound and the chain took over);
  ``solver_failures``: ticks where no QP backend answered (NSB or zero
  velocity used) or the tick failed safely (both controllers);
* timing, excluded from the table's identity (:data:`TIMING_COLUMNS`):
  ``merge_us_median`` / ``merge_us_p95`` per merge call (merger only, timed by
  the campaign runner's wrapper), ``tick_us`` (summary: supervisor + merger
  median), ``sim_wall_s`` and ``wall_s`` [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hqp_caging.app.results import MissionResult, made_good_along, phase_tracks
from hqp_caging.interfaces.hull import qboat_params
from hqp_caging.mission.records import TickRow, Transition

__all__ = [
    "BACKWARD_THRESHOLD",
    "METRICS",
    "SET_TASKS",
    "SPEED_TOLERANCE",
    "TIMING_COLUMNS",
    "Metric",
    "path_samples",
    "run_metrics",
    "thrust_power_full",
]

#: A commanded speed above v_max + this is a speed-limit violation [m/s].
SPEED_TOLERANCE = 1e-6
#: A TRANSPORT tick with a backward command above this counts as backward motion [m/s].
BACKWARD_THRESHOLD = 0.05
#: Set-based tasks (their entries in the ``active`` column are counted; an
#: obstacle task's name carries its centre after the first word).
SET_TASKS = frozenset({"collision", "distance", "cross", "obstacle"})
#: Interval of the stored path samples [s].
PATH_INTERVAL_S = 2.0

Kind = Literal["float", "int", "bool", "str"]
Aggregate = Literal["median", "max", "min", "sum", "mean", "rate"]


@dataclass(frozen=True)
class Metric:
    """One metric column.

    Attributes:
        name: column name.
        unit: unit, ``"-"`` if none.
        kind: column type.
        aggregate: how the report summarises it over runs.
        description: one line.
        timing: a wall-clock quantity (not reproducible, excluded from the identity).
    """

    name: str
    unit: str
    kind: Kind
    aggregate: Aggregate
    description: str
    timing: bool = False


METRICS: dict[str, Metric] = {
    m.name: m
    for m in (
        Metric("success", "-", "bool", "rate", "delivered and never crossed"),
        Metric("captured", "-", "bool", "rate", "reached TRANSPORT"),
        Metric("delivered", "-", "bool", "rate", "barycenter released within the goal radius"),
        Metric("crossed", "-", "bool", "rate", "boats crossed (rope twisted) for 2 s or more"),
        Metric("duration_s", "s", "float", "median", "simulated time until the mission ended"),
        Metric("time_to_deliver_s", "s", "float", "median", "first RELEASE time"),
        Metric("approach_made_good_mps", "m/s", "float", "median", "speed made good, APPROACH"),
        Metric("transport_made_good_mps", "m/s", "float", "median", "speed made good, TRANSPORT"),
        Metric("approach_s", "s", "float", "median", "APPROACH -> TRANSPORT"),
        Metric("transport_s", "s", "float", "median", "TRANSPORT -> first RELEASE"),
        Metric("approach_along_mps", "m/s", "float", "median", "track flown / time, APPROACH"),
        Metric("transport_along_mps", "m/s", "float", "median", "track flown / time, TRANSPORT"),
        Metric("final_goal_distance_m", "m", "float", "median", "barycenter to goal at the end"),
        Metric("path_length_m", "m", "float", "median", "true path length, both boats"),
        Metric("energy_J", "J", "float", "median", "energy from thrust, both boats"),
        Metric("min_distance_m", "m", "float", "min", "smallest inter-boat distance (moving)"),
        Metric("max_distance_m", "m", "float", "max", "largest inter-boat distance (moving)"),
        Metric("close", "-", "bool", "rate", "distance below the collision bound"),
        Metric("far", "-", "bool", "rate", "distance above the rope length"),
        Metric("close_s", "s", "float", "sum", "time below the collision bound"),
        Metric("far_s", "s", "float", "sum", "time above the rope length"),
        Metric("max_speed_mps", "m/s", "float", "max", "largest commanded speed"),
        Metric("speed_violations", "ticks", "int", "sum", "commanded speed > v_max + 1e-6"),
        Metric("max_backward_speed_mps", "m/s", "float", "max", "largest backward command"),
        Metric("backward_ticks", "ticks", "int", "sum", "TRANSPORT ticks backward > 0.05 m/s"),
        Metric("max_sog_mps", "m/s", "float", "max", "largest true speed over ground"),
        Metric("set_activations", "-", "int", "mean", "set-based task activations"),
        Metric("set_deactivations", "-", "int", "mean", "set-based task deactivations"),
        Metric("merge_ticks", "ticks", "int", "sum", "merges, both boats"),
        Metric("solver_fallbacks", "ticks", "int", "sum", "chosen HQP backend did not answer"),
        Metric("solver_failures", "ticks", "int", "sum", "no QP answer (NSB/zero) or tick failed"),
        Metric("max_switch_gap_s", "s", "float", "max", "largest phase-switch gap between boats"),
        Metric("link_lost", "msgs", "int", "sum", "peer messages lost"),
        Metric("merge_us_median", "us", "float", "median", "merge time, median", timing=True),
        Metric("merge_us_p95", "us", "float", "median", "merge time, 95th percentile", True),
        Metric("tick_us", "us", "float", "median", "supervisor + merge, median (summary)", True),
        Metric("sim_wall_s", "s", "float", "median", "wall time of the simulation", True),
        Metric("wall_s", "s", "float", "median", "wall time of the run", True),
    )
}

#: Columns that depend on the machine's load: kept out of the table's identity.
TIMING_COLUMNS = (*(m.name for m in METRICS.values() if m.timing), "worker")


def thrust_power_full() -> float:
    """Shaft power of one thruster at full forward command, T_forward U_top [W]."""
    p = qboat_params()
    return float(p.thrust_forward * p.top_speed)


def _moving_mask(t: np.ndarray[Any, Any], transitions: list[Transition]) -> Any:
    def first(state: str) -> float:
        return min((r.t for r in transitions if r.state == state), default=math.nan)

    start, end = first("APPROACH"), first("RELEASE")
    if not math.isfinite(start):
        return np.zeros(len(t), dtype=bool)
    return (t >= start) & (t < (end if math.isfinite(end) else math.inf))


def _set_switches(ticks: list[TickRow]) -> tuple[int, int]:
    on = off = 0
    for vessel in ("port", "starboard"):
        prev: set[str] = set()
        for row in ticks:
            if row.vessel != vessel or not row.backend:
                continue  # no merge this tick (override, stale estimate)
            cur = {x for x in row.active.split(",") if x.split(" ")[0] in SET_TASKS}
            on += len(cur - prev)
            off += len(prev - cur)
            prev = cur
    return on, off


def run_metrics(result: MissionResult, merge_us: list[float] | None = None) -> dict[str, Any]:
    """The metric columns of one run (see the module docstring).

    Args:
        result: the mission's result.
        merge_us: per-merge wall times [us] if the caller timed them, else None.
    """
    s = result.summary
    scn = result.scenario
    port, stbd = result.truth["port"], result.truth["starboard"]
    n = min(len(port), len(stbd))
    port, stbd = port[:n], stbd[:n]
    dt = float(port[1, 0] - port[0, 0]) if n > 1 else 0.1
    path = sum(float(np.hypot(np.diff(a[:, 1]), np.diff(a[:, 2])).sum()) for a in (port, stbd))
    motors = np.abs(np.concatenate([port[:, 7:9], stbd[:, 7:9]], axis=1))
    energy = thrust_power_full() * float((motors**3).sum()) * dt
    sep = np.hypot(stbd[:, 1] - port[:, 1], stbd[:, 2] - port[:, 2])
    moving = _moving_mask(port[:, 0], result.transitions)
    close_n = int(np.count_nonzero(moving & (sep < scn.supervisor.collision_bound_m)))
    far_n = int(np.count_nonzero(moving & (sep > scn.rope.length_m)))
    ticks = result.ticks
    v_lim = scn.controller.v_max + SPEED_TOLERANCE
    merged = [r for r in ticks if r.backend]
    chosen = s.solver
    if s.controller == "hqp":
        fallbacks = sum(1 for r in merged if r.backend != chosen)
        failures = sum(1 for r in merged if r.backend in ("nsb", "zero"))
    else:
        fallbacks = 0
        failures = sum(1 for r in merged if r.backend == "zero")
    failures += sum(1 for r in ticks if r.note.startswith("tick failed safely"))
    on, off = _set_switches(ticks)
    times = np.asarray(merge_us if merge_us else [], dtype=float)
    first, bary, carried = phase_tracks(result)
    along = made_good_along(first, bary, carried)
    return {
        "success": bool(s.success),
        "captured": bool(s.captured),
        "delivered": bool(s.delivered),
        "crossed": bool(s.crossed),
        "stop_reason": str(s.stop_reason),
        "duration_s": float(s.duration_s),
        "time_to_deliver_s": float(s.time_to_deliver_s),
        "approach_made_good_mps": float(s.approach_made_good_mps),
        "transport_made_good_mps": float(s.transport_made_good_mps),
        "approach_s": first["TRANSPORT"] - first["APPROACH"],
        "transport_s": first["RELEASE"] - first["TRANSPORT"],
        "approach_along_mps": along[0],
        "transport_along_mps": along[1],
        "final_goal_distance_m": float(s.final_goal_distance_m),
        "path_length_m": path,
        "energy_J": energy,
        "min_distance_m": float(s.min_distance_m),
        "max_distance_m": float(s.max_distance_m),
        "close": close_n > 0,
        "far": far_n > 0,
        "close_s": round(close_n * dt, 6),
        "far_s": round(far_n * dt, 6),
        "max_speed_mps": float(s.max_speed_mps),
        "speed_violations": sum(1 for r in ticks if r.cmd_speed > v_lim),
        "max_backward_speed_mps": float(s.max_backward_speed_mps),
        "backward_ticks": sum(
            1 for r in ticks if r.phase == "TRANSPORT" and r.cmd_backward > BACKWARD_THRESHOLD
        ),
        "max_sog_mps": float(s.max_sog_mps),
        "set_activations": on,
        "set_deactivations": off,
        "merge_ticks": len(merged),
        "solver_fallbacks": fallbacks,
        "solver_failures": failures,
        "max_switch_gap_s": float(s.max_switch_gap_s),
        "link_lost": s.link.lost if s.link is not None else 0,
        "merge_us_median": float(np.median(times)) if times.size else math.nan,
        "merge_us_p95": float(np.percentile(times, 95)) if times.size else math.nan,
        "tick_us": float(s.tick_us),
        "sim_wall_s": float(s.wall_s),
    }


def path_samples(result: MissionResult) -> dict[str, list[float]]:
    """Both boats' true positions every :data:`PATH_INTERVAL_S` [s, m] (for the path figure)."""
    port, stbd = result.truth["port"], result.truth["starboard"]
    n = min(len(port), len(stbd))
    dt = float(port[1, 0] - port[0, 0]) if n > 1 else 0.1
    step = max(1, round(PATH_INTERVAL_S / dt))
    idx = list(range(0, n, step))
    if n and idx[-1] != n - 1:
        idx.append(n - 1)
    return {
        "t": [round(float(port[i, 0]), 6) for i in idx],
        "x_port": [float(port[i, 1]) for i in idx],
        "y_port": [float(port[i, 2]) for i in idx],
        "x_starboard": [float(stbd[i, 1]) for i in idx],
        "y_starboard": [float(stbd[i, 2]) for i in idx],
    }
