"""What one mission produced, and its summary (``summary.json``).

Computed from the recorded true states and the agents' tick rows; shared by
the simulated mission (:mod:`hqp_caging.app.runner`) and the on-board node
(``boats.node``), which summarises its own belief. Imports no simulator
module.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from hqp_caging._types import FloatArray
from hqp_caging.app.scenario import Scenario
from hqp_caging.interfaces.phase import MOVING_PHASES, Phase
from hqp_caging.interfaces.records import ROPE_RECORD_COLUMNS
from hqp_caging.mission.records import TickRow, Transition
from hqp_caging.mission.supervisor import twisted
from hqp_caging.mission.supervisor.state import PathRecord

__all__ = [
    "LinkCounts",
    "MissionResult",
    "MissionSummary",
    "ObjectOutcome",
    "Replan",
    "TickSource",
    "made_good",
    "made_good_along",
    "phase_tracks",
    "replan_rows",
    "summarize",
]


@dataclass(frozen=True)
class LinkCounts:
    """The radio link's message counts over the mission (both directions)."""

    sent: int
    lost: int
    delivered: int


@dataclass(frozen=True)
class Replan:
    """One path planned within a phase or on a recapture (or a plan that failed).

    Attributes:
        t: mission time [s], rounded to the millisecond.
        vessel: who planned it.
        phase: the phase it was planned in.
        attempt: the capture attempt (0 for the first).
        reason: why.
    """

    t: float
    vessel: str
    phase: str
    attempt: int
    reason: str


@dataclass(frozen=True)
class ObjectOutcome:
    """How the towed object fared (judged on the object, runs with a rope).

    Attributes:
        captured: the capture monitor saw the object caged in the rope.
        delivered: captured, released, and within the goal radius at the first RELEASE.
        lost: the object left the rope and was never recaptured.
        object_goal_distance_m: object to goal at the first RELEASE (else at the end) [m].
        object_final_goal_distance_m: object to goal at the end [m].
        max_rope_tension_n: the rope's peak tension [N].
        capture_events: the monitor's events ``{t, event, since, depth_m}``.
    """

    captured: bool
    delivered: bool
    lost: bool
    object_goal_distance_m: float
    object_final_goal_distance_m: float
    max_rope_tension_n: float
    capture_events: list[dict[str, Any]]

    @property
    def success(self) -> bool:
        """Delivered and never lost."""
        return self.delivered and not self.lost


