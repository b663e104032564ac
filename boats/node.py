"""The on-board node: one boat's supervisor, merger and low-level loop on the vehicle clock.

A :class:`Node` wires the project's driver-agnostic
:class:`~hqp_caging.mission.agent.Agent` (supervisor + merger + peer tracker) to a
:class:`~boats.driver.Driver` and a :class:`~boats.link.PeerLink`, and runs
its layers at their rates in *vehicle* time, like the simulator's scheduler
(paper Figure 7):

======================  ============================  ==========================
layer                   rate (vehicle time)           what
======================  ============================  ==========================
own estimate            every loop iteration          autopilot telemetry -> ENU
peer receive            every iteration (select)      authenticated datagrams
object report           every iteration               FOLLOW_TARGET fixes (driver)
safety                  every iteration               link, GPS fix, geofence
supervisor + merger     ``mission.merger_rate_hz``    :meth:`Agent.tick`
peer send               ``link.rate_hz``              :meth:`Agent.broadcast`
setpoint resend         ``driver.setpoint_rate_hz``   GUIDED keeps its target
low-level loop          ``mission.control_rate_hz``   manual/RC paths only
record                  ``mission.control_rate_hz``   own and peer track
======================  ============================  ==========================

Start: connect, wait for telemetry and the vehicle clock, switch to GUIDED
(setpoint path) or MANUAL (own low-level loop) and arm. End: both vessels
done, a hold of :data:`hqp_caging.app.builders.HOLD_ABORT_S` (peer lost), a safety
stop (after ``safety.stop_linger_s``; a peer never heard within
``safety.peer_wait_s`` is one), the scenario's duration, SIGINT / SIGTERM
(also during start-up), or an exception in any layer (a node fault: exit
status 1). In every case, in this order, the boat is stopped (zero command,
HOLD), the peer is told when the stop is not the mission's plan (a message
with the stop flag and code), the motors are disarmed, the records are
written, and the reason is in ``summary.json`` (``stop_reason``).

Every velocity command passes the :class:`~boats.safety.CommandGate` before
the driver: non-finite -> safety stop, too fast -> clamped to ``v_max``,
leading out of the fence -> refused. Commands to the autopilot in the loop
do not wait for their acknowledgement (a missing one is an event).

Outputs in ``--out``: written as the mission runs, ``node.jsonl`` (events,
ticks, transitions, tracks, planned paths, one JSON line each, flushed as written) and
``log.mcap`` (:class:`hqp_caging.app.mcaplog.MissionLog`, on disk at least every
second), so a killed node leaves its records up to its last second; at the
end ``summary.json``, ``timeseries.csv`` and the four figures as
:func:`hqp_caging.app.report.write_outputs` writes them, from this node's
belief (own telemetry and the peer's messages, not ground truth), and
``node.json`` (everything, for :mod:`boats.rehearse`), both JSON files
written atomically.
"""

from __future__ import annotations

import gc
import logging
import math
import signal
import statistics
import threading
import time
import traceback
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from boats.config import BoatConfig
from boats.driver import CommandMode, Driver, estimate_from_state
from boats.errors import DriverError, PacketError
from boats.link import STOP_CODES, PeerLink, check_position
from boats.rejects import RejectLog
from boats.safety import CommandGate, SafetyEvent, SafetyMonitor
from hqp_caging.app.builders import HOLD_ABORT_S, build_merger, build_supervisor, lowlevel_config
from hqp_caging.app.logio import LineLog, write_json_atomic
from hqp_caging.app.mcaplog import MissionLog
from hqp_caging.app.results import MissionResult, replan_rows, summarize
from hqp_caging.app.scenario import Scenario
from hqp_caging.control.hqp import HQPMerger
from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.interfaces.actuation import STOP
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.hull import qboat_params
from hqp_caging.interfaces.peer import PeerMessage
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.agent import Agent
from hqp_caging.mission.records import PathRecord, Transition
from hqp_caging.mission.supervisor.planning import INLINE, BackgroundPlanner, PlanRunner
from hqp_caging.mission.tracking import TargetTracker

__all__ = ["DONE_LINGER_S", "Node", "NodeResult", "write_node_outputs"]

log = logging.getLogger(__name__)

