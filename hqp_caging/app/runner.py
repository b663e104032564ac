"""Run one caging mission end to end in the simulator and summarise it.

Each vessel is an :class:`Agent`: its own supervisor, merger (NSB or HQP)
and peer tracker, on top of the simulated boat (sensors, estimator, low-level
controller, hull). The agents talk only through the simulated link. Layers
(paper Figure 7): merger/supervisor at ``mission.merger_rate_hz`` (1 Hz), link
receive at 10 Hz and send at ``link.rate_hz``, low-level control at 10 Hz,
GPS 2 Hz, compass 5 Hz, IMU 100 Hz, dynamics at ``mission.dt``.

A phase change (own threshold or peer report) triggers an immediate merge and
an immediate message, so both vessels switch within about one link latency.
Nothing in a tick raises: an invalid belief (NaN) or a failed merge gives the
zero velocity with a logged reason.

A simulation that diverges (a vessel's true state non-finite, checked at the
control rate, or a simulator component refusing a non-finite state) stops at
once: ``stop_reason`` names it, :attr:`MissionResult.diverged` is set and the
recorded series end before the first non-finite state, so the summary holds
no NaN that the run did not explain.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Callable, Mapping
from functools import partial
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.app.builders import (
    HOLD_ABORT_S,
    build_merger,
    build_supervisor,
    lowlevel_config,
    mission_seeds,
)
from hqp_caging.app.results import (
    LinkCounts,
    MissionResult,
    ObjectOutcome,
    replan_rows,
    summarize,
)
from hqp_caging.app.scenario import RECEIVE_RATE_HZ, Scenario
from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.errors import DeadlineError, StateError
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.geometry import compass_deg_to_yaw
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.agent import Agent
from hqp_caging.mission.records import Transition
from hqp_caging.mission.supervisor.state import PathRecord
from hqp_caging.mission.tracking import TargetTracker, update_all
from hqp_caging.sim.capture import CaptureConfig, CaptureMonitor
from hqp_caging.sim.environment import Environment, GustyWind, VaryingCurrent
from hqp_caging.sim.floating_object import ActiveTarget, ActiveTargetConfig, ObjectConfig
from hqp_caging.sim.link import SimLink
from hqp_caging.sim.rope import RopeCoupling
from hqp_caging.sim.scheduler import Priority
from hqp_caging.sim.sensors import CompassConfig, GpsConfig
from hqp_caging.sim.simulation import Boat, Simulation

__all__ = [
    "Agent",
    "MissionResult",
    "ObjectRig",
    "object_outcome",
    "run_mission",
    "scenario_environment",
]

log = logging.getLogger(__name__)


def scenario_environment(scn: Scenario, seed: int) -> Environment:
    """The scenario's current and wind, seeded by ``seed`` (as every run of it)."""
    env = scn.environment
    ss = np.random.SeedSequence([seed, 101])
    cseed, wseed = ss.spawn(2)
    current = VaryingCurrent(*env.current, sigma=env.current_variation, seed=cseed)
    wind = GustyWind(*env.wind, gust_sigma=env.wind_gust_std, seed=wseed)
    return Environment(current=current, wind=wind)


class _NoBar:
    """What the loop calls on a progress bar, doing nothing (no terminal: tqdm not imported)."""

    n = 0

    def set_postfix_str(self, s: str, refresh: bool = True) -> None:
        """Nothing."""

    def update(self, n: float = 1) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""


def _progress_bar(total_s: float, stream: TextIO | None) -> Any:
    """A tqdm bar over simulated seconds on a terminal (a :class:`_NoBar` otherwise)."""
    if stream is None or not stream.isatty():
        return _NoBar()
    from tqdm import tqdm

    return tqdm(
        total=round(total_s),
        unit="s",
        file=stream,
        leave=True,
        bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s simulated [{elapsed}<{remaining}]{postfix}",
    )


