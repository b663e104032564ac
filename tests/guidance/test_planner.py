"""The planner: curvature bound, final leg, G1 continuity, clearance, no-path errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hqp_caging.errors import ConfigError, GuidanceError
from hqp_caging.guidance.config import GuidanceConfig
from hqp_caging.guidance.dubins import shortest_dubins
from hqp_caging.guidance.obstacles import Boundary, Circle, path_clearance
from hqp_caging.guidance.path import Path, Pose, Segment
from hqp_caging.guidance.planner import (
    START_RELIEF,
    PlannedPath,
    heading_candidates,
    plan,
    plan_best,
    plan_with,
)
from hqp_caging.interfaces.geometry import wrap_angle
from tests.guidance.strategies import coords, headings, poses

CFG = GuidanceConfig()
LAKE = Boundary(((-80.0, -40.0), (80.0, -40.0), (80.0, 160.0), (-80.0, 160.0)))


def _heading_rate_bound(path: Path, step: float = 0.05) -> float:
    """Largest |d heading / ds| [1/m] measured on the sampled path (not the segment tags)."""
    s = path.sample_s(step)
    h = np.unwrap([path.heading(float(v)) for v in s])
    ds = np.diff(s)
    keep = ds > 1e-6
    return float(np.max(np.abs(np.diff(h)[keep] / ds[keep]), initial=0.0))


def _assert_g1(path: Path) -> None:
    for a, b in zip(path.segments, path.segments[1:], strict=False):
        end = a.end
        assert math.hypot(end.x - b.start.x, end.y - b.start.y) < 1e-6
        assert abs(wrap_angle(end.heading - b.start.heading)) < 1e-6


def _assert_final_leg(path: Path, goal: tuple[float, float], heading: float, length: float) -> None:
    leg = path.segments[-1]
    assert leg.straight
    assert leg.length == pytest.approx(length, abs=1e-9)
    assert abs(wrap_angle(leg.start.heading - heading)) < 1e-9
    assert path.end.point == pytest.approx(goal, abs=1e-9)
    assert abs(wrap_angle(path.end.heading - heading)) < 1e-9


@given(
    poses(),
    coords,
    coords,
    headings,
    st.floats(min_value=1.0, max_value=30.0),
    st.floats(min_value=3.0, max_value=25.0),
)
def test_random_plans_respect_curvature_and_end_on_the_final_leg(
    start: Pose, gx: float, gy: float, heading: float, leg: float, radius: float
) -> None:
    """Curvature <= 1/R everywhere (tags and sampled heading rate), G1, final leg as asked."""
    planned = plan(start, (gx, gy), heading, leg, radius)
    path = planned.path
    assert path.max_curvature <= 1.0 / radius + 1e-12
    assert _heading_rate_bound(path) <= 1.0 / radius + 1e-6
    _assert_g1(path)
    _assert_final_leg(path, (gx, gy), heading, leg)
    assert path.start.point == pytest.approx(start.point)
    assert abs(wrap_angle(path.start.heading - start.heading)) < 1e-9
    # nothing in the way: the shortest Dubins path to the leg, then the leg
    leg_start = path.segments[-1].start
    direct = shortest_dubins(start, leg_start, radius).length
    assert path.length == pytest.approx(direct + leg, abs=1e-6)


OBSTACLE_SCENES = [
    ("one on the line", [Circle(0.0, 50.0, 5.0)]),
    ("two staggered", [Circle(-4.0, 40.0, 4.0), Circle(8.0, 75.0, 6.0)]),
    (
        "three",
        [Circle(0.0, 50.0, 5.0), Circle(25.0, 80.0, 6.0), Circle(-20.0, 100.0, 6.0)],
    ),
    ("big one off the line", [Circle(15.0, 60.0, 12.0)]),
]


@pytest.mark.parametrize(("name", "obstacles"), OBSTACLE_SCENES)
@pytest.mark.parametrize("boundary", [None, LAKE])
def test_paths_keep_clearance_from_obstacles_and_boundary(
    name: str, obstacles: list[Circle], boundary: Boundary | None
) -> None:
    """Sampled every 2 cm, the path keeps the clearance from every obstacle and the boundary."""
    planned = plan_with(
        CFG, Pose(0.0, 0.0, math.pi / 2), (0.0, 130.0), math.pi / 2, obstacles, boundary
    )
    path = planned.path
    report = path_clearance(path, obstacles, boundary, step=0.02)
    assert report.gap >= CFG.clearance_m - 1e-9, (name, report)
    assert path.max_curvature <= CFG.curvature_max + 1e-12
    _assert_g1(path)
    _assert_final_leg(path, (0.0, 130.0), math.pi / 2, CFG.final_leg_m)
    if boundary is not None:
        assert bool(np.all(boundary.contains(path.sample(0.5))))


def test_a_blocked_direct_path_goes_round_the_obstacle() -> None:
    """An obstacle on the straight line makes the path leave it (via-poses or another word).

    With a 15 m final leg: the path has 36 m past the obstacle's clearance to get back on line.
    """
    obstacle = Circle(0.0, 50.0, 5.0)
    cfg = GuidanceConfig(final_leg_m=15.0)
    planned = plan_with(cfg, Pose(0.0, 0.0, math.pi / 2), (0.0, 100.0), math.pi / 2, [obstacle])
    free = plan_with(cfg, Pose(0.0, 0.0, math.pi / 2), (0.0, 100.0), math.pi / 2)
    assert free.path.length == pytest.approx(100.0)
    assert planned.path.length > free.path.length
    assert path_clearance(planned.path, [obstacle], step=0.02).gap >= CFG.clearance_m - 1e-9


def test_non_convex_boundary_is_passed_round_its_corner() -> None:
    """An L-shaped lake: the path turns the inner corner and stays clear of the shore."""
    lake = Boundary(((-30.0, -30.0), (30.0, -30.0), (30.0, 60.0), (130.0, 60.0),
                     (130.0, 120.0), (-30.0, 120.0)))  # fmt: skip
    start = Pose(0.0, 0.0, math.pi / 2)
    goal = (110.0, 90.0)
    planned = plan_with(CFG, start, goal, 0.0, boundary=lake)
    assert path_clearance(planned.path, (), lake, step=0.02).gap >= CFG.clearance_m - 1e-9
    assert planned.path.max_curvature <= CFG.curvature_max + 1e-12


def test_keep_clear_before_leg_only_applies_before_the_leg() -> None:
    """The object to approach may lie on the final leg but not on the way to it."""
    obj = Circle(0.0, 60.0, 0.4)
    start = Pose(30.0, 20.0, 0.0)
    planned = plan_with(
        CFG, start, (0.0, 60.0), math.pi / 2, final_leg_m=12.0, keep_clear_before_leg=[obj]
    )
    path = planned.path
    before = Path(path.segments[:-1])
    assert path_clearance(before, [obj], step=0.02).gap >= CFG.clearance_m - 1e-9
    assert path.end.point == pytest.approx((0.0, 60.0))


@pytest.mark.parametrize(
    ("start", "goal", "obstacles", "boundary", "match"),
    [
        (Pose(0.0, 0.0, 0.0), (0.0, 100.0), [Circle(0.0, 100.0, 3.0)], None, "final leg"),
        (Pose(0.0, 0.0, 0.0), (0.0, 100.0), [Circle(1.0, 1.0, 3.0)], None, "start"),
        (Pose(0.0, 0.0, 0.0), (0.0, 100.0), [], LAKE, "final leg"),  # goal near the shore
        (Pose(0.0, 0.0, 0.0), (0.0, 100.0), [], Boundary(((-5, -5), (5, -5), (0, 5))), "start"),
    ],
)
def test_no_path_raises_guidance_error(
    start: Pose,
    goal: tuple[float, float],
    obstacles: list[Circle],
    boundary: Boundary | None,
    match: str,
) -> None:
    """A goal or a start inside the clearance raises GuidanceError naming what blocks it."""
    if boundary is LAKE:
        goal = (0.0, 155.0)
    with pytest.raises(GuidanceError, match=match) as info:
        plan_with(CFG, start, goal, math.pi / 2, obstacles, boundary)
    assert info.value.start == start.as_tuple()
    assert info.value.goal == pytest.approx(goal)


def test_boxed_in_start_raises_guidance_error() -> None:
    """A ring of obstacles round the start leaves no way out: GuidanceError."""
    ring = [Circle(40.0 * math.cos(a), 40.0 * math.sin(a), 12.0) for a in np.linspace(0, 6.0, 12)]
    with pytest.raises(GuidanceError, match="no clear path"):
        plan_with(CFG, Pose(0.0, 0.0, 0.0), (0.0, 120.0), math.pi / 2, ring)


def test_plan_best_falls_back_to_a_nearby_heading() -> None:
    """When the preferred final leg is blocked, the nearest clear heading is taken."""
    goal = (0.0, 100.0)
    blocker = Circle(0.0, 100.0 - 20.0, 1.0)  # on the preferred leg (heading north)
    planned = plan_best(CFG, Pose(0.0, 0.0, math.pi / 2), goal, math.pi / 2, [blocker])
    dev = abs(wrap_angle(planned.approach_heading - math.pi / 2))
    assert 0.0 < dev <= CFG.heading_max_deviation_rad + 1e-9
    assert path_clearance(planned.path, [blocker], step=0.02).gap >= CFG.clearance_m - 1e-9
    with pytest.raises(GuidanceError, match="every other approach heading"):
        plan_best(CFG, Pose(0.0, 0.0, math.pi / 2), goal, math.pi / 2, [Circle(0.0, 100.0, 2.0)])


def test_plan_best_trades_heading_for_length() -> None:
    """A preferred heading that needs a loop gives way to a nearby one with a far shorter path.

    The default scenario's approach: from the boats heading north to the object
    40 m ahead, on the bearing to the goal, the object kept clear before the leg.
    """
    start, obj = Pose(0.0, 0.0, math.pi / 2), (8.0, 40.0)
    h = math.atan2(75.0 - 40.0, 40.0 - 8.0)
    keep = [Circle(obj[0], obj[1], 0.4)]
    leg = CFG.approach_leg_m
    exact = plan_with(CFG, start, obj, h, final_leg_m=leg, keep_clear_before_leg=keep)
    best = plan_best(CFG, start, obj, h, final_leg_m=leg, keep_clear_before_leg=keep)
    dev = abs(wrap_angle(best.approach_heading - h))
    assert best.path.length + CFG.heading_cost_m_per_rad * dev < exact.path.length
    assert best.path.length < 0.5 * exact.path.length
    assert dev <= CFG.heading_max_deviation_rad + 1e-9
    assert path_clearance(Path(best.path.segments[:-1]), keep, step=0.02).gap >= CFG.clearance_m
    # where the preferred heading is cheap, it is kept
    free = plan_best(CFG, start, (0.0, 100.0), math.pi / 2)
    assert free.approach_heading == pytest.approx(math.pi / 2)
    # a prohibitive deviation cost keeps the preferred heading even with a loop
    strict = GuidanceConfig(heading_cost_m_per_rad=1e6)
    kept = plan_best(strict, start, obj, h, final_leg_m=leg, keep_clear_before_leg=keep)
    assert kept.approach_heading == pytest.approx(h)


def test_heading_candidates_nearest_first() -> None:
    """Candidates alternate either side of the preferred heading, without repeats."""
    c = heading_candidates(0.0, math.pi / 4, math.pi)
    assert c[0] == 0.0
    assert c[1:5] == pytest.approx([math.pi / 4, -math.pi / 4, math.pi / 2, -math.pi / 2])
    assert len(c) == 8  # pi and -pi are one heading
    assert heading_candidates(1.0, 0.5, 0.0) == [1.0]


def test_invalid_plan_arguments_raise_config_error() -> None:
    """Non-positive leg length or radius and a negative clearance are configuration errors."""
    start = Pose(0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match="final_leg_m"):
        plan(start, (10.0, 10.0), 0.0, 0.0, 5.0)
    with pytest.raises(ConfigError, match="turning_radius_m"):
        plan(start, (10.0, 10.0), 0.0, 5.0, -1.0)
    with pytest.raises(ConfigError, match="clearance_m"):
        plan(start, (10.0, 10.0), 0.0, 5.0, 5.0, clearance_m=-1.0)


@settings(max_examples=25)
@given(
    st.floats(min_value=-30.0, max_value=30.0),
    st.floats(min_value=30.0, max_value=60.0),
    st.floats(min_value=1.0, max_value=6.0),
    headings,
)
def test_random_obstacle_keeps_clearance(ox: float, oy: float, r: float, h0: float) -> None:
    """One random obstacle between start and goal: the path found keeps the clearance.

    The obstacle's inflated rim ends at least 40 m before the final leg, room
    enough for any S-bend round it at the default turning radius.
    """
    obstacle = Circle(ox, oy, r)
    planned = plan_with(CFG, Pose(0.0, 0.0, h0), (0.0, 130.0), math.pi / 2, [obstacle])
    assert path_clearance(planned.path, [obstacle], step=0.02).gap >= CFG.clearance_m - 1e-9
    assert planned.path.max_curvature <= CFG.curvature_max + 1e-12


def test_plan_best_gives_a_way_out_to_a_formation_headed_for_a_close_buoy() -> None:
    """A buoy 19 m dead ahead is too close to turn past at R = 20 m with 9 m clearance.

    plan_best then asks less of the start's first edge only: the path exists,
    curves away, keeps at least START_RELIEF x clearance on its first edge and
    the full clearance after it; at the full clearance alone there is no path.
    """
    buoy = Circle(0.0, 19.3, 2.5)
    start = Pose(0.0, 0.0, math.pi / 2)
    goal = (40.0, 80.0)
    found = 0
    for h in heading_candidates(0.0, CFG.heading_step_rad, math.pi):
        try:
            plan_with(CFG, start, goal, h, [buoy], LAKE)
            found += 1
        except GuidanceError:
            pass
    assert found == 0
    planned = plan_best(CFG, start, goal, 0.0, [buoy], LAKE, max_deviation_rad=math.pi)
    path = planned.path
    assert path.max_curvature <= 1.0 / CFG.turning_radius_m + 1e-12
    gap = path_clearance(path, [buoy], LAKE, step=0.02).gap
    assert gap >= min(START_RELIEF) * CFG.clearance_m - 1e-9
    assert gap < CFG.clearance_m
    # past the first edge (at the first via-pose, if any) the full clearance holds
    if planned.vias:
        s_via = path.project(planned.vias[0].point).s
        rest = Path([Segment(path.pose(s_via), 0.0, 0.0), *_segments_after(path, s_via)])
        assert path_clearance(rest, [buoy], LAKE, step=0.02).gap >= CFG.clearance_m - 1e-9
    # the final leg always keeps the full clearance
    assert path_clearance(Path([planned.final_leg]), [buoy], LAKE).gap >= CFG.clearance_m


def _segments_after(path: Path, s: float) -> list[Segment]:
    """The segments of ``path`` that start at or after arc length ``s`` [m]."""
    return [
        seg
        for k, seg in enumerate(path.segments)
        if path.segment_start(k) >= s - 1e-6 and seg.length > 0.0
    ]


def test_no_relief_without_obstacles() -> None:
    """Only the keep-clear circle: a start inside it still fails (no relief is tried)."""
    with pytest.raises(GuidanceError):
        plan_best(
            CFG,
            Pose(0.0, 0.0, math.pi / 2),
            (0.0, 3.0),
            math.pi / 2,
            final_leg_m=CFG.approach_leg_m,
            keep_clear_before_leg=[Circle(0.0, 3.0, 0.5)],
            max_deviation_rad=0.0,
        )


def _clear_planner_caches() -> None:
    from hqp_caging.guidance import planner

    planner._GRAPHS.clear()
    planner._STATIC.clear()
    planner._DIRECT.clear()


#: A row of buoys across the way, one gap off to the side: only a search finds a path.
FIELD = tuple(Circle(x, 45.0, 1.5) for x in (-60.0, -45.0, -30.0, -15.0, 0.0, 15.0, 45.0, 60.0))


def test_a_spent_search_budget_stops_the_request_and_the_next_one_goes_on() -> None:
    """With a small budget a plan fails with SearchBudgetError (bounded work per request);
    repeating it goes further each time (the graph's rows are kept) until it succeeds, with
    the same path as one unbounded search from empty caches."""
    from hqp_caging.errors import SearchBudgetError

    start, goal, heading = Pose(0.0, 0.0, math.pi / 2), (0.0, 100.0), math.pi / 2
    args = (start, goal, heading, 15.0, 12.0, FIELD, LAKE, 9.0)
    _clear_planner_caches()
    reasons: list[str] = []
    for _ in range(500):
        try:
            budgeted = plan(*args, search_budget=20_000.0)
            break
        except SearchBudgetError as exc:
            reasons.append(exc.reason)
    else:
        pytest.fail("the budgeted request never finished")
    spent = len(reasons)
    assert set(reasons) <= {"search budget of 20000 checks spent"}
    assert spent >= 2  # the search needs several requests' worth
    assert budgeted.vias  # a search's path, through via-poses
    _clear_planner_caches()
    free = plan(*args)
    assert budgeted.path.segments == free.path.segments
    _clear_planner_caches()


def test_plan_best_shares_one_budget_and_keeps_the_best_found() -> None:
    """plan_best stops when its one budget is spent and returns the cheapest plan so far:
    clear, never cheaper than the unbounded choice; with no plan at all, the budget error."""
    from hqp_caging.errors import SearchBudgetError

    start, goal = Pose(0.0, 0.0, math.pi / 2), (0.0, 100.0)
    small, free_cfg = GuidanceConfig(search_budget=1000.0), GuidanceConfig(search_budget=math.inf)

    def cost(p: PlannedPath) -> float:
        dev = abs(wrap_angle(p.approach_heading - math.pi / 2))
        return p.path.length + CFG.heading_cost_m_per_rad * dev

    _clear_planner_caches()
    quick = plan_best(small, start, goal, math.pi / 2, FIELD, LAKE)
    _clear_planner_caches()
    free = plan_best(free_cfg, start, goal, math.pi / 2, FIELD, LAKE)
    for p in (quick, free):
        assert path_clearance(p.path, FIELD, LAKE, step=0.05).gap >= CFG.clearance_m - 1e-6
    assert cost(quick) >= cost(free) - 1e-9
    # a start facing the row at its closed end: no heading's direct words are clear
    _clear_planner_caches()
    with pytest.raises(SearchBudgetError):
        plan_best(small, Pose(-55.0, 20.0, math.pi / 2), (-55.0, 100.0), math.pi / 2, FIELD, LAKE)
    _clear_planner_caches()
