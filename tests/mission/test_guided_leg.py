"""Planned guidance's final leg: no short leg after a turn, the last turn, crab and aim-off."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest

from hqp_caging.errors import ConfigError
from hqp_caging.guidance import GuidanceConfig, Path, PlannedPath, Pose
from hqp_caging.mission.supervisor.guided import (
    MAX_AIM_OFF_M,
    crab_angle,
    last_turn,
    plan_transport,
    preferred_leg_heading,
)
from hqp_caging.mission.supervisor.setup import GuidanceSetup

NORTH = math.pi / 2


def _setup(current: tuple[float, float] = (0.0, 0.0), **changes: Any) -> GuidanceSetup:
    # the other leg rules are tested on legs that follow the current (upstream rule off)
    changes.setdefault("final_leg_upstream_mps", None)
    config = dataclasses.replace(GuidanceConfig(), **changes)
    return GuidanceSetup(mode="planned", config=config, current=current)


def _planned(pieces: list[tuple[float, float]]) -> PlannedPath:
    path = Path.chain(Pose(0.0, 0.0, 0.0), pieces)
    return PlannedPath(path, path.heading(path.length))


def test_last_turn_counts_the_arcs_just_before_the_final_leg() -> None:
    """A quarter turn then the leg: pi/2; an earlier turn behind a straight piece does not count."""
    r = 20.0
    quarter = r * math.pi / 2
    assert last_turn(_planned([(1.0 / r, quarter), (0.0, 30.0)])) == pytest.approx(math.pi / 2)
    # an S: right half turn, straight, left quarter turn, leg -> only the last quarter
    s_bend = _planned([(-1.0 / r, 2 * quarter), (0.0, 10.0), (1.0 / r, quarter), (0.0, 15.0)])
    assert last_turn(s_bend) == pytest.approx(math.pi / 2)
    # two arcs in a row (a CCC word's end) add up, whatever their sense
    ccc = _planned([(1.0 / r, quarter), (-1.0 / r, quarter / 2), (0.0, 7.5)])
    assert last_turn(ccc) == pytest.approx(3 * math.pi / 4)
    assert last_turn(_planned([(0.0, 40.0), (0.0, 15.0)])) == 0.0
    assert last_turn(_planned([(0.0, 15.0)])) == 0.0


def test_no_short_final_leg_after_a_large_turn() -> None:
    """Goal 40 m east, 15 m north of a formation facing north, a current flowing south.

    Allowed anywhere, the shortest plan turns through more than 45 degrees onto
    a quarter leg; with the rule the leg is full (or the turn before it small).
    """
    start, obj, goal = Pose(0.0, 0.0, NORTH), (0.0, -5.0), (40.0, 15.0)
    anywhere = _setup((0.0, -0.1), short_leg_max_turn_rad=None)
    free = plan_transport(anywhere, start, obj, goal, 5.0)
    assert free.final_leg.length < anywhere.config.final_leg_m
    assert last_turn(free) > math.pi / 4
    limit = math.pi / 4
    ruled = plan_transport(_setup((0.0, -0.1), short_leg_max_turn_rad=limit), start, obj, goal, 5.0)
    leg_m = ruled.final_leg.length
    assert leg_m == pytest.approx(anywhere.config.final_leg_m) or last_turn(ruled) <= limit
    assert ruled.path.length > free.path.length  # the settling leg costs path


def test_a_short_leg_straight_ahead_is_still_taken() -> None:
    """A goal 20 m dead ahead: the short leg needs no turn, so the rule keeps it."""
    g = _setup(short_leg_max_turn_rad=math.pi / 4)
    near = plan_transport(g, Pose(0.0, 0.0, NORTH), (0.0, -5.0), (0.0, 20.0), 5.0)
    assert near.final_leg.length < g.config.final_leg_m
    assert last_turn(near) <= math.pi / 4
    assert near.path.length < 30.0


@pytest.mark.parametrize("value", [-0.1, math.nan, math.inf])
def test_short_leg_max_turn_must_be_nonnegative(value: float) -> None:
    with pytest.raises(ConfigError, match="short_leg_max_turn_rad"):
        GuidanceConfig(short_leg_max_turn_rad=value)


def test_crab_angle_faces_into_the_objects_flow() -> None:
    """The flow of an object towed north at 0.3 m/s with a drift of 0.3 m/s east: 45 deg left."""
    assert crab_angle(NORTH, 0.3, (0.3, 0.0), 1.0) == pytest.approx(math.pi / 4)
    # a drift to the west turns the formation right, into it
    assert crab_angle(NORTH, 0.3, (-0.3, 0.0), 1.0) == pytest.approx(-math.pi / 4)
    # a drift along the leg only: no crab
    assert crab_angle(NORTH, 0.3, (0.0, 0.1), 1.0) == pytest.approx(0.0)
    # a following drift adds to the lateral share: 0.1 m/s of flow forward, 0.1 across
    assert crab_angle(NORTH, 0.3, (0.1, 0.2), 1.0) == pytest.approx(math.pi / 4)


def test_crab_angle_is_clamped_and_off_at_zero() -> None:
    assert crab_angle(0.0, 0.2, (0.0, -0.5), 0.4) == pytest.approx(0.4)
    assert crab_angle(0.0, 0.2, (0.0, 0.5), 0.4) == pytest.approx(-0.4)
    # the drift outruns the formation along the leg: the clamp on the lateral side
    assert crab_angle(0.0, 0.1, (0.3, -0.1), 0.4) == pytest.approx(0.4)
    assert crab_angle(0.0, 0.1, (0.3, 0.0), 0.4) == 0.0
    assert crab_angle(0.0, 0.2, (0.0, -0.5), 0.0) == 0.0


def test_crab_max_must_stay_below_a_right_angle() -> None:
    with pytest.raises(ConfigError, match="final_leg_crab_max_rad"):
        GuidanceConfig(final_leg_crab_max_rad=math.pi / 2)
    with pytest.raises(ConfigError, match="final_leg_crab_max_rad"):
        GuidanceConfig(final_leg_crab_max_rad=-0.1)


def _leg_offset(pp: PlannedPath, goal: tuple[float, float]) -> float:
    """The final leg's line offset from ``goal`` to the left of the leg [m]."""
    start = pp.final_leg.start
    h = pp.approach_heading
    return (start.x - goal[0]) * -math.sin(h) + (start.y - goal[1]) * math.cos(h)


