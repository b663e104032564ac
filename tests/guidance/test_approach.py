"""Approach headings: the current at the goal, towards the goal at the object; formation pose."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hqp_caging.control.tasks import OrientationTask
from hqp_caging.errors import ConfigError, StateError
from hqp_caging.guidance.approach import (
    barycenter_goal,
    formation_pose,
    goal_approach_heading,
    object_approach_heading,
)
from hqp_caging.interfaces.geometry import wrap_angle
from tests.guidance.strategies import coords, headings

THRESHOLD = 0.03


@given(coords, coords, headings, st.floats(min_value=1.000001 * THRESHOLD, max_value=1.0))
def test_a_significant_current_sets_the_final_leg(
    px: float, py: float, direction: float, speed: float
) -> None:
    """With |c| >= threshold the final leg heads along the current, wherever the start is."""
    current = (speed * math.cos(direction), speed * math.sin(direction))
    h = goal_approach_heading((10.0, 20.0), (px, py), current, THRESHOLD)
    assert abs(wrap_angle(h - direction)) < 1e-9


@given(coords, coords, st.floats(min_value=0.0, max_value=0.99 * THRESHOLD), headings)
def test_a_weak_current_keeps_the_straight_line(
    px: float, py: float, speed: float, direction: float
) -> None:
    """Below the threshold the final leg is the bearing from the transport's start to the goal."""
    goal = (10.0, 20.0)
    if math.dist(goal, (px, py)) < 1e-3:
        return
    current = (speed * math.cos(direction), speed * math.sin(direction))
    h = goal_approach_heading(goal, (px, py), current, THRESHOLD)
    assert h == pytest.approx(math.atan2(goal[1] - py, goal[0] - px), abs=1e-12)


def test_start_at_the_goal() -> None:
    """At the goal with a weak current: the current's direction, or east with none."""
    assert goal_approach_heading((1.0, 1.0), (1.0, 1.0), (0.0, 0.01), THRESHOLD) == pytest.approx(
        math.pi / 2
    )
    assert goal_approach_heading((1.0, 1.0), (1.0, 1.0), (0.0, 0.0), THRESHOLD) == 0.0
    with pytest.raises(ConfigError):
        goal_approach_heading((1.0, 1.0), (0.0, 0.0), (math.nan, 0.0), THRESHOLD)


@pytest.mark.parametrize("direction", [0.0, 1.0, -2.5, math.pi])
def test_the_default_heading_lets_the_current_carry_the_object_onto_the_goal(
    direction: float,
) -> None:
    """Released on the final leg short of the goal, a drifting object closes on the goal.

    The object trails the barycenter along the final leg; released there it
    drifts with the current. On the default heading it comes closer to the goal
    (and passes over it); on the opposite heading it drifts away.
    """
    goal = (0.0, 0.0)
    c = (0.05 * math.cos(direction), 0.05 * math.sin(direction))
    h = goal_approach_heading(goal, (-40.0, 13.0), c, THRESHOLD)

    def drift(heading: float) -> list[float]:
        short = 3.0  # the object stops this far short of the goal on the leg
        ox, oy = goal[0] - short * math.cos(heading), goal[1] - short * math.sin(heading)
        return [math.dist((ox + c[0] * t, oy + c[1] * t), goal) for t in range(0, 121, 10)]

    along = drift(h)
    assert min(along) < 0.1  # carried onto the goal
    assert along[1] < along[0]
    against = drift(h + math.pi)
    assert all(b > a for a, b in itertools.pairwise(against))


def test_object_approach_heading_points_on_to_the_goal() -> None:
    """At the object, the approach leg's heading is the bearing to the goal (fallback at it)."""
    assert object_approach_heading((0.0, 0.0), (10.0, 10.0), 0.0) == pytest.approx(math.pi / 4)
    assert object_approach_heading((5.0, 5.0), (5.0, 5.0), 4.0) == pytest.approx(wrap_angle(4.0))


def test_barycenter_goal_lies_past_the_goal_by_the_tow_depth() -> None:
    """The barycenter's path ends tow_depth beyond the goal along the final leg."""
    assert barycenter_goal((1.0, 2.0), math.pi / 2, 6.0) == pytest.approx((1.0, 8.0))
    assert barycenter_goal((1.0, 2.0), 0.3, 0.0) == pytest.approx((1.0, 2.0))
    with pytest.raises(ConfigError):
        barycenter_goal((0.0, 0.0), 0.0, -1.0)


@given(coords, coords, coords, coords)
def test_formation_pose_uses_the_orientation_task_convention(
    xp: float, yp: float, xs: float, ys: float
) -> None:
    """The pose's heading is the orientation task's sigma_o; its point the barycenter."""
    if math.hypot(xs - xp, ys - yp) < 1e-3:
        return
    q = (xp, yp, xs, ys)
    pose = formation_pose(q)
    assert abs(wrap_angle(pose.heading - OrientationTask(0.0).value(q)[0])) < 1e-12
    assert pose.point == pytest.approx((0.5 * (xp + xs), 0.5 * (yp + ys)))


def test_formation_faces_its_advancing_direction() -> None:
    """Port at (-5, 0), starboard at (5, 0): the formation faces north."""
    assert formation_pose((-5.0, 0.0, 5.0, 0.0)).heading == pytest.approx(math.pi / 2)
    with pytest.raises(StateError):
        formation_pose((0.0, 0.0, math.nan, 1.0))
