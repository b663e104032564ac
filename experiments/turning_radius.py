"""The formation's turning radius with the rope and the object in tow, measured in the simulator.

For each barycenter speed U and radius R, the two boats (10 m apart, the
object in the rope's bight behind them, the default scenario's current and
wind) follow a path of 20 m straight then 1.25 turns of a left circle of
radius R (``inf``: a straight line as long), through the guidance layer's
line-of-sight references (:class:`~hqp_caging.guidance.los.LosFollower`:
barycenter and orientation tasks with their desired values and rates, the
safety tasks as in the mission, the no-backward bound on). Over the circle
after its first quarter turn (the transient), the script prints the
barycenter's cross-track error (RMS and max), the slowest surge speed of the
inner (port) boat and the share of the time it is stopped (surge below
``--min-surge``), the mean separation of the boats, the progress speed along
the path, the largest backward command and the peak rope tension, and
whether the object was lost.

A radius is *flyable* at speed U when, on every seed, the inner boat is
stopped at most ``--max-slow`` of the time, the RMS cross-track error is at
most ``--max-rms`` m and the object is not lost. The smallest flyable radius
at the cruise speed, with a margin, is the guidance layer's default
``turning_radius_m`` (docs/guidance.md).

Usage: ``PYTHONPATH=. python experiments/turning_radius.py [--controller hqp]
[--speeds 0.4,0.6,0.8] [--radii inf,8,10,12,16,20] [--seeds 0,1,2]
[--distance-bound 10]``
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.app.builders import build_merger, lowlevel_config, mission_seeds
from hqp_caging.app.runner import ObjectRig, scenario_environment
from hqp_caging.app.scenario import Scenario, parse_scenario
from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.control.merger import Role, VelocityLimits
from hqp_caging.control.tasks import (
    BarycenterTask,
    CollisionTask,
    CrossTask,
    DistanceTask,
    OrientationTask,
    Task,
)
from hqp_caging.guidance import LosFollower, Path, Pose, SpeedProfile
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.geometry import compass_deg_to_yaw, wrap_angle
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.agent import Agent
from hqp_caging.mission.config import SupervisorConfig
from hqp_caging.mission.supervisor import Belief, Plan, Supervisor
from hqp_caging.mission.tracking import TargetTracker
from hqp_caging.sim.link import SimLink
from hqp_caging.sim.scheduler import Priority
from hqp_caging.sim.simulation import TRUTH_COLUMNS, Boat, Simulation

LEAD_IN_M = 20.0
TURNS = 1.25
LOOKAHEAD_M = 8.0


class PathSupervisor(Supervisor):
    """Follows one fixed path with the line-of-sight references (TRANSPORT throughout)."""

    def __init__(
        self,
        role: Role,
        goal: tuple[float, float],
        follower: LosFollower,
        orientation: str,
        config: SupervisorConfig,
    ) -> None:
        super().__init__(role, goal, config=config, caging=True)
        self.follower = follower
        self.orientation = orientation
        self.log: list[tuple[float, float, float]] = []

    def step(self, b: Belief) -> Plan:
        """The path's references as barycenter and orientation tasks under the safety tasks."""
        self.state.phase = Phase.TRANSPORT
        own = b.own.position
        peer = own
        if b.peer is not None:
            age = min(b.peer.age_s, 2.0)
            peer = (
                b.peer.position[0] + b.peer.velocity[0] * age,
                b.peer.position[1] + b.peer.velocity[1] * age,
            )
        pp, ps = (own, peer) if self.setup.role == "port" else (peer, own)
        p = np.array([pp[0], pp[1], ps[0], ps[1]])
        bary = (0.5 * (pp[0] + ps[0]), 0.5 * (pp[1] + ps[1]))
        ref = self.follower.reference(bary)
        self.log.append((b.t, ref.s, ref.cross_track))
        angle, rate = ref.orientation, ref.orientation_rate
        if self.orientation == "course":
            angle, rate = ref.course, ref.course_rate
        c, g = self.config, self.setup.gains
        d = p[2:4] - p[0:2]
        r = float(np.hypot(d[0], d[1]))
        axis = wrap_angle(math.atan2(float(d[1]), float(d[0])) + 0.5 * math.pi)
        fallback = (float(d[0]) / r, float(d[1]) / r) if r > 1e-6 else (1.0, 0.0)
        tasks: tuple[Task, ...] = (
            CollisionTask(bound=c.collision_bound_m, gain=g.collision, fallback=fallback),
            DistanceTask(bound=c.distance_bound_m, gain=g.distance, fallback=fallback),
            CrossTask(axis=angle, bound=-c.cross_margin_m, gain=g.cross),
            OrientationTask(desired=angle, gain=g.orientation, desired_rate=rate),
            BarycenterTask(desired=ref.point, gain=g.barycenter, desired_rate=ref.velocity),
        )
        limits = VelocityLimits(
            v_max=self.setup.v_max,
            backward_axis=axis,
        )
        return Plan(
            Phase.TRANSPORT,
            tasks,
            limits,
            p,
            barycenter_goal=ref.point,
            orientation_goal=angle,
        )


