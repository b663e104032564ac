"""The supervisor: the checks every phase shares, then the current phase's handler."""

from __future__ import annotations

import math

from hqp_caging.control.merger import Role
from hqp_caging.guidance import prepare_compiled_reference
from hqp_caging.interfaces.phase import MISSION_ORDER, MOVING_PHASES, Phase, peer_is_ahead
from hqp_caging.mission.config import GainConfig, SupervisorConfig, SupervisorTuning
from hqp_caging.mission.supervisor.belief import Belief, Plan
from hqp_caging.mission.supervisor.formation import (
    Tick,
    cage_margin,
    escape_margin,
    observe,
    stack,
    twisted,
)
from hqp_caging.mission.supervisor.phases import HANDLERS
from hqp_caging.mission.supervisor.planning import INLINE, PlanRunner
from hqp_caging.mission.supervisor.plans import limits
from hqp_caging.mission.supervisor.setup import GuidanceSetup, SupervisorSetup
from hqp_caging.mission.supervisor.state import SupervisorState

__all__ = ["Supervisor"]

#: The phases a silent peer interrupts with HOLD.
_LINK_WATCHED = frozenset(Phase) - {Phase.INIT, Phase.DONE, Phase.HOLD}
_D = SupervisorSetup  # the defaults of the constructor's arguments