def test_the_final_leg_is_aimed_off_up_drift() -> None:
    """A goal 60 m north with a drift of 0.1 m/s east: the leg is laid 2 m west over 20 s.

    The leg keeps its heading and length; without a drift across it, or with
    ``drift_aim_s`` = 0, it runs through the goal; the offset is capped.
    """
    start, obj, goal = Pose(0.0, 0.0, NORTH), (0.0, -5.0), (0.0, 60.0)
    plain = plan_transport(_setup(), start, obj, goal, 5.0)
    assert _leg_offset(plain, goal) == pytest.approx(0.0, abs=1e-9)
    east = dataclasses.replace(_setup(drift_aim_s=20.0), drift=(0.1, 0.0))
    aimed = plan_transport(east, start, obj, goal, 5.0)
    assert aimed.approach_heading == pytest.approx(plain.approach_heading)
    assert aimed.final_leg.length == pytest.approx(plain.final_leg.length)
    assert _leg_offset(aimed, goal) == pytest.approx(2.0, abs=1e-6)  # west: left of north
    along = dataclasses.replace(_setup(drift_aim_s=20.0), drift=(0.0, 0.2))
    assert _leg_offset(plan_transport(along, start, obj, goal, 5.0), goal) == pytest.approx(
        0.0, abs=1e-9
    )
    strong = dataclasses.replace(_setup(drift_aim_s=100.0), drift=(-0.3, 0.0))
    capped = plan_transport(strong, start, obj, goal, 5.0)
    assert _leg_offset(capped, goal) == pytest.approx(-MAX_AIM_OFF_M, abs=1e-6)
    # no drift given: the current's
    current = plan_transport(_setup((0.1, 0.0), drift_aim_s=20.0), start, obj, goal, 5.0)
    h = current.approach_heading
    expected = -(0.1 * -math.sin(h)) * 20.0  # the current's share across the leg
    assert expected > 1.0
    assert _leg_offset(current, goal) == pytest.approx(expected, abs=1e-6)


