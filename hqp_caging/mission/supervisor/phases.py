"""One handler per phase: its own thresholds, its entry actions and its plan.

A handler is stateless: what a phase remembers lives in
:class:`~hqp_caging.mission.supervisor.state.SupervisorState`, and a handler
changes phase only through the :class:`Machine` it is given
(:meth:`Machine.enter` for a switch along the mission order,
:meth:`Machine.retry` for a new capture attempt). :data:`HANDLERS` maps every
phase to its handler.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from types import MappingProxyType
from typing import Protocol

from hqp_caging.control.tasks import BarycenterTask, CrossTask
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.supervisor.belief import Plan
from hqp_caging.mission.supervisor.formation import (
    DEGENERATE_M,
    Tick,
    goal_behind,
    passed_between,
)
from hqp_caging.mission.supervisor.guided import GuidedMachine, guided_plan
from hqp_caging.mission.supervisor.plans import (
    aim_at,
    formation_plan,
    limits,
    override_plan,
    safety_tasks,
    steer,
    unit_tuple,
)
from hqp_caging.mission.supervisor.setup import SupervisorSetup

__all__ = [
    "HANDLERS",
    "ApproachHandler",
    "DoneHandler",
    "EmergencyHandler",
    "HoldHandler",
    "InitHandler",
    "Machine",
    "OvertakeHandler",
    "PhaseHandler",
    "ReleaseHandler",
    "TransportHandler",
]

#: Tolerance on the length of the dwell window [s].
_TIME_EPS_S = 1e-6


class Machine(GuidedMachine, Protocol):
    """What a phase handler sees of the supervisor (what planned guidance sees, and more)."""

    def enter(self, k: Tick, phase: Phase, reason: str) -> str:
        """Switch to ``phase`` (on the mission order) with its entry actions; returns ``reason``."""
        ...

    def retry(self, k: Tick, reason: str) -> str:
        """Start a new capture attempt from APPROACH; returns ``reason``."""
        ...


class PhaseHandler(ABC):
    """The behaviour of one phase."""

    def advance(self, m: Machine, k: Tick) -> str:
        """Switch on this phase's own thresholds; the switch's reason, or "" for none."""
        return ""

    def on_enter(self, m: Machine, k: Tick) -> None:
        """Entry actions, run when the phase is entered along the mission order.

        Not run when EMERGENCY or HOLD resume the phase. ``m.state.phase`` is
        still the phase being left.
        """
        return None

    @abstractmethod
    def plan(self, m: Machine, k: Tick, reason: str) -> Plan:
        """The plan of the tick ``k`` in this phase; ``reason`` is the tick's switch reason."""


class InitHandler(PhaseHandler):
    """INIT: stopped until both vessels are ready.

    INIT ends by the synchronisation rule (both estimators have data, or the
    peer has already started), which the supervisor checks before any phase's
    own thresholds, so that the first mission phase judges the same tick.
    """

    def plan(self, m: Machine, k: Tick, reason: str) -> Plan:
        """Stop."""
        return override_plan(m.setup, k, Phase.INIT, reason)


class ApproachHandler(PhaseHandler):
    """APPROACH: barycenter to the target, the formation facing it."""

    def advance(self, m: Machine, k: Tick) -> str:
        """OVERTAKE once the target is inside the U, close to the barycenter or passed between."""
        s, ev = m.setup, m.state.evidence
        c = s.config
        if s.caging and ev.caged_ticks >= c.caged_confirm_ticks:
            # e.g. after a false loss, or an object that drifted into the U
            return m.enter(k, Phase.OVERTAKE, "target already inside the U")
        if math.dist(k.bary, k.target) < c.approach_threshold_m:
            return m.enter(k, Phase.OVERTAKE, "barycenter within threshold of target")
        if passed_between(k, k.target, c.approach_threshold_m, s.tuning.passed_between_inset_m):
            return m.enter(k, Phase.OVERTAKE, "target passed between the vessels")
        return ""

    def plan(self, m: Machine, k: Tick, reason: str) -> Plan:
        """Barycenter to the target, turning first if it is far off the formation's heading.

        With planned guidance: along the approach path (:mod:`.guided`).
        """
        s, st = m.setup, m.state
        if s.guidance.planned and (guided := guided_plan(m, k, Phase.APPROACH, reason)):
            return guided
        goal = k.target
        return formation_plan(s, st, k, Phase.APPROACH, goal, aim_at(s, st, k, goal), True, reason)


