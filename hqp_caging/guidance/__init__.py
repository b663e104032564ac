"""Guidance: paths the formation can fly, and the references that follow them.

Between the supervisor (which decides where the formation must go: the
object, the goal, a release point) and the merger (which tracks the
barycenter and orientation tasks' desired values and rates), the same for
NSB and HQP. Depends on :mod:`hqp_caging.interfaces` and
:mod:`hqp_caging.errors` only.

=====================  =========================================================
``path``               :class:`Path` of straight and circular :class:`Segment` s,
                       projection, sampling
``dubins``             shortest bounded-curvature forward paths between poses
``obstacles``          :class:`Circle`, :class:`Boundary`, clearance checks
``planner``            :func:`plan`: a Dubins path, then a straight final leg
                       on an approach heading, clear of obstacles
``approach``           default approach headings (the current; towards the goal)
``los``                line-of-sight follower, speed profile, progress monitor
``config``             :class:`GuidanceConfig`, every parameter with its unit
=====================  =========================================================

Frames: local x east / y north [m]; angles counter-clockwise from east [rad];
curvature and cross-track error positive to the left.
"""

from hqp_caging.guidance.approach import (
    barycenter_goal,
    formation_pose,
    goal_approach_heading,
    object_approach_heading,
)
from hqp_caging.guidance.config import GuidanceConfig
from hqp_caging.guidance.dubins import DubinsPath, dubins_paths, shortest_dubins
from hqp_caging.guidance.governor import governor_scales
from hqp_caging.guidance.los import (
    GuidanceReference,
    LosFollower,
    PathStatus,
    ProgressMonitor,
    SpeedProfile,
    VirtualTarget,
    los_reference,
    point_at,
    prepare_compiled_reference,
)
from hqp_caging.guidance.obstacles import Boundary, Circle, ClearanceReport, path_clearance
from hqp_caging.guidance.path import Path, Pose, Projection, Segment, arc, line
from hqp_caging.guidance.planner import (
    PlannedPath,
    heading_candidates,
    plan,
    plan_best,
    plan_with,
    search_budget_scope,
)

__all__ = [
    "Boundary",
    "Circle",
    "ClearanceReport",
    "DubinsPath",
    "GuidanceConfig",
    "GuidanceReference",
    "LosFollower",
    "Path",
    "PathStatus",
    "PlannedPath",
    "Pose",
    "ProgressMonitor",
    "Projection",
    "Segment",
    "SpeedProfile",
    "VirtualTarget",
    "arc",
    "barycenter_goal",
    "dubins_paths",
    "formation_pose",
    "goal_approach_heading",
    "governor_scales",
    "heading_candidates",
    "line",
    "los_reference",
    "object_approach_heading",
    "path_clearance",
    "plan",
    "plan_best",
    "plan_with",
    "point_at",
    "prepare_compiled_reference",
    "search_budget_scope",
    "shortest_dubins",
]