class Supervisor:
    """The finite-state machine of one vessel.

    Args:
        role: ``"port"`` or ``"starboard"``.
        goal: designated position [m].
        config: thresholds.
        gains: task gains.
        v_max: speed bound [m/s].
        caging: a rope and an object: capture is judged and the object steered to the goal.
        rope_length_m: rope length [m].
        stern_offset_m: distance of the rope's attachment behind each vessel's position [m].
        tuning: thresholds of the judgements.
        guidance: point or planned guidance, obstacles and boundary.
        planner: where planned guidance's path requests run (default: in the
            tick; a boat node passes a
            :class:`~hqp_caging.mission.supervisor.planning.BackgroundPlanner`).

    Raises:
        ConfigError: an argument out of range (see :class:`SupervisorSetup`).
    """

    def __init__(
        self,
        role: Role,
        goal: tuple[float, float],
        config: SupervisorConfig = _D.config,
        gains: GainConfig = _D.gains,
        v_max: float = _D.v_max,
        caging: bool = _D.caging,
        rope_length_m: float = _D.rope_length_m,
        stern_offset_m: float = _D.stern_offset_m,
        tuning: SupervisorTuning = _D.tuning,
        guidance: GuidanceSetup = _D.guidance,
        planner: PlanRunner = INLINE,
    ) -> None:
        self._setup = SupervisorSetup(
            role=role,
            goal=goal,
            config=config,
            gains=gains,
            tuning=tuning,
            v_max=v_max,
            caging=caging,
            rope_length_m=rope_length_m,
            stern_offset_m=stern_offset_m,
            guidance=guidance,
        )
        self._state = SupervisorState()
        self._planner = planner
        if guidance.planned:  # the compiled line-of-sight reference loads now, not in a tick
            prepare_compiled_reference()

    # ------------------------------------------------------------------ views
    @property
    def setup(self) -> SupervisorSetup:
        """The fixed configuration."""
        return self._setup

    @property
    def state(self) -> SupervisorState:
        """The mutable state."""
        return self._state

    @property
    def planner(self) -> PlanRunner:
        """Where planned guidance's path requests run."""
        return self._planner

    @property
    def config(self) -> SupervisorConfig:
        """The state machine's thresholds."""
        return self._setup.config

    @property
    def phase(self) -> Phase:
        """The current phase."""
        return self._state.phase

    @property
    def attempt(self) -> int:
        """The current capture attempt."""
        return self._state.attempt

    @property
    def transitions(self) -> list[tuple[float, Phase, str]]:
        """Every switch so far: (t [s], phase entered, reason)."""
        return self._state.transitions

    # ------------------------------------------------------------------- step
    def step(self, b: Belief) -> Plan:
        """Advance the state machine on belief ``b`` and return this tick's plan.

        Never raises on a belief with a non-finite number: such a belief is not
        used (the phase and its timers stay, the judgements' counts restart)
        and the plan is a stop.
        """
        st = self._state
        if st.target0 is None and all(map(math.isfinite, b.target)):
            st.target0 = b.target
        bad = b.invalid_field()
        if bad is not None:
            return self._unusable(b, bad)
        k = observe(b, self._setup)
        reason = self._check_link(k)
        if st.phase is Phase.HOLD:
            return HANDLERS[Phase.HOLD].plan(self, k, reason)
        reason = self._synchronise(k) or reason
        reason = self._check_twist(k) or reason
        self._weigh_evidence(k)
        reason = HANDLERS[st.phase].advance(self, k) or reason
        return HANDLERS[st.phase].plan(self, k, reason)

    # ------------------------------------------------------------ transitions
    def enter(self, k: Tick, phase: Phase, reason: str) -> str:
        """Switch to ``phase`` of the mission order with its entry actions; returns ``reason``.

        OVERTAKE, or a later phase reached without it, fixes the advancing
        direction (and the point the overtake is measured from).
        """
        st = self._state
        if phase is Phase.OVERTAKE or (phase > Phase.OVERTAKE and math.isnan(st.advance_dir)):
            st.advance_dir = k.axis
            base = k.target if self._setup.caging else st.target0
            st.overtake_ref = base if base is not None else k.target
        HANDLERS[phase].on_enter(self, k)
        return self._switch(k.t, phase, reason)

    def retry(self, k: Tick, reason: str) -> str:
        """Back to APPROACH for a new capture attempt (announced to the peer)."""
        self._state.new_attempt(self._state.attempt + 1)
        return self.enter(k, Phase.APPROACH, reason)

    def _switch(self, t: float, phase: Phase, reason: str) -> str:
        """Change phase without entry actions (interrupting or resuming); returns ``reason``."""
        self._state.phase = phase
        self._state.transitions.append((t, phase, reason))
        return reason

    # ---------------------------------------------------------- shared checks
    def _unusable(self, b: Belief, bad: str) -> Plan:
        """The plan for a belief with a non-finite number: stop, nothing else changes."""
        st = self._state
        st.evidence.clear()
        p, _ = stack(b, self._setup)
        return Plan(
            st.phase,
            (),
            limits(self._setup, None, st.phase),
            p,
            override=(0.0, 0.0),
            reason=f"belief not used: {bad} is not finite; stop",
        )

    def _check_link(self, k: Tick) -> str:
        """HOLD when the peer has been silent for ``peer_timeout_s``; resume once heard."""
        st, silent = self._state, k.b.peer_silent_s
        timeout = self._setup.config.peer_timeout_s
        if st.phase in _LINK_WATCHED:
            if silent > timeout:
                st.interrupted.append(st.phase)
                st.hold_point = k.b.own.position
                return self._switch(k.t, Phase.HOLD, f"no message from peer for {silent:.1f} s")
        elif st.phase is Phase.HOLD and silent <= timeout:
            return self._switch(k.t, st.interrupted.pop(), "peer heard again")
        return ""

    def _synchronise(self, k: Tick) -> str:
        """Follow a peer that reports a later phase; leave INIT once both vessels are ready."""
        st, peer = self._state, k.b.peer
        peer_phase = peer.phase if peer is not None else Phase.INIT
        peer_attempt = peer.attempt if peer is not None else 0
        if peer_is_ahead(st.phase, st.attempt, peer_phase, peer_attempt):
            if peer_attempt > st.attempt:
                st.new_attempt(peer_attempt)
            return self.enter(k, peer_phase, f"peer switched to {peer_phase.name}")
        if st.phase is Phase.INIT:
            peer_ready = peer is not None and (peer.ready or peer.phase > Phase.INIT)
            if k.b.own.ready and peer_ready:
                started = peer_phase in MISSION_ORDER and peer_phase > Phase.INIT
                return self.enter(
                    k, peer_phase if started else Phase.APPROACH, "both vessels initialised"
                )
        return ""

    def _check_twist(self, k: Tick) -> str:
        """EMERGENCY once the vessels are crossed for ``twist_confirm_ticks``; resume untwisted."""
        st, ev = self._state, self._state.evidence
        is_twisted = twisted(k.q, k.headings[0], k.headings[1], self._setup.config.cross_margin_m)
        ev.twist_ticks = ev.twist_ticks + 1 if is_twisted else 0
        if st.phase in MOVING_PHASES and ev.twist_ticks >= self._setup.tuning.twist_confirm_ticks:
            st.interrupted.append(st.phase)
            st.emergency_point = k.bary
            return self._switch(k.t, Phase.EMERGENCY, "vessels crossed (rope twisted)")
        if st.phase is Phase.EMERGENCY and not is_twisted:
            return self._switch(k.t, st.interrupted.pop(), "formation untwisted")
        return ""

    def _weigh_evidence(self, k: Tick) -> None:
        """Count the ticks with the object inside the U and out of the rope's reach.

        Capture needs the object inside the U as the vessels see it; loss needs
        it clearly (``lost_margin_m``) out of the rope's reach for a while: a
        false loss makes the formation leave the object behind.
        """
        s, ev = self._setup, self._state.evidence
        if s.caging:
            depth = s.tuning.cage_depth_rope_fraction * s.rope_length_m
            margin = cage_margin(k, k.target, s.tuning.cage_front_m, depth)
            escape = escape_margin(k, k.target, s.rope_length_m, s.stern_offset_m)
        else:
            margin, escape = math.inf, -math.inf
        ev.caged_ticks = ev.caged_ticks + 1 if margin > 0.0 else 0
        ev.uncaged_ticks = ev.uncaged_ticks + 1 if escape > s.config.lost_margin_m else 0