class OvertakeHandler(PhaseHandler):
    """OVERTAKE: straight on along the advancing direction fixed at the switch."""

    def on_enter(self, m: Machine, k: Tick) -> None:
        """A new pass (from TRANSPORT: the object is already in the U) runs from the barycenter."""
        st = m.state
        st.pass_start = k.bary if st.phase is Phase.TRANSPORT else None

    def advance(self, m: Machine, k: Tick) -> str:
        """TRANSPORT once ``overtake_past_m`` past the target (with an object: caged too).

        With an object that is not caged when the run nears its aim point: retry.
        """
        s, st = m.setup, m.state
        c, tu = s.config, s.tuning
        assert st.target0 is not None  # set at the first usable tick
        ux, uy = unit_tuple(st.advance_dir)
        ref = k.target if s.caging else st.target0
        if st.pass_start is not None:  # a new pass: measured from where the run began
            ref = st.pass_start
        past = (k.bary[0] - ref[0]) * ux + (k.bary[1] - ref[1]) * uy
        caged = not s.caging or st.evidence.caged_ticks >= tu.overtake_caged_ticks
        if past > c.overtake_past_m and caged:
            what = "target" if st.pass_start is None else "the new pass's start"
            why = f"barycenter {past:.1f} m past {what}" + (", target caged" if s.caging else "")
            return m.enter(k, Phase.TRANSPORT, why)
        if s.caging and past > c.overtake_past_m + c.overtake_lead_m - tu.overtake_retry_margin_m:
            return m.retry(k, "overtake ended, target not caged: retry")
        return ""

    def plan(self, m: Machine, k: Tick, reason: str) -> Plan:
        """Barycenter to a point ``overtake_past_m + overtake_lead_m`` ahead of the reference.

        With planned guidance: on along the approach path's extension (:mod:`.guided`).
        """
        s, st = m.setup, m.state
        if s.guidance.planned and (guided := guided_plan(m, k, Phase.OVERTAKE, reason)):
            return guided
        ux, uy = unit_tuple(st.advance_dir)
        lead = s.config.overtake_past_m + s.config.overtake_lead_m
        ref = st.overtake_ref
        goal = (ref[0] + lead * ux, ref[1] + lead * uy)
        return formation_plan(s, st, k, Phase.OVERTAKE, goal, st.advance_dir, False, reason)


