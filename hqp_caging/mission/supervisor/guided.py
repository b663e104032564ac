"""Planned guidance: the moving phases follow a planned flyable path.

With ``guidance.mode = "planned"`` the supervisor still decides the phases;
in APPROACH, OVERTAKE and TRANSPORT it owns a path
(:class:`~hqp_caging.guidance.PlannedPath`), a line-of-sight follower and a
progress monitor (:class:`~hqp_caging.mission.supervisor.state.GuidedState`),
and builds the barycenter and orientation tasks from the follower's reference.

* **APPROACH** (a new attempt): a path from the formation's pose to the object
  at ``approach_turning_radius_m`` (no object in tow yet), ending on a
  straight leg of ``approach_leg_m``, its heading chosen over
  every heading at ``approach_heading_cost_m_per_rad`` per radian of
  deviation from the bearing object -> goal
  (:func:`~hqp_caging.guidance.plan_best`), keeping clear of the object
  before that leg. The first attempt plans to the object's first known
  position (the same for both vessels); a recapture to its tracked one. The
  path moves with the object: it is followed in the frame displaced by the
  object's motion since the plan (its tracked position minus the planned
  one), with the object's estimated velocity added to the rate (ramped in
  over ``drift_ramp_s`` from the attempt's start, default 0: at once), so
  that a drifting object does not leave the path's end behind.
* **OVERTAKE** follows the approach path on, along its straight extension
  past the object, the frame frozen where it was when the object entered the U.
* **TRANSPORT** (entering it): a path from the formation's pose to the point
  the object's tow depth past the goal along the final leg, the leg's heading
  chosen over every heading at ``goal_heading_cost_m_per_rad`` per radian of
  deviation from the current's (:func:`~hqp_caging.guidance.goal_approach_heading`;
  into the object's free drift from ``final_leg_upstream_mps``,
  :func:`preferred_leg_heading`),
  slowing on it; the leg is shortened where the goal is close ahead
  (:func:`plan_transport`). On the final leg (from ``object_steering_lead_m``
  before it) the object, not the barycenter, is
  steered onto the line: the object's lateral offset from the barycenter is
  added to the followed point (ramped in over the look-ahead distance).
* **Re-plans**, from the formation's pose: when the progress monitor says so
  (off the path, or stalled), when the approach path has been flown to its
  end without the object between the vessels, and when, on the final leg,
  the object has gone past the goal along it by more than the release
  radius without a release (a miss). A recapture plans a new approach.

The barycenter task's desired point is a virtual target on the path
(:class:`~hqp_caging.guidance.VirtualTarget`, at most ``max_lead_m`` ahead of
the closest point), its rate the line-of-sight velocity; the orientation
task's desired value is the path's tangent, led at most
``orientation_lead_rad`` ahead of the formation's angle (as in point
guidance), with the path's turn rate as its rate.

Both vessels plan at the same phase and attempt changes from their
synchronised beliefs (the formation's pose as each sees it, rounded to
``SHARED_POSITION_M`` and ``SHARED_ANGLE_RAD`` so that small differences of
their estimates rarely change the planner's discrete choices; the goal; the
scenario's current; the object's first known position), so their paths agree
unless their views straddle a rounding step.
A plan that fails mid-mission keeps the previous path (or, without one, the
point guidance of the phase) and is tried again ``RETRY_S`` later.

Path requests run where the supervisor's ``planner`` runs them
(:mod:`~hqp_caging.mission.supervisor.planning`): in the tick (the simulator),
or on a worker thread (a boat node). While a request is under way the
formation follows its phase's previous path, or, when there is none for the
phase (a new phase or attempt), the phase's point guidance; a request that
finishes after its phase or attempt has ended is dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import partial
from typing import Protocol

from hqp_caging._types import fast_init
from hqp_caging.control.tasks import BarycenterTask, OrientationTask, Task
from hqp_caging.errors import GuidanceError
from hqp_caging.guidance import (
    Circle,
    GuidanceConfig,
    GuidanceReference,
    LosFollower,
    PathStatus,
    PlannedPath,
    Pose,
    ProgressMonitor,
    SpeedProfile,
    VirtualTarget,
    barycenter_goal,
    formation_pose,
    goal_approach_heading,
    governor_scales,
    object_approach_heading,
    plan_best,
    plan_with,
    search_budget_scope,
)
from hqp_caging.interfaces.geometry import wrap_angle
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.supervisor.belief import Plan
from hqp_caging.mission.supervisor.formation import DEGENERATE_M, Tick
from hqp_caging.mission.supervisor.planning import PendingPlan, PlanRunner
from hqp_caging.mission.supervisor.plans import limits, obstacle_tasks, safety_tasks
from hqp_caging.mission.supervisor.setup import GuidanceSetup, SupervisorSetup
from hqp_caging.mission.supervisor.state import GuidedState, PathRecord, SupervisorState

__all__ = [
    "MISS_REASON",
    "RETRY_S",
    "GuidedMachine",
    "crab_angle",
    "guided_plan",
    "last_turn",
    "plan_approach",
    "plan_transport",
    "preferred_leg_heading",
    "shared_point",
    "shared_pose",
    "tow_depth",
]

#: A failed plan is tried again this much later [s].
RETRY_S = 10.0
#: The start pose is rounded to these steps before planning [m], [rad], so that
#: both vessels, whose views of the formation differ by their estimates, make
#: the planner's discrete choices (the approach heading) alike.
SHARED_POSITION_M = 1.0
SHARED_ANGLE_RAD = math.radians(5.0)
#: Final legs tried for the transport, as fractions of ``final_leg_m``.
LEG_FRACTIONS: tuple[float, ...] = (1.0, 0.5, 0.25)
#: The re-plan reason of a miss at the goal (its details follow in brackets).
MISS_REASON = "missed the goal"
#: Spacing of the recorded path polylines [m].
RECORD_STEP_M = 1.0


class GuidedMachine(Protocol):
    """What planned guidance sees of the supervisor."""

    @property
    def setup(self) -> SupervisorSetup:
        """The fixed configuration."""
        ...

    @property
    def state(self) -> SupervisorState:
        """The mutable state."""
        ...

    @property
    def planner(self) -> PlanRunner:
        """Where path requests run (in the tick, or on a worker thread)."""
        ...


def plan_approach(
    g: GuidanceSetup, start: Pose, obj: tuple[float, float], goal: tuple[float, float]
) -> PlannedPath:
    """The approach path from ``start`` to the object at ``obj`` [m], leading on towards ``goal``.

    Raises:
        GuidanceError: no clear path.
    """
    fallback = math.atan2(obj[1] - start.y, obj[0] - start.x)
    heading = object_approach_heading(obj, goal, fallback)
    # no object in tow yet: the formation turns tighter than with it
    config = replace(g.config, turning_radius_m=g.config.approach_turning_radius_m)
    return plan_best(
        config,
        start,
        obj,
        heading,
        g.obstacles,
        g.boundary,
        final_leg_m=g.config.approach_leg_m,
        keep_clear_before_leg=[Circle(obj[0], obj[1], g.object_radius_m)],
        cost_m_per_rad=g.config.approach_heading_cost_m_per_rad,
        max_deviation_rad=math.pi,
    )


def preferred_leg_heading(
    g: GuidanceSetup, obj: tuple[float, float], goal: tuple[float, float]
) -> float:
    """The final leg's preferred heading at ``goal`` [rad] for a transport from ``obj`` [m].

    With the current (:func:`~hqp_caging.guidance.goal_approach_heading`);
    or, from ``final_leg_upstream_mps`` [m/s] of flow (the object's free
    drift with ``final_leg_upstream_drift`` and a known drift, else the
    current), into that flow: towed slowly down it the object meets little
    flow and hangs loose in the bight, and the boats lose steerage. The
    planner weighs deviations from it at ``goal_heading_cost_m_per_rad``.
    """
    c = g.config
    flow = g.final_leg_drift
    heading = goal_approach_heading(goal, obj, flow, c.current_threshold_mps)
    if c.final_leg_upstream_mps is None:
        return heading
    if c.final_leg_upstream_drift and g.drift is not None:
        flow = g.drift
    if math.hypot(*flow) >= max(c.final_leg_upstream_mps, c.current_threshold_mps):
        # into the flow: the boats keep steerage, the object's drag holds it behind
        return math.atan2(-flow[1], -flow[0])
    return heading


def plan_transport(
    g: GuidanceSetup,
    start: Pose,
    obj: tuple[float, float],
    goal: tuple[float, float],
    depth_m: float,
    leg_fractions: tuple[float, ...] = LEG_FRACTIONS,
) -> PlannedPath:
    """The transport path from ``start`` that brings an object ``depth_m`` [m] behind to ``goal``.

    The final leg is ``final_leg_m`` long, or shorter where that saves more
    path than it gives up leg (a goal close ahead of the formation, which a
    full leg would put inside the turning circle: a loop of several turning
    radii): legs of 1, 1/2 and 1/4 of ``final_leg_m`` are tried, each at
    cost = length + ``goal_heading_cost_m_per_rad`` x |deviation from the
    current's heading| + the leg given up [m].

    Raises:
        GuidanceError: no clear path.
    """
    c = g.config
    heading = preferred_leg_heading(g, obj, goal)
    best: tuple[float, PlannedPath] | None = None
    first: GuidanceError | None = None
    for fraction in leg_fractions:
        leg = fraction * c.final_leg_m
        if best is not None and best[0] <= math.dist(start.point, goal) + (c.final_leg_m - leg):
            break  # no shorter leg can be cheaper
        for direct in (False, True):
            try:
                pp = (
                    _plan_direct_leg(g, start, goal, depth_m, leg)
                    if direct
                    else _plan_transport_leg(g, start, goal, heading, depth_m, leg)
                )
            except GuidanceError as exc:
                first = first or exc
                continue
            limit = c.short_leg_max_turn_rad
            if fraction < 1.0 and limit is not None and last_turn(pp) > limit:
                # the object cuts the last turn in the bight and needs the leg to settle
                first = first or GuidanceError(
                    (start.x, start.y, start.heading), goal, "a short leg after a turn"
                )
                continue
            dev = abs(wrap_angle(pp.approach_heading - heading))
            cost = pp.path.length + c.goal_heading_cost_m_per_rad * dev + (c.final_leg_m - leg)
            if best is None or cost < best[0]:
                best = (cost, pp)
    if best is None:
        assert first is not None
        raise first
    return _aimed_off(g, start, goal, depth_m, best[1])


#: The largest aim-off of the final leg from the goal [m] (:func:`_aimed_off`).
MAX_AIM_OFF_M = 4.0


def _aimed_off(
    g: GuidanceSetup, start: Pose, goal: tuple[float, float], depth_m: float, pp: PlannedPath
) -> PlannedPath:
    """``pp`` with its final leg laid up-drift of ``goal`` (the drift across it x ``drift_aim_s``).

    On the slow end of the leg the rope's bight holds the object loosely and
    the drift across the leg sets it sideways; the leg is moved the other way
    by the object's free drift across it (the current's without one) times
    ``drift_aim_s`` (at most :data:`MAX_AIM_OFF_M`), on the same heading and
    length. ``pp`` itself when that is off, the offset is negligible or no
    such path is clear.
    """
    c = g.config
    if c.drift_aim_s <= 0.0:
        return pp
    drift = g.drift if g.drift is not None else g.current
    h = pp.approach_heading
    nx, ny = -math.sin(h), math.cos(h)
    off = -(drift[0] * nx + drift[1] * ny) * c.drift_aim_s
    off = max(-MAX_AIM_OFF_M, min(MAX_AIM_OFF_M, off))
    if abs(off) < 0.1:
        return pp
    aim = (goal[0] + off * nx, goal[1] + off * ny)
    try:
        return _plan_on_heading(g, start, aim, h, depth_m, pp.final_leg.length)
    except GuidanceError:
        return pp


def last_turn(pp: PlannedPath) -> float:
    """How much the path turns just before its final leg [rad].

    The absolute turning of the arcs between the last straight piece before
    the final leg (or the path's start) and the leg: what a towed object,
    which cuts the turn in the rope's bight, enters the leg off the line by.
    Zero-length segments are skipped.
    """
    turn = 0.0
    for seg in reversed(pp.path.segments[:-1]):
        if seg.length <= 0.0:
            continue
        if seg.straight:
            break
        turn += abs(seg.curvature) * seg.length
    return turn


def _plan_direct_leg(
    g: GuidanceSetup,
    start: Pose,
    goal: tuple[float, float],
    depth_m: float,
    leg_m: float,
) -> PlannedPath:
    """:func:`plan_transport`'s candidate whose final leg lies on the bearing start -> goal.

    The heading the formation needs no turn for when it already faces the
    goal (as it does after an approach that led on towards it): a straight
    line where the headings ``plan_best`` tries (steps from the current's)
    would all need an S-bend or a loop.

    Raises:
        GuidanceError: no clear path, or the goal is at the start.
    """
    dx, dy = goal[0] - start.x, goal[1] - start.y
    if math.hypot(dx, dy) < SHARED_POSITION_M:
        raise GuidanceError((start.x, start.y, start.heading), goal, "the goal is at the start")
    return _plan_on_heading(g, start, goal, math.atan2(dy, dx), depth_m, leg_m)


def _plan_on_heading(
    g: GuidanceSetup,
    start: Pose,
    goal: tuple[float, float],
    heading: float,
    depth_m: float,
    leg_m: float,
) -> PlannedPath:
    """The transport path with a ``leg_m`` [m] final leg on ``heading`` [rad].

    It ends ``depth_m`` [m] past ``goal``: where the barycenter is when the
    object trailing it is at the goal.
    """
    return plan_with(
        g.config,
        start,
        barycenter_goal(goal, heading, depth_m),
        heading,
        g.obstacles,
        g.boundary,
        final_leg_m=leg_m,
    )


def _plan_transport_leg(
    g: GuidanceSetup,
    start: Pose,
    goal: tuple[float, float],
    heading: float,
    depth_m: float,
    leg_m: float,
) -> PlannedPath:
    """:func:`plan_transport` for one final leg of ``leg_m`` [m]."""
    # a final leg that arrives from the other side of the goal costs a loop of
    # several turning radii: every heading is tried, the current's preferred
    best = plan_best(
        g.config,
        start,
        barycenter_goal(goal, heading, depth_m),
        heading,
        g.obstacles,
        g.boundary,
        final_leg_m=leg_m,
        cost_m_per_rad=g.config.goal_heading_cost_m_per_rad,
        max_deviation_rad=math.pi,
    )
    h = best.approach_heading
    if abs(wrap_angle(h - heading)) < 1e-9 or depth_m <= 0.0:
        return best
    try:  # the object trails along the chosen leg: end the path that far past the goal
        return _plan_on_heading(g, start, goal, h, depth_m, leg_m)
    except GuidanceError:
        return best


def _snap(v: float, step: float) -> float:
    return round(v / step) * step


def shared_point(p: tuple[float, float]) -> tuple[float, float]:
    """``p`` [m] rounded to ``SHARED_POSITION_M`` (a plan's shared input)."""
    return (_snap(p[0], SHARED_POSITION_M), _snap(p[1], SHARED_POSITION_M))


def shared_pose(pose: Pose) -> Pose:
    """``pose`` rounded to ``SHARED_POSITION_M`` and ``SHARED_ANGLE_RAD``: the plan's start.

    The follower starts from the closest point of the path, so the rounding
    (at most half a step) costs nothing but a small initial cross-track error.
    """
    return Pose(
        _snap(pose.x, SHARED_POSITION_M),
        _snap(pose.y, SHARED_POSITION_M),
        _snap(pose.heading, SHARED_ANGLE_RAD),
    )


def tow_depth(s: SupervisorSetup, k: Tick) -> float:
    """How far the object trails behind the barycenter along the formation's axis [m].

    Clamped to [0, ``steer_depth_rope_fraction`` x rope length]; zero without an object.
    """
    if not s.caging:
        return 0.0
    ax, ay = (-k.d[1] / k.r, k.d[0] / k.r) if k.r > DEGENERATE_M else (0.0, 0.0)
    depth = (k.bary[0] - k.target[0]) * ax + (k.bary[1] - k.target[1]) * ay
    return min(max(depth, 0.0), s.tuning.steer_depth_rope_fraction * s.rope_length_m)


def _record(
    gs: GuidedState, t: float, key: tuple[Phase, int], reason: str, replan: bool, pp: PlannedPath
) -> None:
    path = pp.path
    start, end = path.pose(0.0), path.point(path.length)
    pts = tuple((float(x), float(y)) for x, y in path.sample(RECORD_STEP_M))
    gs.records.append(
        PathRecord(
            t=t,
            phase=key[0],
            attempt=key[1],
            reason=reason,
            replan=replan,
            start=(start.x, start.y, start.heading),
            goal=end,
            heading=pp.approach_heading,
            length=path.length,
            points=pts,
        )
    )


def _profile(g: GuidanceSetup, phase: Phase) -> SpeedProfile:
    """The speed profile: the approach speed all along to the object, slowing on the goal's leg."""
    if phase is Phase.TRANSPORT:
        return SpeedProfile.from_config(g.config)
    return SpeedProfile.approach_from_config(g.config)


def _request(
    t: float,
    g: GuidanceSetup,
    key: tuple[Phase, int],
    reason: str,
    start: Pose,
    target: tuple[float, float],
    goal: tuple[float, float],
    depth_m: float,
    anchor: tuple[float, float] | None,
) -> PlannedPath:
    """Plan the path of ``key`` asked for at ``t`` [s] from ``start`` (one request, one budget).

    Reads only its arguments (frozen values) and the process's approach plans
    (:data:`_APPROACH_PLANS`, single dictionary operations), so it may run on
    another thread.

    Raises:
        GuidanceError: no clear path (or the budget spent).
    """
    with search_budget_scope(g.config.search_budget):  # one request, one budget
        if key[0] is Phase.TRANSPORT:
            tg, fractions = g, LEG_FRACTIONS
            if reason.startswith(MISS_REASON):
                # turn back on a tighter loop: the tow is slow on the final leg
                tight = replace(g.config, turning_radius_m=g.config.miss_turning_radius_m)
                if not g.config.short_leg_rule_on_miss:  # the loop back as before
                    tight = replace(tight, short_leg_max_turn_rad=None)
                tg = replace(g, config=tight)
                if g.config.miss_full_leg:  # the loop is flown anyway: a full leg to settle
                    fractions = LEG_FRACTIONS[:1]
            return plan_transport(tg, start, target, goal, depth_m, fractions)
        assert anchor is not None
        return _shared_approach(t, g, start, anchor, goal)


def _replan(m: GuidedMachine, k: Tick, key: tuple[Phase, int], reason: str, replan: bool) -> bool:
    """Ask for the path of ``key`` from the formation's pose; True when it is in use now.

    With the inline runner the path is planned (or has failed: False) on
    return; with a background one it is collected by a later tick
    (:func:`_collect`).
    """
    s, st = m.setup, m.state
    gs, g = st.guided, s.guidance
    if gs.key != key:
        gs.key_t = k.t
    start = shared_pose(formation_pose(k.p))
    anchor: tuple[float, float] | None = None
    if key[0] is not Phase.TRANSPORT:
        obj = st.target0 if st.target0 is not None and not replan else k.target
        anchor = shared_point(obj)
    job = partial(_request, k.t, g, key, reason, start, k.target, s.goal, tow_depth(s, k), anchor)
    ticket = m.planner.submit(job)
    gs.pending = PendingPlan(key, reason, replan, k.t, anchor, ticket)
    return _collect(m, k, key)


def _collect(m: GuidedMachine, k: Tick, key: tuple[Phase, int]) -> bool:
    """Put the pending request's path in use if it is done; True when a path was put in use.

    A request for another key than this tick's (the phase or attempt changed
    while it ran) is dropped. A failed request keeps the previous path of its
    key (or none) and is tried again ``RETRY_S`` later.
    """
    s, st = m.setup, m.state
    gs, g = st.guided, s.guidance
    req = gs.pending
    if req is None or not req.ticket.done():
        return False
    gs.pending = None
    if req.key != key:
        return False
    try:
        pp = req.ticket.result()
    except GuidanceError as exc:
        gs.retry_t = k.t + RETRY_S
        if gs.key != key:  # the previous phase's path does not serve this one
            gs.planned = gs.follower = gs.monitor = gs.reference = gs.virtual = None
            gs.anchor, gs.offset = None, (0.0, 0.0)
        _record_failure(gs, req.t, key, f"{req.reason}; plan failed: {exc.reason}")
        gs.key = key
        return False
    gs.key, gs.planned, gs.retry_t = key, pp, math.nan
    profile = _profile(g, key[0])
    c = g.config
    gs.follower = LosFollower(pp.path, c.lookahead_m, profile, window_m=c.projection_window_m)
    gs.virtual = VirtualTarget(pp.path, profile, c.max_lead_m)
    gs.monitor = ProgressMonitor.from_config(c)
    gs.anchor = req.anchor if s.caging else None
    gs.offset = (0.0, 0.0)
    _record(gs, req.t, key, req.reason, req.replan, pp)
    return True


#: Approach plans made in this process: (time, setup, start, object, goal) -> the
#: plan. Both vessels plan the approach at the same tick from the same shared
#: inputs (the rounded start pose and object, the goal): the second vessel takes
#: the first one's plan instead of searching again. The planner's answer is a
#: function of its inputs; its caches (shared by the process's vessels) change
#: only its work, so the second search, after the first, would succeed within
#: the same budget and end on the same path.
_APPROACH_PLANS: dict[tuple[object, ...], PlannedPath] = {}
#: At most this many plans are kept (then the memory starts again).
_APPROACH_PLANS_MAX = 64


def _shared_approach(
    t: float, g: GuidanceSetup, start: Pose, obj: tuple[float, float], goal: tuple[float, float]
) -> PlannedPath:
    """:func:`plan_approach` at time ``t`` [s], remembered (see :data:`_APPROACH_PLANS`).

    Raises:
        GuidanceError: no clear path (not remembered: a retry searches again).
    """
    key = (t, g, start.as_tuple(), obj, goal)
    try:
        known = _APPROACH_PLANS.get(key)
    except TypeError:  # a setup that cannot be hashed: plan every time
        return plan_approach(g, start, obj, goal)
    if known is None:
        known = plan_approach(g, start, obj, goal)
        if len(_APPROACH_PLANS) >= _APPROACH_PLANS_MAX:
            _APPROACH_PLANS.clear()
        _APPROACH_PLANS[key] = known
    return known


def _record_failure(gs: GuidedState, t: float, key: tuple[Phase, int], reason: str) -> None:
    gs.records.append(
        PathRecord(
            t=t,
            phase=key[0],
            attempt=key[1],
            reason=reason,
            replan=True,
            start=(math.nan, math.nan, math.nan),
            goal=(math.nan, math.nan),
            heading=math.nan,
            length=0.0,
            points=(),
        )
    )


def _path_key(st: SupervisorState, phase: Phase) -> tuple[Phase, int]:
    """APPROACH and OVERTAKE share the approach path; TRANSPORT has its own."""
    return (Phase.TRANSPORT if phase is Phase.TRANSPORT else Phase.APPROACH, st.attempt)


def _entry_reason(gs: GuidedState, key: tuple[Phase, int]) -> tuple[str, bool]:
    """Why a path is planned on a key change, and whether that is a re-plan (a recapture)."""
    if key[0] is Phase.APPROACH and key[1] > 0:
        return "recapture: new approach path", True
    return f"entering {key[0].name}", False


def _due(m: GuidedMachine, k: Tick, key: tuple[Phase, int]) -> tuple[str, bool] | None:
    """The reason to plan anew at this tick, or None to keep the path."""
    gs = m.state.guided
    if gs.key != key:
        return _entry_reason(gs, key)
    if gs.planned is None:
        return ("retrying a failed plan", True) if k.t >= gs.retry_t else None
    return None


@fast_init
@dataclass(frozen=True)
class _Track:
    """Where the formation is on its path at this tick, in the path's frame.

    Attributes:
        ref: the follower's reference for the (shifted) barycenter.
        status: the progress monitor's verdict.
        shift: what was added to the barycenter to get the followed point [m]
            (the path frame's offset removed, the object's lateral offset added
            on the goal's leg); the references are shifted back by it.
        drift: the path frame's velocity [m/s] (the object's, while the
            approach path moves with it).
    """

    ref: GuidanceReference
    status: PathStatus
    shift: tuple[float, float]
    drift: tuple[float, float]


def _track(m: GuidedMachine, k: Tick, key: tuple[Phase, int]) -> _Track:
    """Follow the path from this tick's barycenter (see :func:`guided_plan`)."""
    s, st = m.setup, m.state
    gs = st.guided
    assert gs.follower is not None
    assert gs.monitor is not None
    assert gs.planned is not None
    drift = (0.0, 0.0)
    if gs.anchor is not None and st.phase is Phase.APPROACH:
        # the approach path moves with the object (frozen once it is in the U)
        gs.offset = (k.target[0] - gs.anchor[0], k.target[1] - gs.anchor[1])
        # the tracker's velocity is noise (up to 1 m/s) for its first seconds;
        # drift_ramp_s > 0 feeds it forward gradually from the attempt's start
        ramp = s.guidance.config.drift_ramp_s
        w = min(max((k.t - gs.key_t) / ramp, 0.0), 1.0) if ramp > 0.0 else 1.0
        vx, vy = k.b.target_velocity
        drift = (w * vx, w * vy)
    ox, oy = gs.offset
    q = (k.bary[0] - ox, k.bary[1] - oy)
    sx, sy = -ox, -oy
    if key[0] is Phase.TRANSPORT and s.caging:
        c = s.guidance.config
        w = _leg_weight(gs.planned, gs.follower.last_s, c.lookahead_m, c.object_steering_lead_m)
        if w > 0.0:
            # from object_steering_lead_m before the goal's leg the object, not the
            # barycenter, is steered onto the path (its offset along the path's normal)
            last = gs.follower.last_s
            h = gs.planned.path.heading(last if last is not None else 0.0)
            nx, ny = -math.sin(h), math.cos(h)
            lateral = w * ((k.target[0] - k.bary[0]) * nx + (k.target[1] - k.bary[1]) * ny)
            q = (q[0] + lateral * nx, q[1] + lateral * ny)
            sx, sy = sx + lateral * nx, sy + lateral * ny
    ref = gs.follower.reference(q)
    status = gs.monitor.update(k.t, ref)
    return _Track(ref, status, (sx, sy), drift)


def _leg_weight(pp: PlannedPath, s_last: float | None, ramp_m: float, lead_m: float = 0.0) -> float:
    """0 until ``lead_m`` [m] before the goal's final leg, then rising to 1 over ``ramp_m`` [m].

    The start is clamped to the path's start (ramped in from there).
    """
    if s_last is None:
        return 0.0
    start = max(pp.path.length - pp.final_leg.length - lead_m, 0.0)
    return min(max((s_last - start) / ramp_m, 0.0), 1.0)


def _status_reason(m: GuidedMachine, k: Tick, key: tuple[Phase, int], tr: _Track) -> str:
    """A re-plan reason from the follower's progress, or ""."""
    s, st = m.setup, m.state
    status = tr.status
    if st.phase is Phase.OVERTAKE:
        return ""  # runs on along the approach path's extension
    if status.off_path:
        return f"off the path by {abs(status.cross_track):.1f} m"
    if status.replan:
        window = s.guidance.config.stall_window_s
        return f"stalled: {status.progress:.1f} m of progress in {window:.0f} s"
    if key[0] is Phase.APPROACH and status.finished:
        return "approach path flown to its end without the object"
    if key[0] is Phase.TRANSPORT:
        return _missed(m, k)
    return ""


def _missed(m: GuidedMachine, k: Tick) -> str:
    """Why the transport path must be planned anew at the goal (a miss), or "".

    A miss: on the final leg (or its extension), the object (the barycenter
    without one) has gone past the goal along the leg by more than the
    release radius, outside the release radius plus margin.
    """
    s, gs = m.setup, m.state.guided
    assert gs.planned is not None
    assert gs.follower is not None
    if _leg_weight(gs.planned, gs.follower.last_s, 1e-9) < 1.0:
        return ""
    point = k.target if s.caging else k.bary
    h = gs.planned.approach_heading
    past = (point[0] - s.goal[0]) * math.cos(h) + (point[1] - s.goal[1]) * math.sin(h)
    gap = math.dist(point, s.goal)
    c = s.config
    if past > c.release_radius_m and gap > c.release_radius_m + c.release_pass_margin_m:
        what = "object" if s.caging else "barycenter"
        return f"{MISS_REASON} ({what} passed the goal {gap:.1f} m off, outside the release radius)"
    return ""


def crab_angle(
    heading: float, speed_along: float, drift: tuple[float, float], max_rad: float
) -> float:
    """How far off a leg of ``heading`` [rad] the formation faces into the object's flow [rad].

    A towed object trails along its velocity relative to its free drift
    (the water's and the wind's push): moving along the leg at
    ``speed_along`` [m/s] over ground with a free drift ``drift`` [m/s], its
    flow is ``speed_along`` x tangent - ``drift``, and the angle of that flow
    off the tangent (positive: to the left) is returned, clamped to
    +-``max_rad``. A cross drift to the right turns the formation to the
    left, into it; a flow that does not go forward along the leg (a drift
    along the leg faster than the formation) gives the clamp on the side of
    its lateral part (0 without one). ``max_rad`` <= 0: always 0.
    """
    if max_rad <= 0.0:
        return 0.0
    tx, ty = math.cos(heading), math.sin(heading)
    along = speed_along - (drift[0] * tx + drift[1] * ty)
    lateral = -(drift[0] * -ty + drift[1] * tx)
    if along <= 0.0:
        return math.copysign(max_rad, lateral) if lateral != 0.0 else 0.0
    return max(-max_rad, min(max_rad, math.atan2(lateral, along)))


def _crab(m: GuidedMachine, k: Tick, key: tuple[Phase, int], ref: GuidanceReference) -> float:
    """The crab angle on this tick's final leg (:func:`crab_angle`, ramped in as the steering)."""
    s, gs = m.setup, m.state.guided
    c = s.guidance.config
    if c.final_leg_crab_max_rad <= 0.0 or key[0] is not Phase.TRANSPORT or not s.caging:
        return 0.0
    assert gs.planned is not None
    assert gs.follower is not None
    w = _leg_weight(gs.planned, gs.follower.last_s, c.lookahead_m, c.object_steering_lead_m)
    if w <= 0.0:
        return 0.0
    own = k.b.own.velocity
    peer = k.b.peer.velocity if k.b.peer is not None else own
    h = ref.path_heading
    along = 0.5 * ((own[0] + peer[0]) * math.cos(h) + (own[1] + peer[1]) * math.sin(h))
    drift = s.guidance.drift if s.guidance.drift is not None else s.guidance.current
    speed = max(along, c.arrival_speed_mps)
    return w * crab_angle(h, speed, drift, c.final_leg_crab_max_rad)


def _turn_rate(k: Tick, ref: GuidanceReference) -> float:
    """The path's turn rate at the speed the barycenter makes along it [rad/s].

    kappa ds/dt with ds/dt from the barycenter's estimated velocity (the mean
    of the two vessels') along the tangent, not from the planned speed: the
    formation delivers part of its commanded speed, and a feed-forward at the
    planned speed turns it ahead of the path. Never negative progress (the
    formation does not turn back along the path).
    """
    own = k.b.own.velocity
    peer = k.b.peer.velocity if k.b.peer is not None else own
    vx, vy = 0.5 * (own[0] + peer[0]), 0.5 * (own[1] + peer[1])
    h = ref.path_heading
    along = vx * math.cos(h) + vy * math.sin(h)
    sdot = along / max(1.0 - ref.curvature * ref.cross_track, 0.1)
    return ref.curvature * max(sdot, 0.0)


def _governed(
    k: Tick,
    barycenter_gain: float,
    c: GuidanceConfig,
    desired: tuple[float, float],
    velocity: tuple[float, float],
    angle: float,
    rate: float,
    boat_speed_mps: float,
) -> tuple[tuple[float, float], tuple[float, float], float, float]:
    """The references scaled so that the boat velocities they imply stay within ``boat_speed_mps``.

    The barycenter task asks for v_b = velocity + gain (desired - barycenter),
    the orientation task for omega = rate + gain wrap(angle - axis); with the
    factors of :func:`governor_scales` the velocity and the error of each
    are scaled alike (so the task's answer scales) and returned as
    (desired, velocity, angle, rate).
    """
    bx, by = k.bary
    ex, ey = desired[0] - bx, desired[1] - by
    vb = (velocity[0] + barycenter_gain * ex, velocity[1] + barycenter_gain * ey)
    err = wrap_angle(angle - k.axis)
    omega = rate + c.orientation_gain * err
    alpha, beta = governor_scales(vb, omega, k.d, boat_speed_mps)
    if alpha >= 1.0 and beta >= 1.0:
        return desired, velocity, angle, rate
    return (
        (bx + alpha * ex, by + alpha * ey),
        (alpha * velocity[0], alpha * velocity[1]),
        wrap_angle(k.axis + beta * err),
        beta * rate,
    )


def _distance_bound(s: SupervisorSetup, phase: Phase) -> float | None:
    """The distance task's bound in ``phase`` on a planned path [m] (None: the supervisor's).

    TRANSPORT tows with the boats at most ``guidance.transport_distance_m``
    apart (see :class:`~hqp_caging.guidance.GuidanceConfig`).
    """
    if phase is not Phase.TRANSPORT:
        return None
    return s.guidance.config.transport_bound(s.config.distance_bound_m)


def guided_plan(m: GuidedMachine, k: Tick, phase: Phase, reason: str) -> Plan | None:
    """The plan of a moving phase following its path; None when there is no path (use point).

    Plans, re-plans and records as the module docstring says. The barycenter
    task's desired point is the virtual target (:class:`VirtualTarget`, up to
    ``max_lead_m`` ahead of the closest point), its rate the line-of-sight
    velocity plus the path frame's drift.
    """
    s, st = m.setup, m.state
    gs = st.guided
    key = _path_key(st, phase)
    if gs.pending is not None:
        _collect(m, k, key)
    if gs.pending is None:
        due = _due(m, k, key)
        if due is not None:
            _replan(m, k, key, due[0], due[1])
    if gs.planned is None or gs.follower is None or gs.key != key:
        return None  # no path for this phase (yet): the phase's point guidance
    tr = _track(m, k, key)
    why = _status_reason(m, k, key, tr)
    if (
        why
        and gs.pending is None
        and (math.isnan(gs.retry_t) or k.t >= gs.retry_t)
        and _replan(m, k, key, why, True)
    ):
        tr = _track(m, k, key)
    ref = gs.reference = tr.ref
    assert gs.virtual is not None
    vx, vy = gs.virtual.update(k.t, ref.s)
    desired = (vx - tr.shift[0], vy - tr.shift[1])
    velocity = (ref.velocity[0] + tr.drift[0], ref.velocity[1] + tr.drift[1])
    # the orientation reference leads the formation's angle by at most
    # orientation_lead_rad, as in point guidance: a reference far ahead would
    # make the orientation task (above the barycenter) ask for large opposite
    # velocities of the boats, which they answer by turning away from the path
    lead = s.config.orientation_lead_rad
    facing = ref.orientation + _crab(m, k, key, ref)  # on the final leg: into the object's flow
    angle = wrap_angle(k.axis + max(-lead, min(lead, wrap_angle(facing - k.axis))))
    g = s.gains
    c = s.guidance.config
    rate = _turn_rate(k, ref)
    if c.reference_governor:
        # the capture (OVERTAKE) at the towing bound: the object meets the rope slower
        bound = c.approach_boat_speed_mps if st.phase is Phase.APPROACH else c.boat_speed_mps
        desired, velocity, angle, rate = _governed(
            k, g.barycenter, c, desired, velocity, angle, rate, bound
        )
    st.reference.angle, st.reference.t = angle, k.t
    tasks: list[Task] = safety_tasks(s, k, angle, _distance_bound(s, phase))
    tasks += obstacle_tasks(s, k)
    tasks += [
        OrientationTask(desired=angle, gain=c.orientation_gain, desired_rate=rate),
        BarycenterTask(desired=desired, gain=g.barycenter, desired_rate=velocity),
    ]
    end = gs.planned.path.end_point
    return Plan(
        phase,
        tuple(tasks),
        limits(s, k, phase),
        k.p,
        reason=reason,
        barycenter_goal=(end[0] - tr.shift[0], end[1] - tr.shift[1]),
        orientation_goal=angle,
    )