def run_mission(
    scenario: Scenario,
    controller: str | None = None,
    solver: str | None = None,
    seed: int = 0,
    progress: TextIO | None = sys.stderr,
    deadline_s: float | None = None,
    log_path: Path | None = None,
) -> MissionResult:
    """Run ``scenario`` and return its :class:`MissionResult`.

    Args:
        scenario: validated scenario.
        controller: ``"nsb"`` or ``"hqp"`` (default: the scenario's).
        solver: HQP backend name (default: the scenario's).
        seed: seed of sensor noise, environment and link.
        progress: terminal stream for the progress bar (None, or not a
            terminal: silent).
        deadline_s: wall-clock budget of the run [s] (None: none), checked once
            per simulated second.
        log_path: if given, the MCAP log (:mod:`hqp_caging.app.mcaplog`) is written
            there as the mission runs (fed every simulated second, on disk at
            least every wall second), so a killed run leaves a readable log;
            complete when this returns.

    Raises:
        DeadlineError: when the run overruns ``deadline_s``.
    """
    kind = controller or scenario.controller.kind
    backend = solver or scenario.controller.solver
    mc = scenario.mission
    sim_seed, link_seed, target_seed = mission_seeds(seed)
    sim = Simulation(
        dt=mc.dt,
        environment=scenario_environment(scenario, seed),
        seed=int(sim_seed.generate_state(1)[0]),
        control_rate_hz=mc.control_rate_hz,
        estimator_rate_hz=mc.control_rate_hz,
    )
    sens = scenario.sensors
    gps = GpsConfig(
        sigma=sens.gps_noise_m, latency=sens.gps_latency_s, dropout_probability=sens.gps_dropout
    )
    compass = CompassConfig(sigma_deg=sens.compass_noise_deg)
    lk = scenario.link
    link = SimLink(
        lk.latency_s, lk.jitter_s, lk.loss, lk.silence_after_s, lk.silent_vessel, link_seed
    )
    goal = scenario.local(scenario.goal)
    target = scenario.local(scenario.target)
    lowlevel_cfg = lowlevel_config(scenario)
    agents: dict[str, Agent] = {}
    for role, pose in (("port", scenario.port), ("starboard", scenario.starboard)):
        x, y = scenario.local(pose)
        yaw = compass_deg_to_yaw(pose.heading_deg)
        boat = sim.add_boat(
            role,
            (x, y, yaw),
            gps=gps,
            compass=compass,
            controller=LowLevelController.factory(lowlevel_cfg),
        )
        agents[role] = Agent(
            role,
            estimate=partial(_estimate, boat),
            command=boat.command,
            send=link.send,
            supervisor=build_supervisor(scenario, role),
            merger=build_merger(scenario.controller, kind, backend),
            target=target,
            target_tracker=TargetTracker(noise_m=scenario.target.noise_m),
        )

    trackers = [agent.target_tracker for agent in agents.values()]

    def hear(x: float, y: float, t: float) -> None:
        # both vessels hear the target (Agent.receive_target for each: their trackers'
        # update, computed once while both trackers are in the same state)
        update_all(trackers, x, y, t)

    rig = ObjectRig(scenario, sim, target, target_seed, hear) if scenario.rope.enabled else None
    for role, agent in agents.items():
        rx = partial(_receive, agent, link)
        sim.add_layer(f"{role}.link_rx", RECEIVE_RATE_HZ, rx, priority=Priority.PEER, record=False)
        sim.add_layer(
            f"{role}.link_tx",
            lk.rate_hz,
            _no_row(agent.broadcast),
            priority=Priority.PEER,
            record=False,
        )
        sim.add_layer(
            f"{role}.mission",
            mc.merger_rate_hz,
            _no_row(agent.tick),
            priority=Priority.MISSION,
            record=False,
        )

    sim.add_layer(
        "divergence",
        mc.control_rate_hz,
        partial(_check_finite, sim),
        priority=_DIVERGENCE_PRIORITY,
        record=False,
    )
    bar = _progress_bar(mc.duration_s, progress)
    recorder = _LogFeed(log_path, scenario, sim, agents, rig is not None) if log_path else None
    wall0 = time.perf_counter()
    end = math.inf if deadline_s is None else wall0 + deadline_s
    stop_reason = "time limit reached"
    try:
        stop_reason, diverged = _run_loop(
            sim, agents, mc.duration_s, bar, recorder, end, deadline_s
        )
    finally:
        if recorder is not None:
            recorder.close()
    bar.close()
    wall = time.perf_counter() - wall0
    truth = {role: sim.series(f"{role}.truth").array() for role in agents}
    for (
        role
    ) in agents:  # low-level telemetry (columns: hqp_caging.control.lowlevel.TELEMETRY_COLUMNS)
        truth[f"{role}.lowlevel"] = sim.series(f"{role}.lowlevel").array()
    if rig is not None:
        truth.update(rig.series())
    if diverged:
        truth = _before_divergence(truth, list(agents))
    transitions = sorted(
        (tr for a in agents.values() for tr in a.transitions()), key=lambda r: (r.t, r.vessel)
    )
    ticks = sorted((row for a in agents.values() for row in a.ticks), key=lambda r: r.t)
    summary = summarize(
        scenario, kind, backend, agents, truth, transitions, stop_reason, sim.t, wall, goal, seed
    )
    summary.link = LinkCounts(link.sent, link.lost, link.delivered)
    if rig is not None:
        summary.with_object(rig.outcome(transitions, goal, truth["rope"]))
    plans = _plans(agents)
    if scenario.guidance.mode == "planned":
        summary.replans = replan_rows(plans)
    return MissionResult(
        scenario, summary, ticks, truth, transitions, diverged=diverged, plans=plans
    )