class TransportHandler(PhaseHandler):
    """TRANSPORT: the object (the barycenter without one) to the goal.

    Ends in RELEASE (:meth:`release_reason`), back in APPROACH when the object
    is lost, or (point guidance) in a new pass (OVERTAKE, a new attempt) when
    it stalls near the goal.
    """

    def on_enter(self, m: Machine, k: Tick) -> None:
        """Start measuring the progress toward the goal."""
        m.state.progress.restart(k.t)
        m.state.pass_start = None

    def advance(self, m: Machine, k: Tick) -> str:
        """Recapture, release or a new pass, in that order of precedence."""
        s, st = m.setup, m.state
        point = k.target if s.caging else k.bary
        gap = math.dist(point, s.goal)
        if gap < s.config.release_radius_m:
            st.progress.near_best = min(st.progress.near_best, gap)
        if s.caging and st.evidence.uncaged_ticks >= s.config.lost_ticks:
            return m.retry(k, "target lost during transport: recapture")
        why = self.release_reason(m, k, point, gap)
        if why:
            return m.enter(k, Phase.RELEASE, why)
        # planned guidance re-plans instead of starting a new pass (:mod:`.guided`)
        return self._stall(m, k, gap) if s.caging and not s.guidance.planned else ""

    def release_reason(self, m: Machine, k: Tick, point: tuple[float, float], gap: float) -> str:
        """Why ``point`` (object or barycenter), ``gap`` [m] from the goal, is released, or "".

        Within ``release_radius_m`` and (with an object) no longer closing on
        the goal, released near its closest approach where the estimate's
        error has most room; or, with an object, held near the goal for
        ``release_dwell_s``; or within ``release_radius_m +
        release_pass_margin_m`` once the goal is behind the formation or the
        object recedes from it (the formation cannot reverse: coming closer
        would take a full circle).
        """
        s = m.setup
        c, tu = s.config, s.tuning
        if gap < c.release_radius_m and (
            not s.caging
            or self._rebounded(m, k, point, gap)
            or self._release_gain(m, point, k.b.target_velocity) < tu.release_min_gain_m
        ):
            return f"{'object' if s.caging else 'barycenter'} within release radius"
        if s.caging and self._dwelt(m, k.t, gap):
            return f"object held near the goal for {c.release_dwell_s:.0f} s"
        if gap < c.release_radius_m + c.release_pass_margin_m and (
            goal_behind(k, s.goal, point)
            or (s.caging and self._receding(m, point, k.b.target_velocity))
        ):
            return "goal passed within release margin"
        return ""

    def _rebounded(self, m: Machine, k: Tick, point: tuple[float, float], gap: float) -> bool:
        """True when the object, ``gap`` [m] from the goal, is past its closest approach.

        Farther than the closest approach within the release radius by
        ``release_rebound_m``; while the tracked velocity still closes on the
        goal, also by ``release_rebound_sigmas`` standard deviations of the
        tracked position (a rebound of the estimate alone, its noise, is not
        taken for one: the object would be released short of where it is
        still heading).
        """
        tu, pr = m.setup.tuning, m.state.progress
        rebound = gap - pr.near_best
        if rebound <= tu.release_rebound_m:
            return False
        motion = self._closing(m, point, k.b.target_velocity)
        if motion is None or motion[0] <= 0.0:
            return True
        return rebound > tu.release_rebound_m + tu.release_rebound_sigmas * k.b.target_std_m

    def _stall(self, m: Machine, k: Tick, gap: float) -> str:
        """A new pass when the object, near the goal, has come no closer for a while.

        The object hangs in the rope's bight while the formation, unable to
        hover or back up, circles the goal: run straight on for a new pass
        (OVERTAKE from here, announced to the peer as a new attempt).
        """
        s, st = m.setup, m.state
        c, pr = s.config, st.progress
        if gap < pr.best_gap - c.transport_stall_progress_m:
            pr.best_gap, pr.best_gap_t = gap, k.t
        elif (
            k.t - pr.best_gap_t >= c.transport_stall_s
            and gap < s.tuning.stall_radius_rope_fraction * s.rope_length_m
        ):
            st.attempt += 1
            return m.enter(
                k,
                Phase.OVERTAKE,
                f"transport stalled: object {gap:.1f} m from the goal, no progress "
                f"in {c.transport_stall_s:.0f} s: new pass",
            )
        return ""

    @staticmethod
    def _closing(
        m: Machine, point: tuple[float, float], velocity: tuple[float, float]
    ) -> tuple[float, float] | None:
        """(closing, speed^2) of ``point`` on the goal, or None below ``moving_speed_mps``.

        ``closing`` [m^2/s] is (goal - point) . velocity: positive when it approaches.
        """
        goal = m.setup.goal
        vx, vy = velocity
        speed2 = vx * vx + vy * vy
        if speed2 < m.setup.tuning.moving_speed_mps**2:
            return None
        return (goal[0] - point[0]) * vx + (goal[1] - point[1]) * vy, speed2

    def _release_gain(
        self, m: Machine, point: tuple[float, float], velocity: tuple[float, float]
    ) -> float:
        """How much closer to the goal [m] ``point`` gets moving on at ``velocity`` [m/s].

        Over at most ``release_gain_horizon_s`` [s]; zero if it is moving away
        or barely moving.
        """
        motion = self._closing(m, point, velocity)
        if motion is None or motion[0] <= 0.0:
            return 0.0
        h = min(motion[0] / motion[1], m.setup.tuning.release_gain_horizon_s)
        gx, gy = m.setup.goal[0] - point[0], m.setup.goal[1] - point[1]
        return math.hypot(gx, gy) - math.hypot(gx - velocity[0] * h, gy - velocity[1] * h)

    def _receding(
        self, m: Machine, point: tuple[float, float], velocity: tuple[float, float]
    ) -> bool:
        """True when ``point`` moves (faster than ``moving_speed_mps``) away from the goal."""
        motion = self._closing(m, point, velocity)
        return motion is not None and motion[0] <= 0.0

    @staticmethod
    def _dwelt(m: Machine, t: float, gap: float) -> bool:
        """True when the object has hovered near the goal for ``release_dwell_s``.

        Near: every estimate of the window within ``release_radius_m +
        release_dwell_band_m`` of the goal and their mean within
        ``release_radius_m + release_pass_margin_m`` (averaging a window of
        reports beats the report noise). The formation cannot hover, so an
        object held there is as close as this pass will bring it.
        """
        c, window = m.setup.config, m.state.progress.gap_window
        window.append((t, gap))
        while window and window[0][0] < t - c.release_dwell_s:
            window.pop(0)
        if gap >= c.release_radius_m + m.setup.tuning.release_dwell_band_m:
            window.clear()
            return False
        if t - window[0][0] < c.release_dwell_s - _TIME_EPS_S:
            return False
        mean = sum(g for _, g in window) / len(window)
        return mean < c.release_radius_m + c.release_pass_margin_m

    def plan(self, m: Machine, k: Tick, reason: str) -> Plan:
        """Barycenter to the goal; with an object, aimed past it by the object's depth.

        With planned guidance: along the transport path (:mod:`.guided`).
        """
        s, st = m.setup, m.state
        if s.guidance.planned and (guided := guided_plan(m, k, Phase.TRANSPORT, reason)):
            return guided
        goal = self._object_goal(s, k) if s.caging else s.goal
        return formation_plan(s, st, k, Phase.TRANSPORT, goal, aim_at(s, st, k, goal), True, reason)

    @staticmethod
    def _object_goal(s: SupervisorSetup, k: Tick) -> tuple[float, float]:
        """The barycenter's goal that steers the object, not the barycenter, to the goal [m].

        The barycenter aims past the goal by the object's depth behind it
        (along the advancing direction).
        """
        ax, ay = (-k.d[1] / k.r, k.d[0] / k.r) if k.r > DEGENERATE_M else (0.0, 0.0)
        depth = (k.bary[0] - k.target[0]) * ax + (k.bary[1] - k.target[1]) * ay
        depth = min(max(depth, 0.0), s.tuning.steer_depth_rope_fraction * s.rope_length_m)
        gx, gy = s.goal[0] - k.bary[0], s.goal[1] - k.bary[1]
        gn = math.hypot(gx, gy)
        ux, uy = (gx / gn, gy / gn) if gn > DEGENERATE_M else (ax, ay)
        return (s.goal[0] + depth * ux, s.goal[1] + depth * uy)