@dataclass
class MissionSummary:
    """The ``summary.json`` of a run (every key documented in docs/mission.md).

    Distances [m], speeds [m/s], times [s] on the mission clock, wall times on
    the host's. Without a rope, ``captured``/``delivered`` judge the
    barycenter; with one, :meth:`with_object` replaces them by the object's
    outcome. The optional blocks are written only when set.

    Attributes:
        approach_made_good_mps: speed made good on the approach [m/s] (see
            :func:`made_good`; NaN if TRANSPORT was never reached).
        transport_made_good_mps: speed made good on the transport [m/s] (NaN
            without a RELEASE).
        tick_us: median wall time of one supervisor + merger tick [us].
        merge_us: median wall time of the merge alone [us].
        wall_s: wall time of the mission loop [s].
        realtime_factor: simulated over wall time.
    """

    scenario: str
    controller: str
    solver: str
    seed: int
    success: bool
    captured: bool
    delivered: bool
    lost: bool
    stop_reason: str
    duration_s: float
    time_to_deliver_s: float
    final_goal_distance_m: float
    release_goal_distance_m: float
    min_distance_m: float
    max_distance_m: float
    crossed: bool
    max_speed_mps: float
    max_backward_speed_mps: float
    max_sog_mps: float
    approach_made_good_mps: float
    transport_made_good_mps: float
    transitions: list[Transition]
    max_switch_gap_s: float
    tick_us: float
    merge_us: float
    merger_fallbacks: int
    wall_s: float
    realtime_factor: float
    link: LinkCounts | None = None
    object: ObjectOutcome | None = None
    replans: list[Replan] | None = None
    rehearsal: dict[str, Any] | None = None
    node: dict[str, Any] | None = None

    def with_object(self, outcome: ObjectOutcome) -> None:
        """Judge the run on the towed object: its outcome replaces the barycenter's."""
        self.object = outcome
        self.captured = outcome.captured
        self.delivered = outcome.delivered
        self.lost = outcome.lost
        self.success = outcome.success

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``summary.json`` (the object outcome's keys at top level)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in _BLOCKS:
                if value is None:
                    continue
                if f.name == "object":
                    out.update(dataclasses.asdict(value))
                    continue
                if f.name == "replans":
                    value = [dataclasses.asdict(r) for r in value]
                elif f.name == "link":
                    value = dataclasses.asdict(value)
            elif f.name == "transitions":
                value = [tr.as_dict() for tr in value]
            out[f.name] = value
        return out


_BLOCKS = frozenset({"link", "object", "replans", "rehearsal", "node"})


@dataclass
class MissionResult:
    """Everything a run produced.

    Attributes:
        scenario: the scenario that ran.
        summary: what ``summary.json`` holds (see :func:`summarize`).
        ticks: one row per merger tick per vessel, in time order.
        truth: recorded series: ``"port"``/``"starboard"`` (true states, columns
            :data:`hqp_caging.sim.simulation.TRUTH_COLUMNS`), ``"<role>.lowlevel"``
            (:data:`hqp_caging.control.lowlevel.TELEMETRY_COLUMNS`) and, with a rope,
            ``"rope"`` (:attr:`RopeCoupling.columns`) and ``"rope_nodes"``.
        transitions: both vessels' phase transitions, in time order.
        diverged: the simulation stopped on a non-finite state (``summary.stop_reason``
            says where).
        plans: planned guidance's paths, (vessel, record) in time order
            (empty with point guidance).
    """

    scenario: Scenario
    summary: MissionSummary
    ticks: list[TickRow]
    truth: dict[str, FloatArray]
    transitions: list[Transition]
    diverged: bool = False
    plans: list[tuple[str, PathRecord]] = field(default_factory=list)


def replan_rows(plans: list[tuple[str, PathRecord]]) -> list[Replan]:
    """The ``replans`` of ``summary.json``, in time order.

    Every path planned within a phase or on a recapture (and every plan that
    failed).
    """
    return [
        Replan(round(r.t, 3), vessel, r.phase.name, r.attempt, r.reason)
        for vessel, r in plans
        if r.replan
    ]


class TickSource(Protocol):
    """What :func:`summarize` reads of a vessel: its tick rows and tick times."""

    @property
    def ticks(self) -> list[TickRow]:
        """One row per merger tick."""
        ...

    @property
    def tick_us(self) -> list[float]:
        """Wall time of each supervisor + merger tick that merged [us]."""
        ...


def summarize(
    scenario: Scenario,
    controller: str,
    solver: str,
    agents: Mapping[str, TickSource],
    truth: dict[str, FloatArray],
    transitions: list[Transition],
    stop_reason: str,
    duration: float,
    wall: float,
    goal: tuple[float, float],
    seed: int,
) -> MissionSummary:
    """The summary of a run (its keys documented in docs/mission.md)."""
    port, stbd = truth["port"], truth["starboard"]
    n = min(len(port), len(stbd))
    port, stbd = port[:n], stbd[:n]
    sep = np.hypot(stbd[:, 1] - port[:, 1], stbd[:, 2] - port[:, 2])
    bary = 0.5 * (port[:, 1:3] + stbd[:, 1:3])
    final_goal = float(np.hypot(*(bary[-1] - np.asarray(goal))))
    # nu is over ground (Fossen): |(u, v)| is the speed over ground, current included
    sog = [np.hypot(arr[:, 4], arr[:, 5]) for arr in (port, stbd)]
    first = {
        ph: min((r.t for r in transitions if r.state == ph), default=math.nan)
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
    transport = [r for r in ticks if r.phase == "TRANSPORT"]
    tick_us = [x for a in agents.values() for x in a.tick_us]
    merge_us = [r.merge_us for r in ticks if math.isfinite(r.merge_us)]
    captured = math.isfinite(first["TRANSPORT"])
    released = math.isfinite(first["RELEASE"])
    # Delivered: the (true) barycenter is within the goal radius when the vessels release.
    bary_track = np.column_stack([t_truth, bary])
    at_release = _at(bary_track, first["RELEASE"] if released else math.inf)
    release_goal = float(np.hypot(*(at_release - np.asarray(goal))))
    delivered = captured and released and release_goal <= scenario.goal.radius_m
    after = sep[moving] if moving.any() else sep
    sync = _sync_gaps(transitions)
    carried = _object_track(truth.get("rope"))
    if carried is None:  # without a rope the barycenter is what is carried
        carried = bary_track
    approach_mg, transport_mg = made_good(first, bary_track, carried, goal)
    fallbacks = sum(1 for r in ticks if r.fallback)
    return MissionSummary(
        scenario=scenario.name,
        controller=controller,
        solver=solver if controller == "hqp" else "",
        seed=seed,
        success=bool(delivered and not crossed),
        captured=captured,
        delivered=delivered,
        lost=False,
        stop_reason=stop_reason,
        duration_s=round(duration, 3),
        time_to_deliver_s=first["RELEASE"],
        final_goal_distance_m=final_goal,
        release_goal_distance_m=release_goal,
        min_distance_m=float(after.min()),
        max_distance_m=float(after.max()),
        crossed=crossed,
        max_speed_mps=max((r.cmd_speed for r in ticks), default=0.0),
        max_backward_speed_mps=max((r.cmd_backward for r in transport), default=0.0),
        max_sog_mps=float(max(s.max() for s in sog)),
        approach_made_good_mps=approach_mg,
        transport_made_good_mps=transport_mg,
        transitions=transitions,
        max_switch_gap_s=sync,
        tick_us=statistics.median(tick_us) if tick_us else math.nan,
        merge_us=statistics.median(merge_us) if merge_us else math.nan,
        merger_fallbacks=fallbacks,
        wall_s=round(wall, 3),
        realtime_factor=duration / wall if wall > 0 else math.inf,
    )


def _object_track(rope: FloatArray | None) -> FloatArray | None:
    """Rows ``t, x, y`` of the towed object (None without a rope record)."""
    if rope is None or len(rope) == 0:
        return None
    cols = ROPE_RECORD_COLUMNS
    return np.column_stack(
        [rope[:, 0], rope[:, cols.index("object_x")], rope[:, cols.index("object_y")]]
    )


def _at(track: FloatArray, t: float) -> FloatArray:
    """The row of ``track`` (time in column 0) at or just after ``t``, clamped to its end."""
    k = min(int(np.searchsorted(track[:, 0], t)), len(track) - 1)
    return np.asarray(track[k, 1:3], dtype=np.float64)


def made_good(
    first: Mapping[str, float],
    bary: FloatArray,
    carried: FloatArray,
    goal: tuple[float, float],
) -> tuple[float, float]:
    """Speeds made good on the approach and on the transport [m/s].

    * approach: from the formation's barycenter when APPROACH began to where
      the carried thing (the object with a rope, else the barycenter) was when
      TRANSPORT began, over the time between;
    * transport: from that point to the goal, over the time from TRANSPORT to
      the first RELEASE.

    Straight-line distances over elapsed time: a detour or a stall lowers them.
    NaN where a phase was not reached.

    Args:
        first: first time [s] each phase (by name) was entered, NaN if never.
        bary: rows ``t, x, y`` of the true barycenter [s, m].
        carried: rows ``t, x, y`` of what is carried [s, m].
        goal: goal position [m].
    """
    t_a, t_t, t_r = first["APPROACH"], first["TRANSPORT"], first["RELEASE"]
    if not (math.isfinite(t_a) and math.isfinite(t_t) and t_t > t_a and len(bary)):
        return math.nan, math.nan
    caught = _at(carried, t_t)
    approach = float(np.hypot(*(caught - _at(bary, t_a)))) / (t_t - t_a)
    if not (math.isfinite(t_r) and t_r > t_t):
        return approach, math.nan
    transport = float(np.hypot(*(np.asarray(goal) - caught))) / (t_r - t_t)
    return approach, transport


def made_good_along(
    first: Mapping[str, float],
    bary: FloatArray,
    carried: FloatArray,
) -> tuple[float, float]:
    """Speeds along the track flown on the approach and on the transport [m/s].

    The phases of :func:`made_good` (APPROACH -> TRANSPORT, TRANSPORT -> the
    first RELEASE), but the length of the track flown over the time instead
    of the straight line: the barycenter's track on the approach, the carried
    thing's (the object with a rope) on the transport. Their ratio to
    :func:`made_good` is how much longer than the straight line the track was;
    a stall lowers both. NaN where a phase was not reached.

    Args:
        first: first time [s] each phase (by name) was entered, NaN if never.
        bary: rows ``t, x, y`` of the true barycenter [s, m].
        carried: rows ``t, x, y`` of what is carried [s, m].
    """
    t_a, t_t, t_r = first["APPROACH"], first["TRANSPORT"], first["RELEASE"]
    if not (math.isfinite(t_a) and math.isfinite(t_t) and t_t > t_a and len(bary)):
        return math.nan, math.nan
    approach = _track_length(bary, t_a, t_t) / (t_t - t_a)
    if not (math.isfinite(t_r) and t_r > t_t and len(carried)):
        return approach, math.nan
    return approach, _track_length(carried, t_t, t_r) / (t_r - t_t)


def _track_length(track: FloatArray, t0: float, t1: float) -> float:
    """Length [m] of ``track`` (rows ``t, x, y``) between the times ``t0`` and ``t1`` [s]."""
    inside = track[(track[:, 0] >= t0) & (track[:, 0] <= t1), 1:3]
    if len(inside) < 2:
        return 0.0
    return float(np.hypot(*np.diff(inside, axis=0).T).sum())


def phase_tracks(result: MissionResult) -> tuple[dict[str, float], FloatArray, FloatArray]:
    """First entry time of every phase [s], the true barycenter's and the carried thing's tracks.

    The inputs of :func:`made_good` and :func:`made_good_along` for a finished
    run: rows ``t, x, y`` [s, m]; the carried thing is the object with a rope,
    else the barycenter.
    """
    first = {
        ph: min((r.t for r in result.transitions if r.state == ph), default=math.nan)
        for ph in Phase.__members__
    }
    port, stbd = result.truth["port"], result.truth["starboard"]
    n = min(len(port), len(stbd))
    bary = np.column_stack([port[:n, 0], 0.5 * (port[:n, 1:3] + stbd[:n, 1:3])])
    carried = _object_track(result.truth.get("rope"))
    return first, bary, bary if carried is None else carried


def _longest_run(mask: npt.NDArray[np.bool_]) -> int:
    best = run = 0
    for m in mask.tolist():
        run = run + 1 if m else 0
        best = max(best, run)
    return best


def _sync_gaps(transitions: list[Transition]) -> float:
    """Largest time between the two vessels entering the same mission phase [s]."""
    gaps = []
    for ph in (phase.name for phase in (*MOVING_PHASES, Phase.RELEASE)):
        ts = {r.vessel: r.t for r in transitions if r.state == ph}
        if len(ts) == 2:
            gaps.append(abs(ts["port"] - ts["starboard"]))
    return max(gaps, default=0.0)
