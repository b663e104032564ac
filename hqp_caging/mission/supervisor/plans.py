"""The parts of a plan the phases share: limits, safety tasks, steering, stop plans."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hqp_caging._types import fast_init
from hqp_caging.control.merger import VelocityLimits
from hqp_caging.control.tasks import (
    BarycenterTask,
    CollisionTask,
    CrossTask,
    DistanceTask,
    ObstacleTask,
    OrientationTask,
    Task,
)
from hqp_caging.interfaces.geometry import wrap_angle
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.supervisor.belief import Plan
from hqp_caging.mission.supervisor.formation import DEGENERATE_M, Tick
from hqp_caging.mission.supervisor.setup import SupervisorSetup
from hqp_caging.mission.supervisor.state import SupervisorState

__all__ = [
    "Steering",
    "aim_at",
    "formation_plan",
    "limits",
    "obstacle_tasks",
    "override_plan",
    "safety_tasks",
    "steer",
    "unit_tuple",
]


def unit_tuple(angle: float) -> tuple[float, float]:
    """Unit vector of an ENU angle [rad] as two floats (:func:`unit`'s, without the array)."""
    return math.cos(angle), math.sin(angle)


def limits(s: SupervisorSetup, k: Tick | None, phase: Phase) -> VelocityLimits:
    """The hard limits in ``phase``.

    The no-backward bound is along the advancing direction of ``k`` in the
    phases of ``config.no_backward_phases``, and off without a tick.
    """
    axis = k.axis if k is not None and phase in s.config.backward_bounded else None
    return VelocityLimits(
        v_max=s.v_max,
        backward_axis=axis,
    )


def override_plan(
    s: SupervisorSetup,
    k: Tick,
    phase: Phase,
    reason: str,
    cmd: tuple[float, float] = (0.0, 0.0),
) -> Plan:
    """A plan that bypasses the merger with the own velocity ``cmd`` [m/s] (default: stop)."""
    return Plan(phase, (), limits(s, k, phase), k.p, override=cmd, reason=reason)


def safety_tasks(
    s: SupervisorSetup, k: Tick, axis: float, distance_bound: float | None = None
) -> list[Task]:
    """Collision, distance and cross-avoidance tasks, the cross task along ``axis`` [rad].

    ``distance_bound`` [m] replaces ``supervisor.distance_bound_m`` as the
    distance task's bound (None: that bound).
    """
    c, g = s.config, s.gains
    bound = c.distance_bound_m if distance_bound is None else distance_bound
    # On top of each other: separate along the formation's starboard side.
    fallback = (
        (k.d[0] / k.r, k.d[1] / k.r) if k.r > DEGENERATE_M else unit_tuple(axis - math.pi / 2)
    )
    return [
        CollisionTask(bound=c.collision_bound_m, gain=g.collision, fallback=fallback),
        DistanceTask(bound=bound, gain=g.distance, fallback=fallback),
        CrossTask(axis=axis, bound=-c.cross_margin_m, gain=g.cross),
    ]


#: Obstacle tasks are built for obstacles within this distance [m] of either
#: vessel's bound (rim plus margin), beyond the reach of one tick's motion and of
#: the task's own velocity target (see :func:`obstacle_tasks`).
OBSTACLE_TASK_REACH_M = 10.0


def obstacle_tasks(s: SupervisorSetup, k: Tick) -> list[Task]:
    """The boundary's task when a vessel is near it, and an obstacle task per nearby obstacle.

    Obstacle tasks keep radius plus ``clearance_margin_m`` and are named by
    index; the boundary task (:class:`BoundaryTask`, ``"boundary"``) keeps
    ``clearance_margin_m`` inside the boundary, and goes first.

    The merger's safety net below the safety tasks, in point and planned
    guidance alike; empty without obstacles. Only obstacles whose bound is
    within ``2 v_max / lambda +`` :data:`OBSTACLE_TASK_REACH_M` of a vessel
    get a task: farther, the task is not violated (NSB leaves it off) and its
    inequality ``J v >= lambda (b - sigma)`` is below ``-v_max`` where every
    allowed velocity has ``|J v| <= v_max`` (HQP's row is never active), so
    leaving it out changes no merge and bounds the stack's size whatever the
    number of obstacles.
    """
    boundary = s.guidance.boundary_task
    if not s.guidance.obstacles and boundary is None:
        return []
    margin = s.guidance.config.clearance_margin_m
    reach = 2.0 * s.v_max / ObstacleTask.DEFAULT_GAIN + OBSTACLE_TASK_REACH_M
    px, py, sx, sy = (float(v) for v in k.p)
    tasks: list[Task] = []
    if boundary is not None and min(boundary.value((px, py, sx, sy))) - margin <= reach:
        tasks.append(boundary)
    for i, o in enumerate(s.guidance.obstacles):
        near = min(math.hypot(px - o.x, py - o.y), math.hypot(sx - o.x, sy - o.y))
        if near - o.radius - margin <= reach:
            tasks.append(
                ObstacleTask(
                    center=(o.x, o.y), radius=o.radius, margin=margin, name=f"obstacle {i}"
                )
            )
    return tasks


def aim_at(s: SupervisorSetup, st: SupervisorState, k: Tick, goal: tuple[float, float]) -> float:
    """The formation angle that faces ``goal`` from the barycenter [rad].

    Close to the goal (within ``bearing_hold_factor`` times the approach
    threshold) the bearing is noise: the orientation reference is kept.
    """
    dx, dy = goal[0] - k.bary[0], goal[1] - k.bary[1]
    near = math.hypot(dx, dy) <= s.tuning.bearing_hold_factor * s.config.approach_threshold_m
    ref = st.reference.angle
    return ref if near and not math.isnan(ref) else math.atan2(dy, dx)


@fast_init
@dataclass(frozen=True)
class Steering:
    """Where the formation is steered at this tick.

    Attributes:
        angle: orientation reference [rad].
        rate: its rate [rad/s].
        barycenter: the barycenter task's desired point [m].
    """

    angle: float
    rate: float
    barycenter: tuple[float, float]


def steer(
    s: SupervisorSetup,
    st: SupervisorState,
    k: Tick,
    goal: tuple[float, float],
    aim: float,
    wheel_ok: bool,
) -> Steering:
    """Steer the barycenter to ``goal`` [m] and the formation to ``aim`` [rad].

    Updates the orientation reference. With ``wheel_ok``, a turn larger than
    ``turn_first_rad`` is flown forward (turn first): a large turn done on
    the spot would make the boats reverse (and the rope foul), and a fast
    barycenter would orbit the goal; the barycenter aims at a point
    ``turn_lead_m`` ahead, ``turn_first_rad`` off the formation's heading, and
    the reference turns at ``turn_first_rate_rad_s``, so the formation wheels
    forward slowly until it faces the goal.
    """
    c = s.config
    current = k.axis
    turn = wrap_angle(aim - current)
    wheel = wheel_ok and abs(turn) > c.turn_first_rad
    rate_max = c.turn_first_rate_rad_s if wheel else c.orientation_rate_rad_s
    angle, rate = st.reference.step(
        k.t, aim, current, rate_max, c.orientation_lead_rad, s.tuning.reference_settled_rad
    )
    bary_goal = goal
    if wheel:
        head = current + math.copysign(c.turn_first_rad, turn)
        bary_goal = (
            k.bary[0] + c.turn_lead_m * math.cos(head),
            k.bary[1] + c.turn_lead_m * math.sin(head),
        )
    return Steering(angle, rate, bary_goal)


def formation_plan(
    s: SupervisorSetup,
    st: SupervisorState,
    k: Tick,
    phase: Phase,
    goal: tuple[float, float],
    aim: float,
    wheel_ok: bool,
    reason: str,
) -> Plan:
    """The moving phases' plan: safety tasks, orientation, barycenter to ``goal`` [m].

    With a boundary, the barycenter's desired point is kept the planner's
    clearance (``clearance_m``) inside it (:meth:`Boundary.pulled_inside`): an
    object near the shore is waited for there, not chased onto the shore.
    """
    sg = steer(s, st, k, goal, aim, wheel_ok)
    orientation = OrientationTask(desired=sg.angle, gain=s.gains.orientation, desired_rate=sg.rate)
    point = sg.barycenter
    if s.guidance.boundary is not None:  # never aim the formation at the shore
        point = s.guidance.boundary.pulled_inside(point, s.guidance.config.clearance_m)
    barycenter = BarycenterTask(desired=point, gain=s.gains.barycenter)
    return Plan(
        phase,
        (*safety_tasks(s, k, sg.angle), *obstacle_tasks(s, k), orientation, barycenter),
        limits(s, k, phase),
        k.p,
        reason=reason,
        barycenter_goal=goal,
        orientation_goal=sg.angle,
    )