def test_in_a_strong_current_the_final_leg_prefers_to_head_into_it() -> None:
    """Current 0.15 m/s flowing east: with ``final_leg_upstream_mps`` = 0.1 the preferred
    heading is west (into it); off, or in a current below the threshold, east (with it)."""
    obj, goal = (-5.0, 0.0), (80.0, 0.0)
    strong = (0.15, 0.0)
    up = preferred_leg_heading(_setup(strong, final_leg_upstream_mps=0.1), obj, goal)
    assert abs(math.remainder(up - math.pi, 2 * math.pi)) < 1e-9
    assert preferred_leg_heading(_setup(strong), obj, goal) == pytest.approx(0.0)
    weak = _setup((0.08, 0.0), final_leg_upstream_mps=0.1)
    assert preferred_leg_heading(weak, obj, goal) == pytest.approx(0.0)
    # below the (lower) threshold of following the current at all: the bearing obj -> goal
    still = _setup((0.0, 0.02), final_leg_upstream_mps=0.0)
    assert preferred_leg_heading(still, (0.0, 0.0), (0.0, 50.0)) == pytest.approx(NORTH)


def test_an_upstream_goal_ahead_is_reached_on_a_leg_into_the_current() -> None:
    """Goal 70 m west of a formation facing west, current 0.15 m/s east: with the rule the
    leg runs straight on into the current; without it the planner turns the leg towards
    the current's heading (east), a longer path."""
    start, obj, goal = Pose(0.0, 0.0, math.pi), (5.0, 0.0), (-70.0, 0.0)
    strong = (0.15, 0.0)
    up = plan_transport(_setup(strong, final_leg_upstream_mps=0.1), start, obj, goal, 5.0)
    off = plan_transport(_setup(strong), start, obj, goal, 5.0)
    into = abs(math.remainder(up.approach_heading - math.pi, 2 * math.pi))
    assert into < 1e-6
    assert abs(math.remainder(off.approach_heading - math.pi, 2 * math.pi)) > into
    assert up.final_leg.length == pytest.approx(GuidanceConfig().final_leg_m)
    assert up.path.length <= off.path.length


def test_with_final_leg_upstream_drift_the_leg_heads_into_the_objects_free_drift() -> None:
    """A weak current east (0.05 m/s) and a wind pushing the object north (free drift
    (0.05, 0.25) m/s): judged on the current the rule does not fire (the leg follows it,
    east); judged on the drift the preferred heading is into the drift; a drift below the
    threshold (wind against the current) leaves the current's heading."""
    obj, goal = (0.0, 0.0), (60.0, 0.0)
    current, drift = (0.05, 0.0), (0.05, 0.25)

    def setup(on: bool, d: tuple[float, float]) -> GuidanceSetup:
        config = dataclasses.replace(
            GuidanceConfig(), final_leg_upstream_mps=0.1, final_leg_upstream_drift=on
        )
        return GuidanceSetup(mode="planned", config=config, current=current, drift=d)

    assert preferred_leg_heading(setup(False, drift), obj, goal) == pytest.approx(0.0)
    into = preferred_leg_heading(setup(True, drift), obj, goal)
    assert into == pytest.approx(math.atan2(-0.25, -0.05))
    calm = preferred_leg_heading(setup(True, (0.02, 0.01)), obj, goal)
    assert calm == pytest.approx(0.0)


@pytest.mark.parametrize("value", [-0.1, math.nan])
def test_final_leg_upstream_must_be_nonnegative(value: float) -> None:
    with pytest.raises(ConfigError, match="final_leg_upstream_mps"):
        GuidanceConfig(final_leg_upstream_mps=value)