class ReleaseHandler(PhaseHandler):
    """RELEASE: stop (with an object: open the formation) for ``release_hold_s``, then DONE."""

    def on_enter(self, m: Machine, k: Tick) -> None:
        """Note when the release began."""
        m.state.release_t = k.t

    def advance(self, m: Machine, k: Tick) -> str:
        """DONE after ``release_hold_s``."""
        if k.t - m.state.release_t >= m.setup.config.release_hold_s:
            return m.enter(k, Phase.DONE, "released")
        return ""

    def plan(self, m: Machine, k: Tick, reason: str) -> Plan:
        """With an object, each vessel moves outward at ``release_open_speed_mps``; else stop."""
        s = m.setup
        if not s.caging:
            return override_plan(s, k, Phase.RELEASE, reason)
        # Open the formation behind the object: each vessel moves outward.
        sign = -1.0 if s.is_port else 1.0
        gain = sign * s.config.release_open_speed_mps / max(k.r, DEGENERATE_M)
        cmd = (gain * k.d[0], gain * k.d[1]) if k.r > DEGENERATE_M else (0.0, 0.0)
        return override_plan(s, k, Phase.RELEASE, reason, cmd)


class DoneHandler(PhaseHandler):
    """DONE: stopped for good."""

    def on_enter(self, m: Machine, k: Tick) -> None:
        """Entered without a RELEASE of its own (following the peer): the release is now."""
        if math.isnan(m.state.release_t):
            m.state.release_t = k.t

    def plan(self, m: Machine, k: Tick, reason: str) -> Plan:
        """Stop."""
        return override_plan(m.setup, k, Phase.DONE, reason)


