"""Where the paths end and on which heading: at the goal, at the object, for the barycenter.

* :func:`goal_approach_heading`: the default heading of the final leg at the
  goal, the one that uses the current. The object is towed in the rope's
  bight, behind the barycenter. Arriving *downstream* (final leg along the
  current), the object trails upstream of the barycenter, and when the
  formation slows and releases it, the current carries it on along the final
  leg, onto the goal rather than away from it. Precisely: with a current of at
  least ``threshold_mps``, the heading is the current's direction
  atan2(c_y, c_x); below it the current does not matter and the heading is the
  bearing from ``previous`` (where the transport starts) to the goal, the
  straight line that needs no extra turn; if ``previous`` is at the goal, the
  current's direction if it is not zero, else east (0 rad).
* :func:`object_approach_heading`: the heading of the approach leg at the
  object, the bearing from the object to the goal, so that once the object is
  in the bight the formation leads on towards the goal; at the goal itself,
  the ``fallback``.
* :func:`barycenter_goal`: where the barycenter's path must end for an
  object towed ``tow_depth_m`` behind it to come to the goal.
* :func:`formation_pose`: the formation's pose (barycenter and orientation
  sigma_o) from stacked positions, the start pose of a plan.
"""

from __future__ import annotations

import math

from hqp_caging.errors import require_finite, require_nonnegative
from hqp_caging.guidance.path import Pose
from hqp_caging.interfaces.geometry import as_vec4, wrap_angle

__all__ = [
    "barycenter_goal",
    "formation_pose",
    "goal_approach_heading",
    "object_approach_heading",
]

#: Points closer than this [m] are the same point (no bearing between them).
SAME_POINT_M = 1e-6


def goal_approach_heading(
    goal: tuple[float, float],
    previous: tuple[float, float],
    current: tuple[float, float],
    threshold_mps: float,
) -> float:
    """Default heading of the final leg at the goal [rad]: the one that uses the current.

    Args:
        goal: the goal [m].
        previous: where the transport starts (the object or the barycenter) [m].
        current: the water current (or the object's estimated drift) [m/s].
        threshold_mps: current speed [m/s] from which the leg follows the current.

    Returns:
        atan2(c_y, c_x) if |c| >= threshold_mps, else the bearing from
        ``previous`` to ``goal``; at ``previous == goal`` the current's
        direction, or 0 with no current.
    """
    require_nonnegative("goal_approach_heading.threshold_mps", threshold_mps)
    cx = require_finite("current.x", current[0])
    cy = require_finite("current.y", current[1])
    speed = math.hypot(cx, cy)
    if speed >= threshold_mps and speed > 0.0:
        return math.atan2(cy, cx)
    dx, dy = goal[0] - previous[0], goal[1] - previous[1]
    if math.hypot(dx, dy) > SAME_POINT_M:
        return math.atan2(dy, dx)
    return math.atan2(cy, cx) if speed > 0.0 else 0.0


def object_approach_heading(
    obj: tuple[float, float], goal: tuple[float, float], fallback: float
) -> float:
    """Heading of the approach leg at the object [rad]: the bearing object -> goal.

    Args:
        obj: the object's position [m].
        goal: the goal [m].
        fallback: heading when the object is at the goal [rad] (e.g. the
            bearing from the formation to the object).
    """
    dx, dy = goal[0] - obj[0], goal[1] - obj[1]
    if math.hypot(dx, dy) > SAME_POINT_M:
        return math.atan2(dy, dx)
    return wrap_angle(require_finite("object_approach_heading.fallback", fallback))


def barycenter_goal(
    goal: tuple[float, float], heading: float, tow_depth_m: float
) -> tuple[float, float]:
    """End of the barycenter's path for the object to reach ``goal`` [m].

    The object trails ``tow_depth_m`` [m] behind the barycenter along the
    final leg's ``heading`` [rad], so the barycenter's path ends that far past
    the goal.
    """
    depth = require_nonnegative("barycenter_goal.tow_depth_m", tow_depth_m)
    return (goal[0] + depth * math.cos(heading), goal[1] + depth * math.sin(heading))


def formation_pose(p: object) -> Pose:
    """Barycenter [m] and orientation sigma_o = atan2(d_y, d_x) + pi/2 [rad] of ``p``.

    Args:
        p: stacked positions [x_p, y_p, x_s, y_s] [m], d = p_s - p_p.

    Raises:
        StateError: ``p`` is not four finite numbers.
    """
    xp, yp, xs, ys = as_vec4(p)
    angle = wrap_angle(math.atan2(ys - yp, xs - xp) + 0.5 * math.pi)
    return Pose(0.5 * (xp + xs), 0.5 * (yp + ys), angle)
