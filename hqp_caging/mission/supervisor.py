"""Per-vessel supervisor: the finite-state machine of the caging mission (paper III-A, VI).

Each vessel runs its own :class:`Supervisor` on its own belief (its estimate,
the last message from its peer, the target's last known position). At every
merger tick the supervisor decides the phase and hands the merger the task
priority list, the desired values and the hard limits of that phase
(:class:`Plan`). Phases, in mission order:

* ``INIT``: wait until this vessel's estimator has data and the peer has
  reported that it is ready too;
* ``APPROACH``: barycenter to the target, formation angle along the
  barycenter -> target direction, separation kept below the distance bound;
* ``OVERTAKE``: move along the advancing direction fixed at the switch until
  the barycenter is more than ``overtake_past_m`` past the target's initial
  position (with an active target: until the target also reports it is caged);
* ``TRANSPORT``: barycenter to the goal, no backward motion (the paper's rule;
  by default HQP keeps the no-backward bound in APPROACH and OVERTAKE too,
  see ``no_backward_phases``: it makes the formation wheel forward through
  large turns instead of reversing one boat, which fouls a rope). With an
  object, the object is steered to the goal; if it comes no closer (by
  ``transport_stall_progress_m``) for ``transport_stall_s`` while within half
  a rope length of the goal, a *new pass* starts: OVERTAKE as a new attempt,
  its run measured from the barycenter, then TRANSPORT again. TRANSPORT
  ends in RELEASE when the object (barycenter without one) is within
  ``release_radius_m`` and no longer closing on the goal, within
  ``release_radius_m + release_pass_margin_m`` once the goal has passed
  behind the formation or the object recedes from it, or after
  ``release_dwell_s`` with the object hovering near it. An object judged
  ``lost_margin_m`` out of the rope's reach (:meth:`Supervisor._escape_margin`)
  for ``lost_ticks`` sends both back to APPROACH (a recapture);
* ``RELEASE``: stop for ``release_hold_s`` (with an object: open the
  formation), then ``DONE``.

A vessel switches on its own thresholds *or* when its peer reports a later
phase, so that both vessels switch together although they measure slightly
different errors (the paper's synchronisation rule). Two safety phases
interrupt the sequence and resume it:

* ``EMERGENCY``: the boats have crossed (the starboard vessel is on the port
  vessel's left, i.e. the rope would twist); the cross-avoidance task is
  raised above the orientation task with a stronger gain and the barycenter
  is held, until the formation is untwisted;
* ``HOLD``: no message from the peer for ``peer_timeout_s``; this vessel
  stops trying to follow the formation and holds its position (a saturated
  proportional return to the point where it lost its peer), and says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.control.merger import VelocityLimits
from hqp_caging.control.tasks import (
    BarycenterTask,
    CollisionTask,
    CrossTask,
    DistanceTask,
    OrientationTask,
    Task,
)
from hqp_caging.interfaces.geometry import wrap_angle
from hqp_caging.interfaces.phase import MISSION_ORDER, Phase
from hqp_caging.mission.config import GainConfig, SupervisorConfig

__all__ = ["Belief", "Phase", "Plan", "Supervisor", "VesselInfo", "cross_value"]

Role = Literal["port", "starboard"]


@dataclass(frozen=True)
class VesselInfo:
    """What is known of one vessel.

    Attributes:
        position: (x, y) [m], local frame.
        velocity: (vx, vy) [m/s] over ground.
        heading: yaw [rad], ENU.
        phase: its supervisor phase (for the peer, as last reported).
        ready: its estimator has data (INIT done on its side).
        age_s: age of the information [s] (0 for the own estimate).
        attempt: its capture attempt (recaptures increase it).
    """

    position: tuple[float, float]
    velocity: tuple[float, float]
    heading: float
    phase: Phase = Phase.INIT
    ready: bool = True
    age_s: float = 0.0
    attempt: int = 0


@dataclass(frozen=True)
class Belief:
    """A vessel's view of the world at one merger tick.

    Attributes:
        t: time [s].
        own: own estimate (``ready`` False while the estimator is stale).
        peer: last message from the peer, or None if none has arrived yet.
        peer_silent_s: time since the last peer message [s] (inf if never).
        target: target position [m]: its initial position, or its tracked reports.
        caged: the active target's report (None for a passive target).
        target_velocity: the target's estimated velocity over ground [m/s]
            (zero for a passive target).
    """

    t: float
    own: VesselInfo
    peer: VesselInfo | None
    peer_silent_s: float
    target: tuple[float, float]
    caged: bool | None = None
    target_velocity: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class Plan:
    """What the merger runs for this tick.

    Attributes:
        phase: current phase.
        tasks: priority list, highest first (empty when ``override`` is set).
        limits: hard limits for HQP (NSB uses the speed bound).
        p: stacked positions [p_port, p_starboard] of this vessel's belief [m].
        override: a direct own-velocity command [m/s] that bypasses the merger
            (INIT, RELEASE, DONE: zero; HOLD: return to the hold point).
        reason: why the phase changed at this tick (empty if it did not).
        barycenter_goal: desired barycenter [m] (for logs and figures).
        orientation_goal: desired formation angle [rad] (for logs and figures).
    """

    phase: Phase
    tasks: tuple[Task, ...]
    limits: VelocityLimits
    p: FloatArray
    override: tuple[float, float] | None = None
    reason: str = ""
    barycenter_goal: tuple[float, float] = (math.nan, math.nan)
    orientation_goal: float = math.nan


def twisted(p: FloatArray, port_heading: float, starboard_heading: float, margin: float) -> bool:
    """True when each vessel sees the other on the wrong side of its own heading.

    The rope is attached at the sterns: it twists when the starboard vessel
    is on the port vessel's left *and* the port vessel is on the starboard
    vessel's right, both by more than ``margin`` [m]. A single vessel turning
    around (one heading reversed) is not a twist.
    """
    return cross_value(p, port_heading) > margin and cross_value(p, starboard_heading) > margin


def cross_value(p: FloatArray, port_heading: float) -> float:
    """Lateral coordinate of the starboard vessel in the port vessel's frame [m].

    Negative when the starboard vessel is on the port's right (healthy), positive
    when it is on the port's left (crossed, the rope twists). Same quantity as
    the :class:`~hqp_caging.control.tasks.CrossTask` value.
    """
    ex, ey = -math.sin(port_heading), math.cos(port_heading)
    return float(ex * (p[2] - p[0]) + ey * (p[3] - p[1]))


def _unit(a: float) -> tuple[float, float]:
    return (math.cos(a), math.sin(a))


@dataclass
class Supervisor:
    """The finite-state machine of one vessel.

    Args:
        role: ``"port"`` or ``"starboard"``.
        goal: designated position [m].
        config: thresholds.
        gains: task gains.
        v_max: speed bound [m/s].
        polygon_sides: K of the speed polygon (HQP).
        speed_model: ``"polygon"`` or ``"cone"``.
        no_backward_phases: phases in which the no-backward-motion bound is on.
    """

    role: Role
    goal: tuple[float, float]
    config: SupervisorConfig = field(default_factory=SupervisorConfig)
    gains: GainConfig = field(default_factory=GainConfig)
    v_max: float = 1.5
    polygon_sides: int = 16
    speed_model: Literal["polygon", "cone"] = "polygon"
    no_backward_phases: frozenset[Phase] = frozenset(
        {Phase.APPROACH, Phase.OVERTAKE, Phase.TRANSPORT}
    )
    phase: Phase = Phase.INIT
    resume: Phase = Phase.INIT
    advance_dir: float = math.nan
    target0: tuple[float, float] | None = None
    hold_point: tuple[float, float] | None = None
    release_t: float = math.nan
    transitions: list[tuple[float, Phase, str]] = field(default_factory=list)
    #: Rate-limited orientation reference [rad] and its time [s].
    angle_ref: float = math.nan
    angle_ref_t: float = math.nan
    twist_ticks: int = 0
    #: A rope and an object: capture is judged and the object steered to the goal.
    caging: bool = False
    rope_length_m: float = 20.0
    #: Distance of the rope's attachment behind each vessel's position [m] (stern).
    stern_offset_m: float = 1.05
    #: Capture attempt, increased at each recapture; the peers follow the later one.
    attempt: int = 0
    overtake_ref: tuple[float, float] = (math.nan, math.nan)
    caged_ticks: int = 0
    uncaged_ticks: int = 0
    #: TRANSPORT with an object: closest the object has come to the goal [m] and when [s].
    best_gap: float = math.inf
    best_gap_t: float = math.nan
    #: Closest the object has come to the goal within the release radius [m].
    near_best: float = math.inf
    #: TRANSPORT with an object: (t [s], object-goal distance [m]) over the dwell window.
    gap_window: list[tuple[float, float]] = field(default_factory=list)
    #: A new pass (OVERTAKE entered from TRANSPORT): barycenter where the run started [m].
    pass_start: tuple[float, float] | None = None

    # ----------------------------------------------------------------- helpers
    def _stack(self, b: Belief) -> FloatArray:
        own = b.own.position
        peer = b.peer.position if b.peer is not None else own
        if b.peer is not None and b.peer.age_s > 0.0:  # extrapolate the peer's report
            age = min(b.peer.age_s, 2.0)
            peer = (peer[0] + b.peer.velocity[0] * age, peer[1] + b.peer.velocity[1] * age)
        pp, ps = (own, peer) if self.role == "port" else (peer, own)
        return np.array([pp[0], pp[1], ps[0], ps[1]])

    def _headings(self, b: Belief) -> tuple[float, float]:
        peer = b.peer.heading if b.peer is not None else b.own.heading
        return (b.own.heading, peer) if self.role == "port" else (peer, b.own.heading)

    def _reference(
        self, t: float, target_angle: float, current: float, rate_max: float
    ) -> tuple[float, float]:
        """Orientation reference and its rate [rad, rad/s].

        The reference turns toward ``target_angle`` at most at ``rate_max``
        [rad/s] and never leads the formation's current
        angle by more than ``orientation_lead_rad`` (anti-windup: the
        under-actuated boats turn slowly, and a reference that runs away makes
        the orientation task ask for large relative velocities, i.e. backward
        motion of one boat).
        """
        c = self.config
        if math.isnan(self.angle_ref):
            self.angle_ref, self.angle_ref_t = current, t
        dt = max(t - self.angle_ref_t, 0.0)
        err = wrap_angle(target_angle - self.angle_ref)
        step = max(-rate_max * dt, min(rate_max * dt, err))
        ref = wrap_angle(self.angle_ref + step)
        lead = wrap_angle(ref - current)
        if abs(lead) > c.orientation_lead_rad:
            ref = wrap_angle(current + math.copysign(c.orientation_lead_rad, lead))
        self.angle_ref, self.angle_ref_t = ref, t
        remaining = wrap_angle(target_angle - ref)
        rate = 0.0 if abs(remaining) < 1e-3 else math.copysign(rate_max, remaining)
        return ref, rate

    def _cage_margin(self, p: FloatArray, target: tuple[float, float]) -> float:
        """How far inside the rope's U the object (its report) is, by the vessels' judgement [m].

        The vessels do not see the rope: the U is taken as the region behind the
        line joining them, 0.5 m to three quarters of the rope length deep (the
        report lags the towed object), within their lateral span. Positive
        inside, negative outside (the distance to the nearest side).
        """
        d = p[2:4] - p[0:2]
        r = float(np.hypot(d[0], d[1]))
        if r < 1e-6:
            return -math.inf
        ux, uy = float(d[0]) / r, float(d[1]) / r
        ax, ay = -uy, ux
        rx = target[0] - 0.5 * float(p[0] + p[2])
        ry = target[1] - 0.5 * float(p[1] + p[3])
        along = rx * ax + ry * ay
        lateral = rx * ux + ry * uy
        depth = 0.75 * self.rope_length_m
        return min(-0.5 - along, along + depth, 0.5 * r - abs(lateral))

    def _escape_margin(
        self, p: FloatArray, headings: tuple[float, float], target: tuple[float, float]
    ) -> float:
        """How far the object (its report) is out of the rope's reach [m]; positive outside.

        The object can leave the cage only across the segment joining the sterns
        (it cannot pass through the rope), and a caged object lies within the
        ellipse whose foci are the sterns and whose major axis is the rope length
        (the rope runs from one stern around the object to the other). The margin
        is the larger of the object's distance in front of the stern line and its
        distance outside that ellipse (half the excess of the focal sum). Unlike
        :meth:`_cage_margin` it does not assume the U stays within the vessels'
        span, which it does not in turns, when the bight swings outward.
        """
        off = self.stern_offset_m
        spx = float(p[0]) - off * math.cos(headings[0])
        spy = float(p[1]) - off * math.sin(headings[0])
        ssx = float(p[2]) - off * math.cos(headings[1])
        ssy = float(p[3]) - off * math.sin(headings[1])
        dx, dy = ssx - spx, ssy - spy
        r = math.hypot(dx, dy)
        front = -math.inf
        if r > 1e-6:
            ax, ay = -dy / r, dx / r  # advancing direction: port -> starboard rotated +90 deg
            front = (target[0] - 0.5 * (spx + ssx)) * ax + (target[1] - 0.5 * (spy + ssy)) * ay
        focal = math.hypot(target[0] - spx, target[1] - spy) + math.hypot(
            target[0] - ssx, target[1] - ssy
        )
        return max(front, 0.5 * (focal - self.rope_length_m))

    def _closing(
        self, point: tuple[float, float], velocity: tuple[float, float]
    ) -> tuple[float, float] | None:
        """(closing, speed^2) of ``point`` on the goal, or None below 5 cm/s.

        ``closing`` [m^2/s] is (goal - point) . velocity: positive when it approaches.
        """
        vx, vy = velocity
        speed2 = vx * vx + vy * vy
        if speed2 < 0.05**2:
            return None
        return (self.goal[0] - point[0]) * vx + (self.goal[1] - point[1]) * vy, speed2

    def _release_gain(
        self, point: tuple[float, float], velocity: tuple[float, float], horizon_s: float = 3.0
    ) -> float:
        """How much closer to the goal [m] ``point`` gets moving on at ``velocity`` [m/s].

        Over at most ``horizon_s`` [s]; zero if it is moving away or barely moving.
        """
        motion = self._closing(point, velocity)
        if motion is None or motion[0] <= 0.0:
            return 0.0
        h = min(motion[0] / motion[1], horizon_s)
        gx, gy = self.goal[0] - point[0], self.goal[1] - point[1]
        return math.hypot(gx, gy) - math.hypot(gx - velocity[0] * h, gy - velocity[1] * h)

    def _receding(self, point: tuple[float, float], velocity: tuple[float, float]) -> bool:
        """True when ``point`` moves (faster than 5 cm/s) away from the goal."""
        motion = self._closing(point, velocity)
        return motion is not None and motion[0] <= 0.0

    def _dwelt(self, t: float, gap: float) -> bool:
        """True when the object has hovered near the goal for ``release_dwell_s``.

        Near: every estimate of the window within ``release_radius_m + 1.5`` m
        of the goal and their mean within ``release_radius_m +
        release_pass_margin_m`` (averaging a window of reports beats the
        puck's noise). The formation cannot hover, so an object held there is
        as close as this pass will bring it.
        """
        c = self.config
        self.gap_window.append((t, gap))
        while self.gap_window and self.gap_window[0][0] < t - c.release_dwell_s:
            self.gap_window.pop(0)
        if gap >= c.release_radius_m + 1.5:
            self.gap_window.clear()
            return False
        if t - self.gap_window[0][0] < c.release_dwell_s - 1e-6:
            return False
        mean = sum(g for _, g in self.gap_window) / len(self.gap_window)
        return mean < c.release_radius_m + c.release_pass_margin_m

    def _passed(self, p: FloatArray, point: tuple[float, float]) -> bool:
        """True when the goal is behind ``point`` along the formation's advancing direction."""
        d = p[2:4] - p[0:2]
        ax, ay = -float(d[1]), float(d[0])  # advancing direction (unnormalised)
        return (self.goal[0] - point[0]) * ax + (self.goal[1] - point[1]) * ay < 0.0

    def _passed_between(self, p: FloatArray, target: tuple[float, float]) -> bool:
        """True when the target lies behind the line joining the vessels, between them.

        With the formation advancing along a (normal to d = p_s - p_p), the
        target has passed between the boats when (target - barycenter) . a < 0
        and its offset along d is within r/2 - 1 m: the object is inside the
        rope's U even if the barycenter never came within the approach threshold
        (which, with a strong current, can leave the formation circling it).
        """
        d = p[2:4] - p[0:2]
        r = float(np.hypot(d[0], d[1]))
        if r < 1e-6:
            return False
        ux, uy = float(d[0]) / r, float(d[1]) / r
        ax, ay = -uy, ux  # advancing direction: d rotated by +90 deg
        rx = target[0] - 0.5 * float(p[0] + p[2])
        ry = target[1] - 0.5 * float(p[1] + p[3])
        along = rx * ax + ry * ay
        lateral = rx * ux + ry * uy
        return -self.config.approach_threshold_m < along < 0.0 and abs(lateral) < 0.5 * r - 1.0

    def _switch(self, t: float, phase: Phase, reason: str) -> str:
        self.phase = phase
        self.transitions.append((t, phase, reason))
        return reason

    def _limits(self, phase: Phase, p: FloatArray) -> VelocityLimits:
        axis = None
        if phase in self.no_backward_phases:
            d = p[2:4] - p[0:2]
            axis = wrap_angle(math.atan2(float(d[1]), float(d[0])) + math.pi / 2.0)
        return VelocityLimits(
            v_max=self.v_max,
            polygon_sides=self.polygon_sides,
            speed_model=self.speed_model,
            backward_axis=axis,
        )

    def _safety_tasks(self, p: FloatArray, axis: float) -> list[Task]:
        c, g = self.config, self.gains
        d = p[2:4] - p[0:2]
        r = float(np.hypot(d[0], d[1]))
        # On top of each other: separate along the formation's starboard side.
        fallback = (float(d[0] / r), float(d[1] / r)) if r > 1e-6 else _unit(axis - math.pi / 2)
        return [
            CollisionTask(bound=c.collision_bound_m, gain=g.collision, fallback=fallback),
            DistanceTask(bound=c.distance_bound_m, gain=g.distance, fallback=fallback),
            CrossTask(axis=axis, bound=-c.cross_margin_m, gain=g.cross),
        ]

    # -------------------------------------------------------------------- step
    def step(self, b: Belief) -> Plan:
        """Advance the state machine on belief ``b`` and return this tick's plan."""
        c = self.config
        p = self._stack(b)
        bary = (0.5 * (p[0] + p[2]), 0.5 * (p[1] + p[3]))
        headings = self._headings(b)
        reason = ""
        if self.target0 is None:
            self.target0 = b.target

        # ---- peer lost: hold (interrupts everything but INIT/DONE) ----
        if self.phase not in (Phase.INIT, Phase.DONE, Phase.HOLD):
            if b.peer_silent_s > c.peer_timeout_s:
                self.resume = self.phase
                self.hold_point = b.own.position
                reason = self._switch(
                    b.t, Phase.HOLD, f"no message from peer for {b.peer_silent_s:.1f} s"
                )
        elif self.phase is Phase.HOLD and b.peer_silent_s <= c.peer_timeout_s:
            reason = self._switch(b.t, self.resume, "peer heard again")

        if self.phase is Phase.HOLD:
            assert self.hold_point is not None
            return self._hold_plan(b, p, reason)

        # ---- synchronisation: follow a peer that reports a later phase ----
        peer_phase = b.peer.phase if b.peer is not None else Phase.INIT
        peer_attempt = b.peer.attempt if b.peer is not None else 0
        if (
            self.phase in MISSION_ORDER
            and peer_phase in MISSION_ORDER
            and self.phase is not Phase.INIT
            and (peer_attempt, peer_phase) > (self.attempt, self.phase)
        ):
            if peer_attempt > self.attempt:
                self.attempt = peer_attempt
                self.advance_dir = math.nan
                self.caged_ticks = self.uncaged_ticks = 0
            reason = self._enter(b, p, peer_phase, f"peer switched to {peer_phase.name}")
        elif self.phase is Phase.INIT:
            peer_ready = b.peer is not None and (b.peer.ready or b.peer.phase > Phase.INIT)
            if b.own.ready and peer_ready:
                start = (
                    peer_phase
                    if peer_phase in MISSION_ORDER and peer_phase > Phase.INIT
                    else (Phase.APPROACH)
                )
                reason = self._enter(b, p, start, "both vessels initialised")

        # ---- crossing: untwist, then resume ----
        moving = self.phase in (Phase.APPROACH, Phase.OVERTAKE, Phase.TRANSPORT)
        is_twisted = twisted(p, headings[0], headings[1], c.cross_margin_m)
        self.twist_ticks = self.twist_ticks + 1 if is_twisted else 0
        if moving and self.twist_ticks >= 3:
            self.resume = self.phase
            self.hold_point = bary
            reason = self._switch(b.t, Phase.EMERGENCY, "vessels crossed (rope twisted)")
        elif self.phase is Phase.EMERGENCY and not is_twisted:
            reason = self._switch(b.t, self.resume, "formation untwisted")

        # ---- own thresholds ----
        # Capture needs the object inside the U as the vessels see it; loss needs
        # it clearly (2 m) out of the rope's reach for a while: a false loss makes
        # the formation leave the object behind.
        margin = self._cage_margin(p, b.target) if self.caging else math.inf
        escape = self._escape_margin(p, headings, b.target) if self.caging else -math.inf
        self.caged_ticks = self.caged_ticks + 1 if margin > 0.0 else 0
        self.uncaged_ticks = self.uncaged_ticks + 1 if escape > c.lost_margin_m else 0
        if self.phase is Phase.APPROACH:
            if self.caging and self.caged_ticks >= c.caged_confirm_ticks:
                # e.g. after a false loss, or an object that drifted into the U
                reason = self._enter(b, p, Phase.OVERTAKE, "target already inside the U")
            elif math.dist(bary, b.target) < c.approach_threshold_m:
                reason = self._enter(b, p, Phase.OVERTAKE, "barycenter within threshold of target")
            elif self._passed_between(p, b.target):
                reason = self._enter(b, p, Phase.OVERTAKE, "target passed between the vessels")
        elif self.phase is Phase.OVERTAKE:
            assert self.target0 is not None
            ux, uy = _unit(self.advance_dir)
            ref = b.target if self.caging else self.target0
            if self.pass_start is not None:  # a new pass: measured from where the run began
                ref = self.pass_start
            past = (bary[0] - ref[0]) * ux + (bary[1] - ref[1]) * uy
            if past > c.overtake_past_m and (not self.caging or self.caged_ticks >= 2):
                what = "target" if self.pass_start is None else "the new pass's start"
                why = f"barycenter {past:.1f} m past {what}" + (
                    ", target caged" if self.caging else ""
                )
                reason = self._enter(b, p, Phase.TRANSPORT, why)
            elif self.caging and past > c.overtake_past_m + c.overtake_lead_m - 1.0:
                reason = self._retry(b, p, "overtake ended, target not caged: retry")
        elif self.phase is Phase.TRANSPORT:
            # With an object, steer the object (the reported target) to the goal.
            point = b.target if self.caging else bary
            gap = math.dist(point, self.goal)
            if gap < c.release_radius_m:
                self.near_best = min(self.near_best, gap)
            if self.caging and self.uncaged_ticks >= c.lost_ticks:
                reason = self._retry(b, p, "target lost during transport: recapture")
            elif gap < c.release_radius_m and (
                not self.caging
                or gap > self.near_best + 0.2
                or self._release_gain(point, b.target_velocity) < 0.3
            ):
                # With an object: not while it is still closing on the goal (released
                # near its closest approach, the estimate's error has more room).
                what = "object" if self.caging else "barycenter"
                reason = self._enter(b, p, Phase.RELEASE, f"{what} within release radius")
            elif self.caging and self._dwelt(b.t, gap):
                reason = self._enter(
                    b, p, Phase.RELEASE, f"object held near the goal for {c.release_dwell_s:.0f} s"
                )
            elif gap < c.release_radius_m + c.release_pass_margin_m and (
                self._passed(p, point) or (self.caging and self._receding(point, b.target_velocity))
            ):
                # The formation cannot reverse: once the goal is behind it (or the
                # object moves away from it), coming closer means a full circle;
                # release now.
                reason = self._enter(b, p, Phase.RELEASE, "goal passed within release margin")
            elif self.caging:
                if gap < self.best_gap - c.transport_stall_progress_m:
                    self.best_gap, self.best_gap_t = gap, b.t
                elif (
                    b.t - self.best_gap_t >= c.transport_stall_s and gap < 0.5 * self.rope_length_m
                ):
                    # The object hangs in the rope's bight while the formation, unable
                    # to hover or back up, circles the goal: run straight on for a new
                    # pass (OVERTAKE from here, announced to the peer as a new attempt).
                    self.attempt += 1
                    reason = self._enter(
                        b,
                        p,
                        Phase.OVERTAKE,
                        f"transport stalled: object {gap:.1f} m from the goal, no progress "
                        f"in {c.transport_stall_s:.0f} s: new pass",
                    )
        elif self.phase is Phase.RELEASE and b.t - self.release_t >= c.release_hold_s:
            reason = self._enter(b, p, Phase.DONE, "released")

        return self._plan(b, p, bary, headings, reason)

    def _retry(self, b: Belief, p: FloatArray, reason: str) -> str:
        """Back to APPROACH for a new capture attempt (announced to the peer)."""
        self.attempt += 1
        self.advance_dir = math.nan
        self.caged_ticks = self.uncaged_ticks = 0
        return self._enter(b, p, Phase.APPROACH, reason)

    def _enter(self, b: Belief, p: FloatArray, phase: Phase, reason: str) -> str:
        if phase is Phase.OVERTAKE or (phase > Phase.OVERTAKE and math.isnan(self.advance_dir)):
            d = p[2:4] - p[0:2]
            self.advance_dir = wrap_angle(math.atan2(float(d[1]), float(d[0])) + math.pi / 2.0)
            base = b.target if self.caging else self.target0
            self.overtake_ref = base if base is not None else b.target
        if phase is Phase.OVERTAKE:
            # from TRANSPORT (own stall or the peer's new pass): the object is already
            # in the U, so the run is measured from the barycenter, not the object
            if self.phase is Phase.TRANSPORT:
                self.pass_start = (0.5 * (p[0] + p[2]), 0.5 * (p[1] + p[3]))
            else:
                self.pass_start = None
        if phase is Phase.TRANSPORT:
            self.best_gap, self.best_gap_t = math.inf, b.t
            self.near_best = math.inf
            self.gap_window = []
            self.pass_start = None
        if phase is Phase.RELEASE:
            self.release_t = b.t
            self.hold_point = (0.5 * (p[0] + p[2]), 0.5 * (p[1] + p[3]))
        if phase is Phase.DONE and math.isnan(self.release_t):
            self.release_t = b.t
        return self._switch(b.t, phase, reason)

    def _hold_plan(self, b: Belief, p: FloatArray, reason: str) -> Plan:
        assert self.hold_point is not None
        ex = self.hold_point[0] - b.own.position[0]
        ey = self.hold_point[1] - b.own.position[1]
        dist = math.hypot(ex, ey)
        # Deadband of 2 m (an under-actuated boat cannot hold a point exactly),
        # then a proportional return saturated at half speed.
        if dist < 2.0:
            cmd = (0.0, 0.0)
        else:
            speed = min(0.2 * dist, 0.5 * self.v_max)
            cmd = (speed * ex / dist, speed * ey / dist)
        return Plan(Phase.HOLD, (), self._limits(Phase.HOLD, p), p, override=cmd, reason=reason)

    def _plan(
        self,
        b: Belief,
        p: FloatArray,
        bary: tuple[float, float],
        headings: tuple[float, float],
        reason: str,
    ) -> Plan:
        c, g = self.config, self.gains
        phase = self.phase
        limits = self._limits(phase, p)
        if phase is Phase.RELEASE and self.caging:
            # Open the formation behind the object: each vessel moves outward.
            d = p[2:4] - p[0:2]
            r = float(np.hypot(d[0], d[1]))
            sign = -1.0 if self.role == "port" else 1.0
            k = sign * c.release_open_speed_mps / max(r, 1e-6)
            cmd = (k * float(d[0]), k * float(d[1])) if r > 1e-6 else (0.0, 0.0)
            return Plan(phase, (), limits, p, override=cmd, reason=reason)
        if phase in (Phase.INIT, Phase.RELEASE, Phase.DONE):
            return Plan(phase, (), limits, p, override=(0.0, 0.0), reason=reason)
        if phase is Phase.APPROACH:
            goal = b.target
        elif phase is Phase.OVERTAKE:
            ux, uy = _unit(self.advance_dir)
            lead = c.overtake_past_m + c.overtake_lead_m
            ref = self.overtake_ref
            goal = (ref[0] + lead * ux, ref[1] + lead * uy)
        elif phase is Phase.TRANSPORT and self.caging:
            # Steer the object, not the barycenter: aim the barycenter past the goal
            # by the object's depth behind it (along the advancing direction).
            d = p[2:4] - p[0:2]
            r = float(np.hypot(d[0], d[1]))
            ax, ay = (-float(d[1]) / r, float(d[0]) / r) if r > 1e-6 else (0.0, 0.0)
            depth = (bary[0] - b.target[0]) * ax + (bary[1] - b.target[1]) * ay
            depth = min(max(depth, 0.0), 0.5 * self.rope_length_m)
            gx, gy = self.goal[0] - bary[0], self.goal[1] - bary[1]
            gn = math.hypot(gx, gy)
            ux, uy = (gx / gn, gy / gn) if gn > 1e-6 else (ax, ay)
            goal = (self.goal[0] + depth * ux, self.goal[1] + depth * uy)
        elif phase is Phase.TRANSPORT:
            goal = self.goal
        else:  # EMERGENCY: hold the barycenter where the crossing was found
            assert self.hold_point is not None
            goal = self.hold_point
        d = p[2:4] - p[0:2]
        current = wrap_angle(math.atan2(float(d[1]), float(d[0])) + math.pi / 2.0)
        if phase is Phase.OVERTAKE:
            aim = self.advance_dir
        else:
            dx, dy = goal[0] - bary[0], goal[1] - bary[1]
            # close to the goal the bearing is noise: keep the reference
            near = math.hypot(dx, dy) <= 2.0 * c.approach_threshold_m
            aim = self.angle_ref if near and not math.isnan(self.angle_ref) else math.atan2(dy, dx)
        turn = wrap_angle(aim - current)
        wheel = phase in (Phase.APPROACH, Phase.TRANSPORT) and abs(turn) > c.turn_first_rad
        rate_max = c.turn_first_rate_rad_s if wheel else c.orientation_rate_rad_s
        angle, rate = self._reference(b.t, aim, current, rate_max)
        safety = self._safety_tasks(p, angle)
        orientation = OrientationTask(desired=angle, gain=g.orientation, desired_rate=rate)
        bary_goal = goal
        if wheel:
            # Turn first: a large turn done on the spot would make the boats reverse
            # (and the rope foul), and a fast barycenter would orbit the goal; aim the
            # barycenter at a point close ahead, turn_first_rad off the formation's
            # heading, so the formation wheels forward slowly until it faces the goal.
            head = current + math.copysign(c.turn_first_rad, turn)
            bary_goal = (
                bary[0] + c.turn_lead_m * math.cos(head),
                bary[1] + c.turn_lead_m * math.sin(head),
            )
        barycenter = BarycenterTask(desired=bary_goal, gain=g.barycenter)
        if phase is Phase.EMERGENCY:
            collision, distance, _ = safety
            heading_mean = math.atan2(
                math.sin(headings[0]) + math.sin(headings[1]),
                math.cos(headings[0]) + math.cos(headings[1]),
            )
            cross = CrossTask(axis=heading_mean, bound=-c.cross_margin_m, gain=5.0 * g.cross)
            tasks: tuple[Task, ...] = (collision, distance, cross, barycenter)
        else:
            tasks = (*safety, orientation, barycenter)
        return Plan(
            phase,
            tasks,
            limits,
            p,
            reason=reason,
            barycenter_goal=goal,
            orientation_goal=angle,
        )