class EmergencyHandler(PhaseHandler):
    """EMERGENCY: the vessels crossed; untwist while holding the barycenter.

    Left (to the interrupted phase) by the supervisor's twist check once the
    formation is untwisted.
    """

    def plan(self, m: Machine, k: Tick, reason: str) -> Plan:
        """Cross avoidance above the barycenter, along the mean heading, with a stronger gain."""
        s, st = m.setup, m.state
        assert st.emergency_point is not None  # set on entering EMERGENCY
        goal = st.emergency_point
        sg = steer(s, st, k, goal, aim_at(s, st, k, goal), wheel_ok=False)
        collision, distance, _ = safety_tasks(s, k, sg.angle)
        h = k.headings
        heading_mean = math.atan2(math.sin(h[0]) + math.sin(h[1]), math.cos(h[0]) + math.cos(h[1]))
        cross = CrossTask(
            axis=heading_mean,
            bound=-s.config.cross_margin_m,
            gain=s.tuning.emergency_cross_gain_factor * s.gains.cross,
        )
        barycenter = BarycenterTask(desired=sg.barycenter, gain=s.gains.barycenter)
        return Plan(
            Phase.EMERGENCY,
            (collision, distance, cross, barycenter),
            limits(s, k, Phase.EMERGENCY),
            k.p,
            reason=reason,
            barycenter_goal=goal,
            orientation_goal=sg.angle,
        )


class HoldHandler(PhaseHandler):
    """HOLD: the peer is silent; return to the point where it was lost and stay there.

    Left (to the interrupted phase) by the supervisor's link check once the
    peer is heard again.
    """

    def plan(self, m: Machine, k: Tick, reason: str) -> Plan:
        """A saturated proportional return to the hold point, with a deadband.

        An under-actuated boat cannot hold a point exactly: no command within
        ``hold_deadband_m``, else ``hold_gain_per_s`` per metre capped at
        ``hold_speed_fraction`` of the speed bound.
        """
        s, st = m.setup, m.state
        tu = s.tuning
        assert st.hold_point is not None  # set on entering HOLD
        own = k.b.own.position
        ex, ey = st.hold_point[0] - own[0], st.hold_point[1] - own[1]
        dist = math.hypot(ex, ey)
        if dist < tu.hold_deadband_m:
            cmd = (0.0, 0.0)
        else:
            speed = min(tu.hold_gain_per_s * dist, tu.hold_speed_fraction * s.v_max)
            cmd = (speed * ex / dist, speed * ey / dist)
        return override_plan(s, k, Phase.HOLD, reason, cmd)


#: The handler of every phase.
HANDLERS: Mapping[Phase, PhaseHandler] = MappingProxyType(
    {
        Phase.INIT: InitHandler(),
        Phase.APPROACH: ApproachHandler(),
        Phase.OVERTAKE: OvertakeHandler(),
        Phase.TRANSPORT: TransportHandler(),
        Phase.RELEASE: ReleaseHandler(),
        Phase.DONE: DoneHandler(),
        Phase.EMERGENCY: EmergencyHandler(),
        Phase.HOLD: HoldHandler(),
    }
)