#: After DONE, keep telling the peer for this long [s, vehicle time].
DONE_LINGER_S = 2.0
#: Time comparisons on the vehicle clock (Unix seconds in float64 resolve ~0.2 us) [s].
TIME_EPS = 1e-6
#: Copies of the final stop message to the peer (the link may lose some).
STOP_COPIES = 3
#: Longest wall time spent at shutdown waiting for the autopilot's acknowledgements [s].
SHUTDOWN_ACK_S = 3.0
_STOP_NUMBERS = {v: k for k, v in STOP_CODES.items()}


class _CancelledError(Exception):
    """A signal arrived during start-up."""


@dataclass
class NodeResult:
    """What a node run produced.

    Attributes:
        role: ``"port"`` or ``"starboard"``.
        status: exit status (0: the run ended as planned or by a signal).
        stop_reason: why the run ended.
        mission: this node's :class:`MissionResult` (belief, not ground truth).
        record: plain data of the run (``node.json``).
        streamed: files the node wrote during the run (``node.jsonl``, ``log.mcap``).
    """

    role: str
    status: int
    stop_reason: str
    mission: MissionResult | None
    record: dict[str, Any] = field(default_factory=dict)
    streamed: list[Path] = field(default_factory=list)


class Node:
    """One boat's on-board software (see the module docstring).

    Args:
        role: ``"port"`` or ``"starboard"``.
        scenario: the mission (both boats run the same file).
        driver: the vehicle.
        link: the peer link (its epoch is set when the vehicle clock is known).
        config: boat configuration.
        controller: ``"nsb"`` or ``"hqp"`` (default: the scenario's).
        solver: HQP backend (default: the scenario's).
        out: directory of the records written during the run (None: none).
    """

    def __init__(
        self,
        role: str,
        scenario: Scenario,
        driver: Driver,
        link: PeerLink,
        config: BoatConfig | None = None,
        controller: str | None = None,
        solver: str | None = None,
        out: Path | None = None,
    ) -> None:
        self.role = role
        self.scenario = scenario
        self.driver = driver
        self.link = link
        self.config = config or BoatConfig()
        self.mode = self.config.driver.command_mode
        sc = scenario.controller
        #: Path requests run on a worker thread when the vehicle's clock runs on
        #: meanwhile (a plan in the loop would stall the safety checks and setpoints).
        self.planner: PlanRunner = BackgroundPlanner(f"{role}.planner") if driver.paced else INLINE
        self.controller = controller or sc.kind
        self.solver = solver or sc.solver
        merger = build_merger(sc, self.controller, self.solver)
        if isinstance(merger, HQPMerger):
            merger.prepare()  # the fallbacks' compiled loops load now, not at the first fallback
        self.agent = Agent(
            role,
            estimate=self._estimate,
            command=self._command,
            send=self._send,
            supervisor=build_supervisor(scenario, role, self.planner),
            merger=merger,
            target=scenario.local(scenario.target),
            target_tracker=TargetTracker(noise_m=scenario.target.noise_m),
        )
        self.safety = SafetyMonitor(self.config.safety, scenario.geo_origin)
        self.gate = CommandGate(sc.v_max, self.safety, self.config.safety.fence_lookahead_s)
        self.out = out
        self._lines: LineLog | None = None
        self._mcap: MissionLog | None = None
        self._cursors = {"ticks": 0, "own": 0, "peer": 0, "transitions": 0, "plans": 0}
        #: (node time [s], period [s]) of each run of the control-rate layer after the first.
        self.periods: list[tuple[float, float]] = []
        self._last_rec = math.nan
        self._fault: str | None = None
        self.lowlevel: LowLevelController | None = None
        self.stop_speed = scenario.mission.stop_speed_mps
        if self.mode is not CommandMode.SETPOINT:
            self.lowlevel = LowLevelController(
                qboat_params(), lowlevel_config(scenario), name=f"{role}.lowlevel"
            )
        self._target_seq = 0
        self.target_reports = 0
        #: Object reports refused (see :meth:`_target`), by reason.
        self.target_rejects = RejectLog("target reports", log)
        self._target_anchor: tuple[float, float, float] | None = None
        self.epoch = math.nan
        self.t = 0.0
        self.t_start = math.nan
        nan = math.nan
        self._est = StateEstimate(0.0, nan, nan, nan, nan, nan, nan, math.inf, math.inf, True)
        self._cmd = (0.0, 0.0)
        self._next_setpoint = 0.0
        self._signal: str | None = None
        self._in_loop = False
        self._stopped = False
        self._stop_t = math.nan
        self._done_t = math.nan
        self.events: list[dict[str, Any]] = []
        self.own_track: list[tuple[float, ...]] = []
        self.peer_track: list[tuple[float, ...]] = []
        self.peer_stops: list[dict[str, Any]] = []
        self._last_peer_stop: int | None = None
        self.wall_s = 0.0

    # ------------------------------------------------------------ agent hooks
    def _estimate(self) -> StateEstimate:
        return self._est

    def _command(self, t: float, vx: float, vy: float) -> bool:
        vx, vy, event = self.gate.check(t, self._est, vx, vy)
        if event is not None:
            self._trip(event)
        if self._stopped:
            vx = vy = 0.0
        self._cmd = (vx, vy)
        if self._stopped:
            return True
        if self.mode is CommandMode.SETPOINT:
            if math.hypot(vx, vy) < self.stop_speed:  # creep: idle, as the own loop does
                self._cmd = (0.0, 0.0)
            self.driver.send_velocity(*self._cmd, self._heading())
            self._next_setpoint = t + 1.0 / self.config.driver.setpoint_rate_hz
        elif self.lowlevel is not None:
            self.lowlevel.set_command(t, vx, vy)
        return True

    def _send(self, t: float, msg: PeerMessage) -> None:
        self.link.send(t, msg, stop_code=self._stop_code())

    def _stop_code(self) -> int:
        """The stop code the peer is told (0: none)."""
        if self.safety.tripped is not None:
            return _STOP_NUMBERS.get(self.safety.tripped.kind, 5)
        if self._signal is not None:
            return _STOP_NUMBERS["operator stop"]
        return 0

    def _heading(self) -> float:
        psi = self._est.psi
        return psi if math.isfinite(psi) else 0.0

    # ------------------------------------------------------------------- run
    def _event(self, kind: str, **data: Any) -> None:
        row = {"t": round(self.t, 3), "kind": kind, **data}
        self.events.append(row)
        log.info("%s t=%.1f %s %s", self.role, self.t, kind, data)
        if self._lines is not None:
            self._lines.write({"type": "event", **row})

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self._signal = signal.Signals(signum).name if signum > 0 else str(signum)

    def _cancelled(self) -> bool:
        return self._signal is not None

    def run(self) -> NodeResult:
        """Run the mission; always stops the boat, tells the peer and keeps the records.

        Never raises for a failure of a layer: a :class:`DriverError` or any other
        exception ends the run with status 1 and the reason.
        """
        old: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, self._on_signal)
        wall0 = time.monotonic()
        status = 0
        reason = "not started"
        try:
            self._open_records()
            self._start()
            reason = self._loop()
        except _CancelledError:
            reason = f"operator stop ({self._signal})"
        except DriverError as exc:
            if self._signal is not None:
                reason = f"operator stop ({self._signal})"
            else:
                status = 1
                reason = str(exc)
                self._event("driver error", detail=str(exc))
        except Exception as exc:  # any layer: stop safely, tell the peer, keep the records
            status = 1
            reason = self._on_fault(exc)
        finally:
            self._shutdown()
            for signum, handler in old.items():
                signal.signal(signum, handler)
        self.wall_s = time.monotonic() - wall0
        return self._result(status, reason)

    def _on_fault(self, exc: Exception) -> str:
        """An exception escaped a layer: latch a "node fault" safety event; returns the reason."""
        what = f"{type(exc).__name__}: {exc}"
        self._fault = what
        tb = traceback.format_exception(exc)
        self.safety.trip(SafetyEvent(self.t, "node fault", what))  # logs one ERROR line
        try:
            self._event("node fault", detail=what, traceback="".join(tb[-6:]))
        except Exception:  # the records themselves failed: the reason still ends the run
            log.exception("%s: cannot record the fault", self.role)
        return f"node fault: {what}"

    def _open_records(self) -> None:
        """Open the records written during the run (``node.jsonl``, ``log.mcap``)."""
        if self.out is None:
            return
        self._lines = LineLog(self.out / "node.jsonl")
        self._lines.write(
            {
                "type": "start",
                "role": self.role,
                "driver": self.driver.name,
                "command": self.mode.value,
                "controller": self.controller,
                "solver": self.solver,
                "wall_unix": time.time(),
            }
        )
        self._mcap = MissionLog(self.out / "log.mcap", self.scenario, rope=False)

    def _start(self) -> None:
        dc = self.config.driver
        self.driver.open(dc.connect_timeout_s, cancel=self._cancelled)
        self.epoch = self.driver.now()
        self.link.epoch = self.epoch
        self.t = 0.0
        self._refresh()
        if self._lines is not None:
            self._lines.write({"type": "epoch", "epoch_unix": self.epoch})
        deadline = time.monotonic() + dc.connect_timeout_s
        while self._est.stale:  # position, attitude and a 3D fix (the autopilot's EKF is ready)
            if self._signal is not None:
                raise _CancelledError
            if time.monotonic() > deadline:
                raise DriverError("connect", "no usable position (3D fix) and attitude telemetry")
            self._wait(self.t + 0.1)
        self._event("connected", driver=self.driver.name, mode=self.driver.state().mode)
        if dc.arm:
            mode = self.mode.autopilot_mode
            self._retry(
                "set_mode",
                lambda: self.driver.request_mode(mode),
                lambda: self.driver.state().mode == mode,
                deadline,
            )
            self._retry(
                "arm",
                lambda: self.driver.request_arm(True),
                lambda: self.driver.state().armed,
                deadline,
            )
            self._event("armed", mode=mode)
        self.t_start = self.t
        gc.freeze()  # no full-GC pause over the import-time objects in the control loop

    def _retry(
        self,
        what: str,
        request: Callable[[], None],
        done: Callable[[], bool],
        deadline: float,
    ) -> None:
        """Ask until ``done()`` (pre-arm checks take time), retrying once a vehicle second.

        The request does not wait: the node keeps reading the vehicle and the
        signals while the autopilot answers.

        Raises:
            DriverError: still refused or unconfirmed at ``deadline`` (wall clock).
            _CancelledError: a signal arrived.
        """
        while True:
            self.driver.command_events()  # drop older outcomes
            request()
            t_retry, t_resend = self.t + 1.0, self.t + 5.0
            reason = ""
            while not done():
                if self._signal is not None:
                    raise _CancelledError
                if time.monotonic() > deadline:
                    raise DriverError(what, reason or "not confirmed by the vehicle")
                self._wait(self.t + 0.05)
                for ev in self.driver.command_events():
                    if ev.outcome != "accepted":
                        reason = f"{ev.outcome}: {ev.detail}"
                if (reason and self.t >= t_retry) or self.t >= t_resend:
                    self._event(f"{what} refused", reason=reason or "not confirmed")
                    break
            else:
                return

    def _wait(self, until: float) -> None:
        # in the loop a peer datagram ends the wait (it is read at once); before it, nobody reads
        # the link, so a waiting datagram would only make the wait spin
        also = (self.link.fileno(),) if self._in_loop else ()
        now = self.driver.wait(self.epoch + until, 0.05, also=also)
        self.t = max(self.t, now - self.epoch)
        self._refresh()

    def _refresh(self) -> None:
        self._est = estimate_from_state(
            self.driver.state(), self.scenario.geo_origin, self.t, self.epoch
        )

    def _loop(self) -> str:
        mc = self.scenario.mission
        periods = {  # in the simulator's priority order: peer, mission, control
            "tx": 1.0 / self.scenario.link.rate_hz,
            "tick": 1.0 / mc.merger_rate_hz,
            "ll": 1.0 / mc.control_rate_hz,
            "rec": 1.0 / mc.control_rate_hz,
        }
        t0 = self.t
        due = {name: self._grid(t0, period) for name, period in periods.items()}
        self._next_setpoint = t0
        agent = self.agent
        sc = self.config.safety
        arming = self.config.driver.arm
        self._in_loop = True
        while True:
            wake = min(*due.values(), self._next_setpoint)
            self._wait(wake)
            t = self.t
            agent.receive(self.link.receive(t), t)
            self._target()
            self._peer_stop()
            self._command_events()
            event = self.safety.check(t, self.driver.health(), self._est)
            if event is None and arming:
                event = self._autopilot_took_over(t)
            if event is None and arming and t - t0 >= sc.peer_wait_s and not self._peer_heard():
                event = SafetyEvent(
                    t, "peer never heard", f"no message from the peer in {sc.peer_wait_s:g} s"
                )
                self.safety.trip(event)
            if event is not None:
                self._trip(event)
            for name, period in periods.items():
                if t + TIME_EPS < due[name]:
                    continue
                due[name] += period
                if due[name] <= t:  # late (loaded machine): skip to the next slot
                    due[name] = self._grid(t + TIME_EPS, period)
                self._layer(name, t)
            if self.mode is CommandMode.SETPOINT and t + TIME_EPS >= self._next_setpoint:
                self._next_setpoint = t + 1.0 / self.config.driver.setpoint_rate_hz
                if not self._stopped:
                    self.driver.send_velocity(*self._cmd, self._heading())
            reason = self._finished(t, t0, mc.duration_s)
            if reason:
                return reason

    def _autopilot_took_over(self, t: float) -> SafetyEvent | None:
        """A safety event when the autopilot left the mode the node armed it in, or disarmed.

        Nothing the node does changes the mode once the loop runs (its own stop
        comes after the event), so another mode is the autopilot's own
        decision (a failsafe: GCS heartbeat, battery, fence) or a pilot's
        switch; the node does not fight it, it stops the mission and says why.
        """
        if self._stopped:
            return None
        st = self.driver.state()
        want = self.mode.autopilot_mode
        if st.armed and st.mode == want:
            return None
        why = f"mode {st.mode}" if st.mode != want else "disarmed"
        return SafetyEvent(t, "autopilot took over", f"{why}, not commanded by the node")

    def _peer_heard(self) -> bool:
        st = self.link.stats
        return st.accepted + st.peer_stopped > 0

    def _command_events(self) -> None:
        """Outcomes of the commands sent without waiting: a refusal or a missing ack is an event."""
        for ev in self.driver.command_events():
            if ev.outcome != "accepted":
                self._event(f"command {ev.outcome}", command=ev.command, detail=ev.detail)

    def _grid(self, t: float, period: float) -> float:
        """First node time >= ``t`` on the ``period`` grid of the vehicle clock [s].

        Both boats share the (GPS) vehicle clock, so aligning every layer to
        it makes the two nodes tick together, as the simulator's agents do,
        whenever each of them was started.
        """
        return math.ceil((self.epoch + t - TIME_EPS) / period) * period - self.epoch

    def _layer(self, name: str, t: float) -> None:
        if name == "tick":
            self.agent.tick(t)
        elif name == "tx":
            self.agent.broadcast(t)
        elif name == "ll":
            if self.lowlevel is not None and not self._stopped:
                out = self.lowlevel.update(t, self._est)
                self.driver.send_actuators(out)
        elif name == "rec":
            if not math.isnan(self._last_rec):
                self.periods.append((t, t - self._last_rec))
            self._last_rec = t
            self._record(t)
            self._write_records()
        else:
            raise ValueError(name)

    def _write_records(self, final: bool = False) -> None:
        """Append what is new to ``node.jsonl`` and ``log.mcap`` (when the node has ``out``)."""
        lines, agent, cur = self._lines, self.agent, self._cursors
        if lines is not None:
            for row in agent.ticks[cur["ticks"] :]:
                lines.write({"type": "tick", **row.as_dict()})
            cur["ticks"] = len(agent.ticks)
            for r in self.own_track[cur["own"] :]:
                lines.write({"type": "own", "row": r})
            cur["own"] = len(self.own_track)
            for r in self.peer_track[cur["peer"] :]:
                lines.write({"type": "peer", "row": r})
            cur["peer"] = len(self.peer_track)
            transitions = self._transitions()
            for tr in transitions[cur["transitions"] :]:
                lines.write({"type": "transition", **tr.as_dict()})
            cur["transitions"] = len(transitions)
        plans = self._plans()[cur["plans"] :]
        cur["plans"] += len(plans)
        if lines is not None:
            for plan in plans:
                lines.write({"type": "plan", **plan.as_dict()})
        if self._mcap is not None:
            other = "starboard" if self.role == "port" else "port"
            truth = {self.role: self.own_track, other: self.peer_track}
            self._mcap.feed(truth, [agent.ticks], [self._transitions()], final=final)
            self._mcap.plans([(self.role, plan) for plan in plans])

    def _plans(self) -> list[PathRecord]:
        """Every path this node's planned guidance made (and every plan that failed)."""
        return self.agent.supervisor.state.guided.records

    def _transitions(self) -> list[Transition]:
        return self.agent.transitions()

    def _record(self, t: float) -> None:
        peer = self.agent.tracker.latest
        e = self._est
        if peer is None or not math.isfinite(e.x):
            return
        out = self.lowlevel.output if self.lowlevel is not None else STOP
        self.own_track.append((t, e.x, e.y, e.psi, *_body(e.vx, e.vy, e.psi), e.r, *out))
        age = max(t - peer.stamp, 0.0)
        px = peer.position[0] + peer.velocity[0] * min(age, 2.0)
        py = peer.position[1] + peer.velocity[1] * min(age, 2.0)
        nan = math.nan
        self.peer_track.append(
            (t, px, py, peer.heading, *_body(*peer.velocity, peer.heading), nan, nan, nan, nan)
        )

    def _target(self) -> None:
        """Hand a new report of the object's position (driver: FOLLOW_TARGET) to the agent.

        A report is checked as the peer's positions are
        (:func:`boats.link.check_position` with the link's limits: inside the
        mission area, no further from the last accepted report than the
        object could have gone) and a report without a vehicle time is
        refused (``no_clock``); a rejected one is counted by reason
        (:attr:`target_rejects`) and not handed on.
        """
        rep = self.driver.target()
        if rep is None or rep.seq == self._target_seq:
            return
        self._target_seq = rep.seq
        self.target_reports += 1
        x, y = self.scenario.geo_origin.to_local(rep.lat, rep.lon)
        try:
            if not math.isfinite(rep.time_s):
                raise PacketError("no_clock", "no vehicle time yet")
            check_position(self.config.link.limits, x, y, rep.time_s, self._target_anchor)
        except PacketError as exc:
            self.target_rejects.count(exc.reason)
            log.debug("target report rejected: %s", exc)
            self.target_rejects.report()
            return
        self._target_anchor = (x, y, rep.time_s)
        self.agent.receive_target(x, y, rep.time_s - self.epoch)

    def _peer_stop(self) -> None:
        stop = self.link.receiver.last_stop
        if stop is not None and stop.stop_code != self._last_peer_stop:
            self._last_peer_stop = stop.stop_code
            row = {"t": round(self.t, 3), "peer": stop.sender, "reason": stop.stop_reason}
            self.peer_stops.append(row)
            self._event("peer stopped", reason=stop.stop_reason)

    def _trip(self, event: SafetyEvent) -> None:
        self.safety.trip(event)
        self._event("safety stop", reason=event.reason)
        self._halt()

    def _halt(self) -> None:
        """Zero command and a HOLD request (does not wait)."""
        if self._stopped:
            return
        self._stopped = True
        self._stop_t = self.t
        self._cmd = (0.0, 0.0)
        if self.lowlevel is not None:
            self.lowlevel.set_command(self.t, 0.0, 0.0)
        self.driver.stop()

    def _finished(self, t: float, t0: float, duration: float) -> str:
        agent = self.agent
        if self._signal is not None:
            return f"operator stop ({self._signal})"
        if self.safety.tripped is not None:
            if t - self._stop_t >= self.config.safety.stop_linger_s:
                return f"safety stop: {self.safety.tripped.reason}"
            return ""
        if agent.supervisor.phase is Phase.DONE:
            if math.isnan(self._done_t):
                self._done_t = t
            peer = agent.tracker.latest
            if t - self._done_t >= DONE_LINGER_S:
                both = peer is not None and peer.phase is Phase.DONE
                return "both vessels done" if both else "own mission done"
            return ""
        if not math.isnan(agent.hold_since) and t - agent.hold_since >= HOLD_ABORT_S:
            why = agent.supervisor.transitions[-1][2]
            return f"{self.role} lost its peer ({why}) and held position for {HOLD_ABORT_S:.0f} s"
        if t - t0 >= duration:
            return "time limit reached"
        return ""

    def _shutdown(self) -> None:
        """Halt, tell the peer, disarm, wait for the acks, close, keep the records.

        Each step runs even if an earlier one failed; nothing here raises.
        """
        steps: list[tuple[str, Callable[[], None]]] = [
            ("halt", self._halt),
            ("tell the peer", self._tell_peer),
            ("disarm", self._disarm),
            ("acknowledgements", self._await_acks),
            ("close the driver", self.driver.close),
            ("close the link", self.link.close),
            ("record the stop", lambda: self._event("stopped", mode=self.driver.state().mode)),
            ("write the records", self._close_records),
        ]
        for what, step in steps:
            try:
                step()
            except Exception:
                log.exception("%s: shutdown step '%s' failed", self.role, what)

    def _tell_peer(self) -> None:
        """A stop the peer did not plan (signal, safety stop, fault): flag it, several copies."""
        code = self._stop_code()
        if code == 0:
            return
        t = self.t if math.isfinite(self.t) else 0.0
        if not math.isfinite(self.epoch):  # no vehicle clock yet: stamp with this computer's
            self.link.epoch = time.time() - t
        for _ in range(STOP_COPIES):
            self.link.send(t, self.agent.message(t), stop_code=code)

    def _disarm(self) -> None:
        dc = self.config.driver
        link_up = self.driver.health().link_age_s < self.config.safety.link_timeout_s
        if not (dc.disarm_on_exit and dc.arm and link_up):
            return
        try:
            self.driver.arm(False)
        except DriverError as exc:
            log.warning("%s: disarm failed: %s", self.role, exc)
            self._event("disarm failed", reason=str(exc))

    def _await_acks(self) -> None:
        """Let the commands sent without waiting (HOLD) be answered, within a bound."""
        wall_end = time.monotonic() + SHUTDOWN_ACK_S
        while self.driver.pending_commands() and time.monotonic() < wall_end:
            if math.isfinite(self.epoch):
                self.driver.wait(self.driver.now() + 0.1, 0.1)
            else:
                time.sleep(0.05)
        self._command_events()

    def _close_records(self) -> None:
        try:
            if self._lines is not None or self._mcap is not None:
                self._write_records(final=True)
        finally:
            if self._mcap is not None:
                self._mcap.close()
            if self._lines is not None:
                self._lines.close()

    # ---------------------------------------------------------------- result
    def _truth(self) -> dict[str, Any]:
        cols = 10
        own = np.array(self.own_track) if self.own_track else np.zeros((0, cols))
        peer = np.array(self.peer_track) if self.peer_track else np.zeros((0, cols))
        other = "starboard" if self.role == "port" else "port"
        return {self.role: own, other: peer}

    def _loop_stats(self) -> dict[str, Any]:
        """Periods of the control-rate layer on the node's clock [s]."""
        nominal = 1.0 / self.scenario.mission.control_rate_hz
        if not self.periods:
            return {"nominal_s": nominal, "count": 0}
        q = sorted(dt for _, dt in self.periods)
        return {
            "nominal_s": nominal,
            "count": len(q),
            "median_s": statistics.median(q),
            "p95_s": q[min(len(q) - 1, int(0.95 * len(q)))],
            "max_s": q[-1],
        }

    def _planning_stats(self) -> dict[str, Any]:
        """Where path requests ran and, on the worker thread, how many and the longest [s]."""
        if isinstance(self.planner, BackgroundPlanner):
            return {"where": "background", **self.planner.summary()}
        return {"where": "tick"}

    def _result(self, status: int, reason: str) -> NodeResult:
        agent = self.agent
        transitions = self._transitions()
        truth = self._truth()
        mission: MissionResult | None = None
        duration = self.t - (self.t_start if math.isfinite(self.t_start) else 0.0)
        node_info = {
            "role": self.role,
            "driver": self.driver.name,
            "command": self.mode.value,
            "epoch_unix": self.epoch,
            "t_start": self.t_start,
            "t_end": self.t,
            "status": status,
            "link": self.link.stats.as_dict(),
            "safety": None if self.safety.tripped is None else self.safety.tripped.reason,
            "peer_stops": self.peer_stops,
            "target_reports": self.target_reports,
            "target_rejected": dict(self.target_rejects.totals),
            "health": _health_dict(self.driver),
            "gate": self.gate.counts,
            "loop": self._loop_stats(),
            "planning": self._planning_stats(),
            "fault": self._fault,
        }
        if all(len(a) > 1 for a in truth.values()):
            mission = self._mission(truth, transitions, reason, node_info)
        record = {
            **node_info,
            "stop_reason": reason,
            "duration_s": duration,
            "wall_s": self.wall_s,
            "controller": self.controller,
            "solver": self.solver,
            "events": self.events,
            "transitions": [tr.as_dict() for tr in transitions],
            "ticks": [row.as_dict() for row in agent.ticks],
            "plans": [r.as_dict() for r in self._plans()],
            "tick_us": agent.tick_us,
            "own_track": self.own_track,
            "peer_track": self.peer_track,
            "loop_periods": self.periods,
        }
        streamed = []
        if self.out is not None:
            streamed = [self.out / "node.jsonl", self.out / "log.mcap"]
        return NodeResult(self.role, status, reason, mission, record, streamed)

    def _mission(
        self,
        truth: dict[str, Any],
        transitions: list[Transition],
        reason: str,
        node_info: dict[str, Any],
    ) -> MissionResult | None:
        """The node's own :class:`MissionResult` (None, logged, if it cannot be made)."""
        try:
            summary = summarize(
                self.scenario,
                self.controller,
                self.solver,
                {self.role: self.agent},
                truth,
                transitions,
                reason,
                self.t,
                self.wall_s,
                self.scenario.local(self.scenario.goal),
                0,
            )
        except Exception:
            log.exception("%s: cannot summarize the run", self.role)
            return None
        summary.node = node_info
        plans = [(self.role, r) for r in self._plans()]
        if self.scenario.guidance.mode == "planned":
            summary.replans = replan_rows(plans)
        return MissionResult(
            self.scenario, summary, self.agent.ticks, truth, transitions, plans=plans
        )


