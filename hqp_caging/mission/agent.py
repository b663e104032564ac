"""One vessel's on-board software: supervisor + merger + peer tracker, driver-agnostic.

An :class:`Agent` reads its own state estimate through a callable, commands
its low-level controller through another, and sends :class:`PeerMessage`
through a third; the simulator (:mod:`hqp_caging.app.runner`) and the on-board
node for real boats (``boats``) provide them. Nothing in a tick raises: an
invalid belief (NaN) or a failed merge gives the zero velocity with a logged
reason, and a stale own estimate stops the boat.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from hqp_caging.control.merger import Merger, MergeResult
from hqp_caging.errors import HqpCagingError
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.peer import PeerMessage
from hqp_caging.interfaces.phase import Phase, peer_is_ahead
from hqp_caging.mission.peer import PeerTracker
from hqp_caging.mission.records import TickRow, Transition
from hqp_caging.mission.supervisor import Belief, Plan, Supervisor, VesselInfo
from hqp_caging.mission.tracking import TargetTracker

__all__ = ["Agent"]

log = logging.getLogger(__name__)


@dataclass
class Agent:
    """One vessel's on-board software in the simulation.

    Attributes:
        role: ``"port"`` or ``"starboard"``.
        estimate: returns the own state estimate (``.stale`` when too old).
        command: gives the low-level loop a world-frame velocity ``(t, vx, vy)`` [s, m/s].
        send: sends a message to the peer ``(t, msg)``.
        supervisor: the vessel's state machine.
        merger: NSB or HQP.
        target: the target's known position [m] (its initial position; with an
            active target, the tracker's estimate once a report has come in).
        target_tracker: filter of the active target's reports.
    """

    role: str
    estimate: Callable[[], StateEstimate]
    command: Callable[[float, float, float], object]
    send: Callable[[float, PeerMessage], None]
    supervisor: Supervisor
    merger: Merger
    target: tuple[float, float]
    tracker: PeerTracker = field(default_factory=PeerTracker)
    seq: int = 0
    ticks: list[TickRow] = field(default_factory=list)
    tick_us: list[float] = field(default_factory=list)
    last_phase: Phase = Phase.INIT
    target_tracker: TargetTracker = field(default_factory=TargetTracker)
    last_attempt: int = 0
    last_result: MergeResult | None = None
    hold_since: float = math.nan

    # ------------------------------------------------------------------ link
    def message(self, t: float) -> PeerMessage:
        """The message this vessel sends at ``t`` [s]."""
        est = self.estimate()
        self.seq += 1
        return PeerMessage(
            sender=self.role,
            seq=self.seq,
            stamp=t,
            position=(est.x, est.y),
            velocity=(est.vx, est.vy),
            heading=est.psi,
            phase=self.supervisor.phase,
            ready=not est.stale,
            attempt=self.supervisor.attempt,
        )

    def receive_target(self, x: float, y: float, t: float) -> None:
        """Take a report of the active target's position [m] measured at ``t`` [s].

        Reports go through :attr:`target_tracker` (a constant-velocity Kalman
        filter: the puck is noisy and reports once a second, and the towed object
        moves). Non-finite and out-of-order reports are ignored.
        """
        self.target_tracker.update(x, y, t)

    def broadcast(self, t: float) -> None:
        """Periodic broadcast of the own state at ``t`` [s]."""
        self.send(t, self.message(t))

    def receive(self, messages: Iterable[PeerMessage], t: float) -> None:
        """Take messages received by ``t`` [s]; merge at once if the peer reports a later phase."""
        for msg in messages:
            self.tracker.receive(msg, t)
        latest = self.tracker.latest
        sup = self.supervisor
        if latest is not None and peer_is_ahead(
            sup.phase, sup.attempt, latest.phase, latest.attempt
        ):
            self.tick(t)

    def target_position(self, t: float) -> tuple[float, float]:
        """The target's position at ``t`` [s] [m]: tracked, or its known initial position."""
        if self.target_tracker.has_fix:
            return self.target_tracker.position(t)
        return self.target

    # --------------------------------------------------------------- control
    def belief(self, t: float, est: StateEstimate) -> Belief:
        """What this vessel knows at ``t`` [s]."""
        own = VesselInfo(
            position=(est.x, est.y),
            velocity=(est.vx, est.vy),
            heading=est.psi,
            phase=self.supervisor.phase,
            ready=not est.stale,
        )
        tracker = self.target_tracker
        if tracker.has_fix:  # target_position(t) and the velocity from one read
            target, velocity = tracker.position_and_velocity(t)
        else:
            target, velocity = self.target, tracker.velocity
        return Belief(
            t=t,
            own=own,
            peer=self.tracker.info(t),
            peer_silent_s=self.tracker.silent_for(t),
            target=target,
            target_velocity=velocity,
            target_std_m=self.target_tracker.position_std(t),
        )

    def tick(self, t: float) -> None:
        """Supervisor + merger: decide and command this vessel's velocity at ``t`` [s]."""
        est = self.estimate()
        plan: Plan | None = None
        note = ""
        merge_us = math.nan
        t0 = time.perf_counter()
        try:
            plan = self.supervisor.step(self.belief(t, est))
            if est.stale and plan.phase is not Phase.INIT:
                cmd = (0.0, 0.0)
                note = "own estimate stale: stop"
            elif plan.override is not None:
                cmd = plan.override
            else:
                tm = time.perf_counter()
                res = self.merger.merge(plan.tasks, plan.p, plan.limits)
                merge_us = (time.perf_counter() - tm) * 1e6
                self.last_result = res
                v = res.v.tolist()
                cmd = (v[0], v[1]) if self.role == "port" else (v[2], v[3])
                if res.fallbacks:
                    note = "; ".join(f"{e.backend}: {e.reason}" for e in res.fallbacks)
        except HqpCagingError as exc:  # invalid belief (e.g. NaN): stop, log, carry on
            cmd = (0.0, 0.0)
            note = f"tick failed safely: {exc}"
            log.warning("%s t=%.1f: %s", self.role, t, note)
        dt_us = (time.perf_counter() - t0) * 1e6
        if plan is not None and plan.override is None and not est.stale:
            self.tick_us.append(dt_us)
        self.command(t, cmd[0], cmd[1])
        phase = self.supervisor.phase
        if phase is not self.last_phase or self.supervisor.attempt != self.last_attempt:
            self.send(t, self.message(t))  # tell the peer at once
            self.last_attempt = self.supervisor.attempt
            self.last_phase = phase
        if phase is Phase.HOLD and math.isnan(self.hold_since):
            self.hold_since = t
        elif phase is not Phase.HOLD:
            self.hold_since = math.nan
        self.ticks.append(self._row(t, est, plan, cmd, note, merge_us))

    def _row(
        self,
        t: float,
        est: StateEstimate,
        plan: Plan | None,
        cmd: tuple[float, float],
        note: str,
        merge_us: float,
    ) -> TickRow:
        res = self.last_result if plan is not None and plan.override is None else None
        p0, p1, p2, p3 = plan.p.tolist() if plan is not None else (math.nan,) * 4
        axis = math.atan2(p3 - p1, p2 - p0) + math.pi / 2.0
        backward = max(0.0, -(math.cos(axis) * cmd[0] + math.sin(axis) * cmd[1]))
        return TickRow(
            t,
            self.role,
            self.supervisor.phase.name,
            est.x,
            est.y,
            est.psi,
            est.stale,
            p2 if self.role == "port" else p0,
            p3 if self.role == "port" else p1,
            plan.barycenter_goal[0] if plan is not None else math.nan,
            plan.barycenter_goal[1] if plan is not None else math.nan,
            plan.orientation_goal if plan is not None else math.nan,
            cmd[0],
            cmd[1],
            math.hypot(*cmd),
            backward,
            res.backend if res is not None else "",
            ",".join(res.active) if res is not None else "",
            bool(res.saturated) if res is not None else False,
            bool(res.fallbacks) if res is not None else False,
            note or (plan.reason if plan is not None else ""),
            merge_us,
        )

    def transitions(self) -> list[Transition]:
        """The phase transitions of this vessel so far, in time order."""
        return [Transition.of(self.role, t, ph, why) for t, ph, why in self.supervisor.transitions]
