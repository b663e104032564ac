"""The supervisor's mutable state: its phase and what it remembers between ticks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hqp_caging.guidance import (
    GuidanceReference,
    LosFollower,
    PlannedPath,
    ProgressMonitor,
    VirtualTarget,
)
from hqp_caging.interfaces.geometry import wrap_angle
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.records import PathRecord
from hqp_caging.mission.supervisor.planning import PendingPlan

__all__ = [
    "Evidence",
    "GuidedState",
    "OrientationReference",
    "PathRecord",
    "SupervisorState",
    "TransportProgress",
]


@dataclass
class OrientationReference:
    """The rate-limited orientation reference.

    Attributes:
        angle: the reference [rad] (NaN until the first formation plan).
        t: when it was last updated [s].
    """

    angle: float = math.nan
    t: float = math.nan

    def step(
        self,
        t: float,
        target_angle: float,
        current: float,
        rate_max: float,
        lead_max: float,
        settled: float,
    ) -> tuple[float, float]:
        """Move the reference toward ``target_angle`` at ``t`` [s]; its value and rate.

        The reference starts at the formation's ``current`` angle [rad], turns
        toward ``target_angle`` [rad] at most at ``rate_max`` [rad/s] and never
        leads ``current`` by more than ``lead_max`` [rad] (anti-windup: the
        under-actuated boats turn slowly, and a reference that runs away makes
        the orientation task ask for large relative velocities, i.e. backward
        motion of one boat). The rate [rad/s] is ``rate_max`` toward the
        target, zero once within ``settled`` [rad] of it.
        """
        if math.isnan(self.angle):
            self.angle, self.t = current, t
        dt = max(t - self.t, 0.0)
        err = wrap_angle(target_angle - self.angle)
        step = max(-rate_max * dt, min(rate_max * dt, err))
        ref = wrap_angle(self.angle + step)
        lead = wrap_angle(ref - current)
        if abs(lead) > lead_max:
            ref = wrap_angle(current + math.copysign(lead_max, lead))
        self.angle, self.t = ref, t
        remaining = wrap_angle(target_angle - ref)
        rate = 0.0 if abs(remaining) < settled else math.copysign(rate_max, remaining)
        return ref, rate


@dataclass
class Evidence:
    """Consecutive ticks of each judgement; an invalid belief clears them.

    Attributes:
        twist_ticks: ticks with the vessels crossed (the rope would twist).
        caged_ticks: ticks with the object inside the U (with an object).
        uncaged_ticks: ticks with the object out of the rope's reach.
    """

    twist_ticks: int = 0
    caged_ticks: int = 0
    uncaged_ticks: int = 0

    def clear(self) -> None:
        """Forget every count."""
        self.twist_ticks = self.caged_ticks = self.uncaged_ticks = 0


@dataclass
class TransportProgress:
    """TRANSPORT with an object: how close it has come to the goal.

    Attributes:
        best_gap: closest the object has come to the goal [m] ...
        best_gap_t: ... and when [s] (a stall is measured from it).
        near_best: closest it has come within the release radius [m].
        gap_window: (t [s], object-goal distance [m]) over the dwell window.
    """

    best_gap: float = math.inf
    best_gap_t: float = math.nan
    near_best: float = math.inf
    gap_window: list[tuple[float, float]] = field(default_factory=list)

    def restart(self, t: float) -> None:
        """Start measuring anew at ``t`` [s] (entering TRANSPORT)."""
        self.best_gap, self.best_gap_t = math.inf, t
        self.near_best = math.inf
        self.gap_window = []


@dataclass
class GuidedState:
    """Planned guidance: the path being followed and the history of plans.

    Attributes:
        key: (phase, attempt) the current path serves, None before the first.
        planned: the current path.
        follower: its line-of-sight follower.
        monitor: its progress monitor.
        reference: the last reference the follower gave.
        retry_t: a plan failed: when to try again [s] (NaN: none failed).
        virtual: the barycenter task's moving desired point on the path.
        anchor: where the object was when the approach path was planned [m]
            (None for a transport path): the approach path moves with the object.
        offset: the path frame's displacement [m]: the object's motion since
            the approach path was planned (frozen once the object is in the U),
            zero for a transport path.
        key_t: when the path of ``key`` was first asked for [s] (the object's
            velocity feed-forward is ramped in from then).
        records: every path planned, in order.
        pending: a path request submitted and not yet collected (only with a
            :class:`~hqp_caging.mission.supervisor.planning.BackgroundPlanner`).
    """

    key: tuple[Phase, int] | None = None
    planned: PlannedPath | None = None
    follower: LosFollower | None = None
    monitor: ProgressMonitor | None = None
    reference: GuidanceReference | None = None
    retry_t: float = math.nan
    virtual: VirtualTarget | None = None
    anchor: tuple[float, float] | None = None
    offset: tuple[float, float] = (0.0, 0.0)
    key_t: float = math.nan
    records: list[PathRecord] = field(default_factory=list)
    pending: PendingPlan | None = None

    @property
    def replans(self) -> list[PathRecord]:
        """The paths planned within a phase or on a recapture."""
        return [r for r in self.records if r.replan]


@dataclass
class SupervisorState:
    """Everything the supervisor changes as the mission goes.

    Attributes:
        phase: the current phase.
        interrupted: the phases EMERGENCY and HOLD interrupted, innermost
            last; leaving one resumes the last (HOLD inside EMERGENCY resumes
            EMERGENCY, which then resumes its phase).
        attempt: capture attempt, increased at each recapture and new pass;
            the peers follow the later one.
        transitions: (t [s], phase entered, reason), in order.
        target0: the target's position at the first usable tick [m].
        hold_point: where HOLD returns to: the own position when the peer
            fell silent [m].
        emergency_point: where EMERGENCY holds the barycenter: the barycenter
            when the crossing was found [m].
        release_t: when RELEASE began [s].
        advance_dir: the advancing direction fixed on entering OVERTAKE [rad]
            (NaN until then, and after a recapture).
        overtake_ref: the point OVERTAKE's aim is measured from [m].
        pass_start: a new pass (OVERTAKE entered from TRANSPORT): the
            barycenter where the run started [m].
        reference: the orientation reference.
        evidence: consecutive ticks of the capture, loss and twist judgements.
        progress: TRANSPORT's progress toward the goal.
        guided: planned guidance's path and plans (unused with point guidance).
    """

    phase: Phase = Phase.INIT
    interrupted: list[Phase] = field(default_factory=list)
    attempt: int = 0
    transitions: list[tuple[float, Phase, str]] = field(default_factory=list)
    target0: tuple[float, float] | None = None
    hold_point: tuple[float, float] | None = None
    emergency_point: tuple[float, float] | None = None
    release_t: float = math.nan
    advance_dir: float = math.nan
    overtake_ref: tuple[float, float] = (math.nan, math.nan)
    pass_start: tuple[float, float] | None = None
    reference: OrientationReference = field(default_factory=OrientationReference)
    evidence: Evidence = field(default_factory=Evidence)
    progress: TransportProgress = field(default_factory=TransportProgress)
    guided: GuidedState = field(default_factory=GuidedState)

    def new_attempt(self, attempt: int) -> None:
        """Start capture attempt ``attempt``: forget the advancing direction and the capture."""
        self.attempt = attempt
        self.advance_dir = math.nan
        self.evidence.caged_ticks = self.evidence.uncaged_ticks = 0