def _body(vx: float, vy: float, psi: float) -> tuple[float, float]:
    """World velocity -> body (surge u, sway v) [m/s]."""
    c, s = math.cos(psi), math.sin(psi)
    return c * vx + s * vy, -s * vx + c * vy


def _health_dict(driver: Driver) -> dict[str, Any]:
    h = driver.health()
    return {
        "connected": h.connected,
        "link_age_s": h.link_age_s,
        "clock_rate": h.clock_rate,
        "gps_lost_s": h.gps_lost_s,
        "messages": h.messages,
        "rejected": h.rejected,
        "rejected_by": h.rejected_by,
        "notes": list(h.notes),
    }


def write_node_outputs(result: NodeResult, out: Path) -> list[Path]:
    """Write ``node.json`` (atomically) and, when there is a track, the simulator-style outputs.

    ``log.mcap`` is written here only if the node did not stream it during the run.
    """
    out.mkdir(parents=True, exist_ok=True)
    files = [p for p in result.streamed if p.exists()]
    files.append(write_json_atomic(out / "node.json", result.record, default=_jsonable))
    mission = result.mission
    mcap = (out / "log.mcap") not in result.streamed
    with warnings.catch_warnings():  # a run without phase switches has no legend entries
        warnings.filterwarnings("ignore", "No artists with labels", UserWarning)
        if mission is not None:
            files.extend(_write_mission(result.role, mission, out, mcap))
    return files


def _write_mission(role: str, mission: MissionResult, out: Path, mcap: bool) -> list[Path]:
    from hqp_caging.app.mcaplog import write_mcap
    from hqp_caging.app.report import write_outputs, write_timeseries

    if role == "port":
        return write_outputs(mission, out, mcap=mcap)
    # The figures draw the port vessel's plan; a starboard node has only its own.
    own_plan = [replace(r, vessel="port") for r in mission.ticks]
    own_tr = [replace(r, vessel="port") for r in mission.transitions]
    files = write_outputs(replace(mission, ticks=own_plan, transitions=own_tr), out, mcap=False)
    write_timeseries(mission, out / "timeseries.csv")
    if mcap:
        files.append(write_mcap(mission, out / "log.mcap"))
    return files


def _jsonable(x: object) -> object:
    if isinstance(x, np.floating | np.integer | np.bool_):
        return x.item()
    if isinstance(x, Phase):
        return x.name
    raise TypeError(type(x).__name__)
