"""Planned guidance: the moving phases follow a planned flyable path.

With ``guidance.mode = "planned"`` the supervisor still decides the phases;
in APPROACH, OVERTAKE and TRANSPORT it owns a path
(:class:`~hqp_caging.guidance.PlannedPath`), a line-of-sight follower and a
progress monitor (:class:`~hqp_caging.mission.supervisor.state.GuidedState`),
and builds the barycenter and orientation tasks from the follower's reference.

* **APPROACH** (a new attempt): a path from the formation's pose to the object
  ending on a straight leg of ``approach_leg_m`` on the heading object -> goal
  (or a nearby one, :func:`~hqp_caging.guidance.plan_best`), keeping clear of
  the object before that leg. The first attempt plans to the object's first
  known position (the same for both vessels); a recapture to its tracked one.
* **OVERTAKE** follows the approach path on, along its straight extension
  past the object.
* **TRANSPORT** (entering it): a path from the formation's pose to the point
  the object's tow depth past the goal, its final leg along the current
  (:func:`~hqp_caging.guidance.goal_approach_heading`), slowing on it.
* **Re-plans**, from the formation's pose: when the progress monitor says so
  (off the path, or stalled), when the object has moved more than
  ``APPROACH_REPLAN_M`` from the approach path's end (tried every
  ``RETRY_S``; the new path, to where the object will be at the cruise speed,
  is taken only if it is no longer than the rest of the old one plus a
  turning radius and the distance moved: closer in, the capture rules and a
  recapture take over from a path that would loop), when the approach path
  has been flown to its end without the object between the vessels, and when
  the path has
  been flown to its end without a release (the object passed the goal outside
  the release radius). A recapture plans a new approach.

Both vessels plan at the same phase and attempt changes from their
synchronised beliefs (the formation's pose as each sees it, rounded to
``SHARED_POSITION_M`` and ``SHARED_ANGLE_RAD`` so that small differences of
their estimates rarely change the planner's discrete choices; the goal; the
scenario's current; the object's first known position), so their paths agree
unless their views straddle a rounding step.
A plan that fails mid-mission keeps the previous path (or, without one, the
point guidance of the phase) and is tried again ``RETRY_S`` later.
"""

from __future__ import annotations

import math
from typing import Protocol

from hqp_caging.control.tasks import BarycenterTask, ObstacleTask, OrientationTask, Task
from hqp_caging.errors import GuidanceError
from hqp_caging.guidance import (
    Circle,
    LosFollower,
    Path,
    PlannedPath,
    Pose,
    ProgressMonitor,
    SpeedProfile,
    barycenter_goal,
    formation_pose,
    goal_approach_heading,
    object_approach_heading,
    plan_best,
)
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.supervisor.belief import Plan
from hqp_caging.mission.supervisor.formation import DEGENERATE_M, Tick
from hqp_caging.mission.supervisor.plans import limits, safety_tasks
from hqp_caging.mission.supervisor.setup import GuidanceSetup, SupervisorSetup
from hqp_caging.mission.supervisor.state import GuidedState, PathRecord, SupervisorState

__all__ = [
    "APPROACH_REPLAN_M",
    "RETRY_S",
    "GuidedMachine",
    "guided_plan",
    "plan_approach",
    "plan_transport",
    "shared_pose",
    "tow_depth",
]

#: The object this far from the approach path's end [m] calls for a new approach path.
APPROACH_REPLAN_M = 5.0
#: A failed plan is tried again this much later [s].
RETRY_S = 10.0
#: The start pose is rounded to these steps before planning [m], [rad], so that
#: both vessels, whose views of the formation differ by their estimates, make
#: the planner's discrete choices (the approach heading) alike.
SHARED_POSITION_M = 1.0
SHARED_ANGLE_RAD = math.radians(5.0)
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