def circle_path(radius: float) -> Path:
    """20 m north from the formation's start, then 1.25 turns of a left circle of ``radius``.

    An infinite radius gives a straight line of the same length as the circle of 20 m.
    """
    if math.isinf(radius):
        return Path.chain(
            Pose(0.0, 0.0, math.pi / 2), [(0.0, LEAD_IN_M + TURNS * 2.0 * math.pi * 20.0)]
        )
    return Path.chain(
        Pose(0.0, 0.0, math.pi / 2),
        [(0.0, LEAD_IN_M), (1.0 / radius, TURNS * 2.0 * math.pi * radius)],
    )


#: Where the object floats with ``--no-object``: far from every path flown [m].
AWAY = (-400.0, -400.0)


def scenario(duration_s: float, with_object: bool = True) -> Scenario:
    """Boats 10 m apart heading north, the object in the bight behind them (or far away)."""
    tx, ty = (0.0, -4.0) if with_object else AWAY
    return parse_scenario(
        {
            "port": {"x": -5.0, "y": 0.0, "heading_deg": 0.0},
            "starboard": {"x": 5.0, "y": 0.0, "heading_deg": 0.0},
            "target": {"x": tx, "y": ty},
            "goal": {"x": 0.0, "y": 500.0},
            "mission": {"duration_s": duration_s},
        },
        name="turning-radius",
    )


@dataclass(frozen=True)
class Turn:
    """What one run measured over the circle (after its first quarter turn)."""

    speed: float
    radius: float
    rms_error: float
    max_error: float
    inner_min_surge: float
    inner_slow: float
    separation: float
    progress_speed: float
    backward: float
    tension: float
    lost: bool


def _estimate(boat: Boat) -> StateEstimate:
    return boat.estimate


def _receive(agent: Agent, link: SimLink, t: float) -> None:
    agent.receive(link.receive(agent.role, t), t)