def _plans(agents: dict[str, Agent]) -> list[tuple[str, PathRecord]]:
    """Every path the vessels' planned guidance made, ``(vessel, record)`` in time order."""
    return sorted(
        ((role, r) for role, a in agents.items() for r in a.supervisor.state.guided.records),
        key=lambda vr: (vr[1].t, vr[0]),
    )


#: The divergence check runs first among the layers due at the same time.
_DIVERGENCE_PRIORITY = Priority.ESTIMATOR - 50


def _check_finite(sim: Simulation, t: float) -> None:
    """Layer: raise StateError naming the vessel whose true state is not finite."""
    isfinite = math.isfinite
    for name, boat in sim.boats.items():
        state = boat.vessel.state
        if not all(map(isfinite, state)):
            raise StateError(f"{name}.state", [float(x) for x in state], "vessel state non-finite")


def _before_divergence(truth: dict[str, FloatArray], vessels: list[str]) -> dict[str, FloatArray]:
    """Every series cut before the first time at which a vessel's true state is non-finite."""
    t_bad = math.inf
    for name in vessels:
        arr = truth[name]
        bad = ~np.all(np.isfinite(arr), axis=1)
        if bad.any():
            t_bad = min(t_bad, float(arr[int(np.argmax(bad)), 0]))
    return {k: v[v[:, 0] < t_bad] if len(v) else v for k, v in truth.items()}


def _run_loop(
    sim: Simulation,
    agents: dict[str, Agent],
    duration_s: float,
    bar: Any,
    recorder: _LogFeed | None,
    end: float,
    deadline_s: float | None,
) -> tuple[str, bool]:
    """Run the simulation a second at a time until the mission ends.

    Returns:
        (stop reason, whether the simulation diverged: a non-finite state).

    Raises:
        DeadlineError: when the wall clock passes ``end`` [s, perf_counter].
    """
    while sim.t < duration_s - 1e-9:
        try:
            sim.run(min(1.0, duration_s - sim.t))
        except StateError as exc:
            return f"diverged at t = {sim.t:.1f} s: {exc}", True
        if recorder is not None:
            recorder.feed()
        if time.perf_counter() > end:
            bar.close()
            raise DeadlineError(float(deadline_s or 0.0))
        phases = [a.supervisor.phase for a in agents.values()]
        bar.set_postfix_str("/".join(p.name for p in phases), refresh=False)
        bar.update(round(sim.t) - bar.n)
        if all(p is Phase.DONE for p in phases):
            return "both vessels done", False
        held = [a for a in agents.values() if not math.isnan(a.hold_since)]
        if any(sim.t - a.hold_since >= HOLD_ABORT_S for a in held):
            who = held[0]
            return (
                f"{who.role} lost its peer ({who.supervisor.transitions[-1][2]}) and held "
                f"position for {HOLD_ABORT_S:.0f} s"
            ), False
    return "time limit reached", False