def plan_approach(
    g: GuidanceSetup, start: Pose, obj: tuple[float, float], goal: tuple[float, float]
) -> PlannedPath:
    """The approach path from ``start`` to the object at ``obj`` [m], leading on towards ``goal``.

    Raises:
        GuidanceError: no clear path.
    """
    fallback = math.atan2(obj[1] - start.y, obj[0] - start.x)
    heading = object_approach_heading(obj, goal, fallback)
    return plan_best(
        g.config,
        start,
        obj,
        heading,
        g.obstacles,
        g.boundary,
        final_leg_m=g.config.approach_leg_m,
        keep_clear_before_leg=[Circle(obj[0], obj[1], g.object_radius_m)],
    )


def plan_transport(
    g: GuidanceSetup,
    start: Pose,
    obj: tuple[float, float],
    goal: tuple[float, float],
    depth_m: float,
) -> PlannedPath:
    """The transport path from ``start`` that brings an object ``depth_m`` [m] behind to ``goal``.

    Raises:
        GuidanceError: no clear path.
    """
    heading = goal_approach_heading(goal, obj, g.current, g.config.current_threshold_mps)
    end = barycenter_goal(goal, heading, depth_m)
    return plan_best(g.config, start, end, heading, g.obstacles, g.boundary)


def shared_pose(pose: Pose) -> Pose:
    """``pose`` rounded to ``SHARED_POSITION_M`` and ``SHARED_ANGLE_RAD``: the plan's start.

    The follower starts from the closest point of the path, so the rounding
    (at most half a step) costs nothing but a small initial cross-track error.
    """

    def snap(v: float, step: float) -> float:
        return round(v / step) * step

    return Pose(
        snap(pose.x, SHARED_POSITION_M),
        snap(pose.y, SHARED_POSITION_M),
        snap(pose.heading, SHARED_ANGLE_RAD),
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


def _follower(g: GuidanceSetup, path: Path, phase: Phase) -> LosFollower:
    """The follower of ``path``: cruise all along to the object, slowing on the goal's leg."""
    c = g.config
    if phase is Phase.TRANSPORT:
        profile = SpeedProfile.from_config(c)
    else:
        profile = SpeedProfile(c.cruise_speed_mps, c.cruise_speed_mps, c.slowdown_m)
    return LosFollower(path, c.lookahead_m, profile, window_m=c.projection_window_m)


def _replan(m: GuidedMachine, k: Tick, key: tuple[Phase, int], reason: str, replan: bool) -> bool:
    """Plan the path of ``key`` from the formation's pose; False when planning failed."""
    s, st = m.setup, m.state
    gs, g = st.guided, s.guidance
    start = shared_pose(formation_pose(k.p))
    try:
        if key[0] is Phase.TRANSPORT:
            pp = plan_transport(g, start, k.target, s.goal, tow_depth(s, k))
        else:
            obj = st.target0 if st.target0 is not None and not replan else k.target
            if replan:  # lead the drifting object by the time to get there
                lead = math.dist(start.point, obj) / g.config.cruise_speed_mps
                v = k.b.target_velocity
                obj = (obj[0] + v[0] * lead, obj[1] + v[1] * lead)
            pp = plan_approach(g, start, obj, s.goal)
            old, ref = gs.planned, gs.reference
            if reason.startswith("object moved") and old is not None and ref is not None:
                budget = (
                    ref.to_go
                    + g.config.turning_radius_m
                    + math.dist(obj, old.path.point(old.path.length))
                )
                if pp.path.length > budget:
                    return False  # keep the old path: the new one would loop
    except GuidanceError as exc:
        gs.retry_t = k.t + RETRY_S
        if gs.key != key:  # the previous phase's path does not serve this one
            gs.planned = gs.follower = gs.monitor = gs.reference = None
        _record_failure(gs, k.t, key, f"{reason}; plan failed: {exc.reason}")
        gs.key = key
        return False
    gs.key, gs.planned, gs.retry_t = key, pp, math.nan
    gs.follower = _follower(g, pp.path, key[0])
    gs.monitor = ProgressMonitor.from_config(g.config)
    _record(gs, k.t, key, reason, replan, pp)
    return True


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
    s, gs = m.setup, m.state.guided
    if gs.key != key:
        return _entry_reason(gs, key)
    if gs.planned is None:
        return ("retrying a failed plan", True) if k.t >= gs.retry_t else None
    if not math.isnan(gs.retry_t) and k.t < gs.retry_t:
        return None
    if key[0] is Phase.APPROACH and s.caging and m.state.phase is Phase.APPROACH:
        end = gs.planned.path.point(gs.planned.path.length)
        moved = math.dist(end, k.target)
        if moved > APPROACH_REPLAN_M and (math.isnan(gs.moved_t) or k.t >= gs.moved_t):
            gs.moved_t = k.t + RETRY_S
            return f"object moved {moved:.1f} m from the approach path's end", True
    return None


def _status_reason(m: GuidedMachine, k: Tick, key: tuple[Phase, int]) -> str:
    """A re-plan reason from the follower's progress, or ""."""
    s, gs = m.setup, m.state.guided
    assert gs.follower is not None
    assert gs.monitor is not None
    ref = gs.follower.reference(k.bary)
    gs.reference = ref
    status = gs.monitor.update(k.t, ref)
    if m.state.phase is Phase.OVERTAKE:
        return ""  # runs on along the approach path's extension
    if status.off_path:
        return f"off the path by {abs(status.cross_track):.1f} m"
    if status.replan:
        window = s.guidance.config.stall_window_s
        return f"stalled: {status.progress:.1f} m of progress in {window:.0f} s"
    if key[0] is Phase.APPROACH and status.finished:
        return "approach path flown to its end without the object"
    if key[0] is Phase.TRANSPORT and status.finished:
        point = k.target if s.caging else k.bary
        gap = math.dist(point, s.goal)
        c = s.config
        if gap > c.release_radius_m + c.release_pass_margin_m:
            what = "object" if s.caging else "barycenter"
            return f"{what} passed the goal {gap:.1f} m off, outside the release radius"
    return ""


def guided_plan(m: GuidedMachine, k: Tick, phase: Phase, reason: str) -> Plan | None:
    """The plan of a moving phase following its path; None when there is no path (use point).

    Plans, re-plans and records as the module docstring says.
    """
    s, st = m.setup, m.state
    gs = st.guided
    key = _path_key(st, phase)
    due = _due(m, k, key)
    if due is not None:
        _replan(m, k, key, due[0], due[1])
    if gs.planned is None or gs.follower is None:
        return None
    why = _status_reason(m, k, key)
    if why and (math.isnan(gs.retry_t) or k.t >= gs.retry_t) and _replan(m, k, key, why, True):
        assert gs.follower is not None
        assert gs.monitor is not None
        gs.reference = gs.follower.reference(k.bary)
        gs.monitor.update(k.t, gs.reference)
    ref = gs.reference
    assert ref is not None
    st.reference.angle, st.reference.t = ref.orientation, k.t
    g = s.gains
    tasks: list[Task] = safety_tasks(s, k, ref.orientation)
    tasks += [
        ObstacleTask(
            center=(c.x, c.y), radius=c.radius, margin=s.guidance.config.clearance_margin_m
        )
        for c in s.guidance.obstacles
    ]
    tasks += [
        OrientationTask(
            desired=ref.orientation, gain=g.orientation, desired_rate=ref.orientation_rate
        ),
        BarycenterTask(desired=ref.point, gain=g.barycenter, desired_rate=ref.velocity),
    ]
    return Plan(
        phase,
        tuple(tasks),
        limits(s, k, phase),
        k.p,
        reason=reason,
        barycenter_goal=gs.planned.path.point(gs.planned.path.length),
        orientation_goal=ref.orientation,
    )