def run(
    speed: float,
    radius: float,
    controller: str,
    seed: int,
    lookahead: float = LOOKAHEAD_M,
    orientation: str = "tangent",
    min_surge: float = 0.05,
    with_object: bool = True,
    distance_bound: float | None = None,
) -> Turn:
    """Fly the circle of ``radius`` [m] at ``speed`` [m/s] and measure it.

    Without ``with_object`` the object floats far away: the rope only (the approach).
    ``distance_bound`` [m] replaces the distance task's bound (None: the
    scenario's ``supervisor.distance_bound_m``, the paper's 14 m).
    """
    path = circle_path(radius)
    duration = path.length / speed + 20.0
    scn = scenario(duration, with_object)
    sim_seed, link_seed, target_seed = mission_seeds(seed)
    sim = Simulation(
        dt=scn.mission.dt,
        environment=scenario_environment(scn, seed),
        seed=int(sim_seed.generate_state(1)[0]),
        control_rate_hz=scn.mission.control_rate_hz,
        estimator_rate_hz=scn.mission.control_rate_hz,
    )
    link = SimLink(0.1, 0.05, 0.0, None, "starboard", link_seed)
    profile = SpeedProfile(speed, speed, 1.0)  # constant speed: no slow-down on this path
    config = scn.supervisor
    if distance_bound is not None:
        config = replace(config, distance_bound_m=distance_bound)
    agents: dict[str, Agent] = {}
    for role, pose in (("port", scn.port), ("starboard", scn.starboard)):
        x, y = scn.local(pose)
        boat = sim.add_boat(
            role,
            (x, y, compass_deg_to_yaw(pose.heading_deg)),
            controller=LowLevelController.factory(lowlevel_config(scn)),
        )
        sup = PathSupervisor(
            "port" if role == "port" else "starboard",
            (0.0, 500.0),
            LosFollower(path, lookahead, profile),
            orientation,
            config,
        )
        agents[role] = Agent(
            role,
            estimate=partial(_estimate, boat),
            command=boat.command,
            send=link.send,
            supervisor=sup,
            merger=build_merger(scn.controller, controller),
            target=scn.local(scn.target),
            target_tracker=TargetTracker(noise_m=scn.target.noise_m),
        )
    rig = ObjectRig(scn, sim, scn.local(scn.target), target_seed, None)
    for role, agent in agents.items():
        rx = partial(_receive, agent, link)
        sim.add_layer(f"{role}.link_rx", 10.0, rx, priority=Priority.PEER, record=False)
        sim.add_layer(f"{role}.link_tx", 2.0, agent.broadcast, priority=Priority.PEER, record=False)
        sim.add_layer(f"{role}.mission", 1.0, agent.tick, priority=Priority.MISSION, record=False)
    sim.run(duration)
    port = sim.series("port.truth").array()
    stbd = sim.series("starboard.truth").array()
    t = port[:, 0]
    ix, iy = TRUTH_COLUMNS.index("x"), TRUTH_COLUMNS.index("y")
    iu = TRUTH_COLUMNS.index("u")
    bary: FloatArray = 0.5 * (port[:, [ix, iy]] + stbd[:, [ix, iy]])
    s_from = LEAD_IN_M + 0.25 * 2.0 * math.pi * (20.0 if math.isinf(radius) else radius)
    follower = LosFollower(path, LOOKAHEAD_M, profile)
    errors, inner, times, arcs, seps = [], [], [], [], []
    for k in range(len(t)):
        ref = follower.reference((float(bary[k, 0]), float(bary[k, 1])))
        if s_from <= ref.s <= path.length:
            errors.append(ref.cross_track)
            inner.append(float(port[k, iu]))  # a left turn: port is the inner boat
            times.append(float(t[k]))
            arcs.append(ref.s)
            seps.append(math.hypot(*(port[k, [ix, iy]] - stbd[k, [ix, iy]])))
    e = np.array(errors) if errors else np.array([math.inf])
    ticks = [row for a in agents.values() for row in a.ticks]
    record = rig.record()
    return Turn(
        speed=speed,
        radius=radius,
        rms_error=float(np.sqrt(np.mean(e * e))),
        max_error=float(np.max(np.abs(e))),
        inner_min_surge=min(inner) if inner else math.nan,
        inner_slow=float(np.mean(np.array(inner) < min_surge)) if inner else math.nan,
        separation=float(np.mean(seps)) if seps else math.nan,
        progress_speed=(arcs[-1] - arcs[0]) / (times[-1] - times[0]) if len(arcs) > 1 else 0.0,
        backward=max(float(row.cmd_backward) for row in ticks),
        tension=float(record["max_rope_tension_n"]),
        lost=bool(record["lost"]),
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="hqp", choices=("hqp", "nsb"))
    ap.add_argument("--speeds", default="0.4,0.6,0.8")
    ap.add_argument("--radii", default="inf,8,10,12,16,20")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--lookahead", type=float, default=LOOKAHEAD_M, help="Delta [m]")
    ap.add_argument("--orientation", default="tangent", choices=("tangent", "course"))
    ap.add_argument("--min-surge", type=float, default=0.05, help="inner boat moving [m/s]")
    ap.add_argument("--max-slow", type=float, default=0.05, help="flyable: share stopped")
    ap.add_argument("--max-rms", type=float, default=1.5, help="flyable: RMS |e| [m]")
    ap.add_argument(
        "--no-object", action="store_true", help="the rope only, the object far away (approach)"
    )
    ap.add_argument(
        "--distance-bound",
        type=float,
        default=None,
        help="the distance task's bound [m] (default: the paper's 14 m; the mission's "
        "TRANSPORT uses guidance.transport_distance_m)",
    )
    args = ap.parse_args(argv)
    speeds = [float(v) for v in args.speeds.split(",")]
    radii = [float(v) for v in args.radii.split(",")]
    seeds = [int(v) for v in args.seeds.split(",")]
    bound = (
        SupervisorConfig().distance_bound_m if args.distance_bound is None else args.distance_bound
    )
    print(
        f"controller {args.controller}, lookahead {args.lookahead} m, orientation "
        f"{args.orientation}, distance bound {bound:g} m; over the circle after 1/4 turn; "
        "inner = port boat"
    )
    print(
        f"{'U m/s':>5} {'R m':>5} {'seed':>4} {'rms e':>5} {'max e':>5} {'inner min u':>11} "
        f"{'stopped':>7} {'sep m':>5} {'progress':>8} {'backward':>8} {'tension N':>9} "
        f"{'lost':>5} {'turn s/rad':>10}"
    )
    smallest: dict[float, float] = {}
    for u in speeds:
        for r in radii:
            ok = True
            for seed in seeds:
                m = run(u, r, args.controller, seed, args.lookahead, args.orientation,
                        args.min_surge, not args.no_object, args.distance_bound)  # fmt: skip
                ok = ok and (
                    m.inner_slow <= args.max_slow
                    and m.rms_error <= args.max_rms
                    and (args.no_object or not m.lost)
                )
                print(
                    f"{u:5.2f} {r:5.1f} {seed:4d} {m.rms_error:5.2f} {m.max_error:5.2f} "
                    f"{m.inner_min_surge:11.2f} {m.inner_slow:7.2f} {m.separation:5.1f} "
                    f"{m.progress_speed:8.2f} {m.backward:8.3f} {m.tension:9.1f} "
                    f"{m.lost!s:>5} {r / max(m.progress_speed, 1e-9):10.1f}",
                    flush=True,
                )
            print(f"{u:5.2f} {r:5.1f}  flyable: {'yes' if ok else 'no'}", flush=True)
            if ok and not math.isinf(r) and (u not in smallest or r < smallest[u]):
                smallest[u] = r
    for u in speeds:
        r_min = smallest.get(u)
        print(f"smallest flyable radius at {u:.2f} m/s: {'none' if r_min is None else r_min} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