class _LogFeed:
    """Feeds a :class:`~hqp_caging.app.mcaplog.MissionLog` from the simulation's records."""

    def __init__(
        self,
        path: Path,
        scenario: Scenario,
        sim: Simulation,
        agents: dict[str, Agent],
        rope: bool,
    ) -> None:
        from hqp_caging.app.mcaplog import MissionLog

        self.log = MissionLog(path, scenario, rope)
        self.sim = sim
        self.agents = agents
        self.rope = rope

    def feed(self, final: bool = False) -> None:
        sim = self.sim
        truth: dict[str, Any] = {role: sim.series(f"{role}.truth").rows for role in self.agents}
        if self.rope:
            truth["rope"] = sim.series("rope").rows
            truth["rope_nodes"] = sim.series("rope.nodes").rows
        transitions = [a.transitions() for a in self.agents.values()]
        self.log.feed(truth, [a.ticks for a in self.agents.values()], transitions, final=final)

    def close(self) -> None:
        try:
            self.feed(final=True)
            self.log.plans(_plans(self.agents))
        finally:
            self.log.close()


class ObjectRig:
    """Rope, floating object, active target and capture monitor of one run.

    Layers: the rope's record (10 Hz) and nodes (1 Hz), the target's reports
    (its rate, delivered through ``on_report(x, y, t)`` [m, m, s] to whoever
    listens: both agents in :func:`run_mission`, the MAVLink vehicles in the
    rehearsal), the capture monitor (1 Hz, on the true geometry, for the
    summary), and, with ``feedforward``, the rope feed-forward (at the control
    rate, before the low-level loop: each boat's stern load cell reading).

    Args:
        scenario: the scenario (rope, target, goal).
        sim: the simulation holding the boats ``port`` and ``starboard``.
        target: the object's initial position [m, local ENU].
        seed: seed of the target's report noise.
        on_report: receives each target report (None: nobody listens).
        feedforward: apply the load-cell feed-forward (default: the scenario's).
    """

    def __init__(
        self,
        scenario: Scenario,
        sim: Simulation,
        target: tuple[float, float],
        seed: np.random.SeedSequence,
        on_report: Callable[[float, float, float], None] | None = None,
        feedforward: bool | None = None,
    ) -> None:
        rs, tg = scenario.rope, scenario.target
        self.obj = ObjectConfig(radius=tg.radius_m, mass=tg.mass_kg)
        cfg = rs.sim_config()
        self.rope = RopeCoupling(
            sim.world, "port", "starboard", cfg, obj=self.obj, object_position=target
        ).install()
        self.sim = sim
        self.on_report = on_report
        self.monitor = CaptureMonitor(CaptureConfig())
        self.events: list[dict[str, Any]] = []
        self.active = tg.active
        self.goal_radius = scenario.goal.radius_m
        self.feedforward = rs.feedforward if feedforward is None else feedforward
        sim.add_layer("rope", 10.0, self.rope.record, columns=RopeCoupling.columns, sampling=True)
        sim.add_layer(
            "rope.nodes",
            1.0,
            self.rope.record_nodes,
            columns=self.rope.node_columns(),
            sampling=True,
        )
        self.beacon = ActiveTarget(
            self._true_object,
            ActiveTargetConfig(rate_hz=tg.report_rate_hz, sigma=tg.noise_m, latency=tg.latency_s),
            seed=seed,
        )
        if self.active:
            sim.add_layer(
                "target",
                tg.report_rate_hz,
                self.beacon,
                columns=ActiveTarget.columns,
                sampling=True,
            )
            sim.add_layer(
                "target.rx", RECEIVE_RATE_HZ, self._poll, priority=Priority.PEER, record=False
            )
        sim.add_layer("capture", 1.0, self._capture, record=False)
        if self.feedforward:
            index = {v.name: k for k, v in enumerate(sim.world.vessels)}
            for role in ("port", "starboard"):
                sim.add_layer(
                    f"{role}.rope_ff",
                    scenario.mission.control_rate_hz,
                    partial(self._feedforward, role, index[role]),
                    priority=Priority.ESTIMATOR,
                    record=False,
                )

    def _true_object(self) -> tuple[float, float]:
        return self.rope.object_position

    def _poll(self, t: float) -> None:
        """Deliver the target's reports that have arrived."""
        fix = self.beacon.poll(t)
        if fix is not None and self.on_report is not None:
            self.on_report(fix.x, fix.y, fix.t)  # the puck stamps its fixes

    def _capture(self, t: float) -> None:
        ev = self.monitor.update_geometry(
            t, self.rope.object_position, self.obj.radius, self.rope.nodes
        )
        if ev is not None:  # e.g. {"t": 92.0, "event": "captured", "since": 90.0, "depth_m": 1.22}
            self.events.append(
                {
                    "t": round(ev.t, 3),
                    "event": ev.state.value,
                    "since": round(ev.since, 3),
                    "depth_m": round(ev.depth, 3),
                }
            )

    def _feedforward(self, role: str, k: int, t: float) -> None:
        boat = self.sim.boats[role]
        x_, _, n_ = self.rope.body_wrench(k, boat.vessel.state[2])
        boat.loop.set_feedforward(x_, n_)

    def series(self) -> dict[str, FloatArray]:
        """The rope's record (``"rope"``, :attr:`RopeCoupling.columns`) and node snapshots."""
        return {
            "rope": self.sim.series("rope").array(),
            "rope_nodes": self.sim.series("rope.nodes").array(),
        }

    def record(self) -> dict[str, Any]:
        """What the monitor saw (``captured``, ``lost``, ``events``, ``max_rope_tension_n``)."""
        return {
            "captured": bool(self.monitor.captured),
            "lost": bool(self.monitor.lost),
            "events": list(self.events),
            "max_rope_tension_n": float(self.rope.peak_tension),
        }

    def outcome(
        self,
        transitions: list[Transition],
        goal: tuple[float, float],
        rope: FloatArray | None = None,
    ) -> ObjectOutcome:
        """The object's outcome (see :func:`object_outcome`).

        ``rope``: the rope's record to use (default: all of it).
        """
        record = self.sim.series("rope").array() if rope is None else rope
        return object_outcome(record, self.record(), transitions, goal, self.goal_radius)


def object_outcome(
    rope: FloatArray,
    record: Mapping[str, Any],
    transitions: list[Transition],
    goal: tuple[float, float],
    goal_radius: float,
) -> ObjectOutcome:
    """Object outcome: captured, delivered (within the goal radius at release), lost.

    Args:
        rope: the rope's record (columns :attr:`RopeCoupling.columns`).
        record: :meth:`ObjectRig.record` (``captured``, ``lost``, ``events``,
            ``max_rope_tension_n``).
        transitions: the phase transitions.
        goal: goal position [m].
        goal_radius: goal radius [m].
    """
    t = rope[:, 0]
    cols = RopeCoupling.columns
    ox, oy = rope[:, cols.index("object_x")], rope[:, cols.index("object_y")]
    dist_end = float(math.hypot(ox[-1] - goal[0], oy[-1] - goal[1])) if len(t) else math.nan
    release = [tr.t for tr in transitions if tr.state == "RELEASE"]
    if release and len(t):
        k = min(int(np.searchsorted(t, min(release))), len(t) - 1)
        dist = float(math.hypot(ox[k] - goal[0], oy[k] - goal[1]))
    else:
        dist = dist_end
    captured = bool(record["captured"])
    return ObjectOutcome(
        captured=captured,
        delivered=captured and bool(release) and dist <= goal_radius,
        lost=bool(record["lost"]),
        object_goal_distance_m=dist,
        object_final_goal_distance_m=dist_end,
        max_rope_tension_n=float(record["max_rope_tension_n"]),
        capture_events=list(record["events"]),
    )


def _estimate(boat: Boat) -> StateEstimate:
    return boat.estimate


def _receive(agent: Agent, link: SimLink, t: float) -> None:
    agent.receive(link.receive(agent.role, t), t)


def _no_row(fn: Any) -> Any:
    def layer(t: float) -> None:
        fn(t)

    return layer
