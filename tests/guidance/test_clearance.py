"""Exact clearance of lines and arcs, batched Dubins words and the planner's clearance test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hqp_caging.errors import GuidanceError
from hqp_caging.guidance.dubins import BATCH_WORDS, batch_segments, dubins_batch, dubins_paths
from hqp_caging.guidance.obstacles import (
    Boundary,
    Circle,
    clearance_of_points,
    connected,
    path_gap,
    path_segments,
    segment_gaps,
)
from hqp_caging.guidance.path import Path, Pose, Segment
from hqp_caging.guidance.planner import _Checker, plan
from tests.guidance.strategies import chained_paths, poses

#: A non-convex lake (a notch in its north shore).
LAKE = Boundary(((-30.0, -20.0), (40.0, -25.0), (35.0, 30.0), (0.0, 10.0), (-25.0, 35.0)))
circles = st.lists(
    st.builds(
        Circle,
        st.floats(min_value=-30.0, max_value=30.0),
        st.floats(min_value=-30.0, max_value=30.0),
        st.floats(min_value=0.5, max_value=6.0),
    ),
    min_size=1,
    max_size=3,
)


def _sampled_gap(path: Path, obstacles: list[Circle], boundary: Boundary, step: float) -> float:
    pts = path.sample(step)
    gap = min(float(np.min(c.gap(pts))) for c in obstacles)
    return min(gap, float(np.min(boundary.edge_distance(pts))))


@settings(max_examples=300, deadline=None)
@given(chained_paths(), circles)
def test_exact_gap_matches_dense_sampling(path: Path, obstacles: list[Circle]) -> None:
    """The closed-form gap is never above the sampled one and within half a sample step of it."""
    c = np.array([(o.x, o.y, o.radius) for o in obstacles])
    exact = float(np.min(segment_gaps(path_segments(path), c, LAKE)))
    step = 0.01
    sampled = _sampled_gap(path, obstacles, LAKE, step)
    assert exact <= sampled + 1e-9
    assert exact >= sampled - 0.5 * step - 1e-9


def test_exact_gap_of_a_crossing_is_zero_and_of_a_tangent_arc_is_exact() -> None:
    """A line across an edge has gap 0; an arc passing 3 m from an edge has gap 3 m."""
    box = Boundary(((0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)))
    across = Path([Segment(Pose(50.0, 50.0, 0.0), 0.0, 80.0)])
    assert path_gap(across, (), box) == pytest.approx(0.0, abs=1e-12)
    # a left half-circle of radius 20 centred at (50, 23): its lowest point 3 m above y = 0
    arc = Path([Segment(Pose(70.0, 23.0, -0.5 * math.pi), -1.0 / 20.0, math.pi * 20.0)])
    assert path_gap(arc, (), box) == pytest.approx(3.0, abs=1e-9)
    # the same arc round a buoy at its centre: the rim 20 - 2 m from every point
    assert path_gap(arc, (Circle(50.0, 23.0, 2.0),), box) == pytest.approx(3.0, abs=1e-9)
    ring = Path([Segment(Pose(70.0, 50.0, 0.5 * math.pi), 1.0 / 20.0, math.pi * 20.0)])
    assert path_gap(ring, (Circle(50.0, 50.0, 2.0),)) == pytest.approx(18.0, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(chained_paths(), circles, st.floats(min_value=-5.0, max_value=25.0))
def test_floor_gives_the_exact_gap_below_it_and_a_bound_above(
    path: Path, obstacles: list[Circle], floor: float
) -> None:
    """Below ``floor`` the answer is exact; above it a lower bound that is still >= floor."""
    c = np.array([(o.x, o.y, o.radius) for o in obstacles])
    segs = path_segments(path)
    exact = segment_gaps(segs, c, LAKE)
    bounded = segment_gaps(segs, c, LAKE, floor)
    for e, b in zip(exact, bounded, strict=True):
        assert b == e or floor <= b <= e + 1e-12


@settings(max_examples=200, deadline=None)
@given(poses(), poses(), st.floats(min_value=3.0, max_value=25.0))
def test_batched_dubins_words_are_the_single_ones(a: Pose, b: Pose, radius: float) -> None:
    """Same words and lengths as :func:`dubins_paths`, every piece chain ending on the end pose."""
    src = np.array([a.as_tuple()])
    dst = np.array([b.as_tuple()])
    lengths, kappa = dubins_batch(src, dst, radius)
    total = np.sum(lengths[0], axis=1)
    got = sorted(float(t) for t in total if np.isfinite(t))
    want = sorted(w.length for w in dubins_paths(a, b, radius))
    assert got == pytest.approx(want, abs=1e-9)
    rows = batch_segments(src, lengths, kappa)[0]
    for j, word in enumerate(BATCH_WORDS):
        if not np.isfinite(total[j]):
            continue
        last = rows[j, 2]
        end = Segment(Pose(last[0], last[1], last[2]), last[3], last[4]).end
        assert math.hypot(end.x - b.x, end.y - b.y) < 1e-6, word
        assert list(kappa[j]) == [{"L": 1.0, "R": -1.0, "S": 0.0}[c] / radius for c in word]


@settings(max_examples=200, deadline=None)
@given(chained_paths(), circles, st.floats(min_value=0.0, max_value=10.0))
def test_clearance_test_answers_as_the_sampled_test(
    path: Path, obstacles: list[Circle], clearance: float
) -> None:
    """The planner's test (exact gap, sampling only when undecided) equals the sampled rule."""
    step = 0.25
    checker = _Checker(obstacles, LAKE, clearance, step)
    rule = clearance_of_points(path.sample(step), obstacles, LAKE).gap >= clearance + 0.5 * step
    assert checker.clear_path(path) == rule
    pieces = path_segments(path)
    if len(pieces) == 3:  # the batched form of the same test on a three-piece word
        assert bool(checker.sampled_clear(pieces[None, :, :])[0]) == rule


def test_connected_refuses_a_channel_narrower_than_the_clearance_allows() -> None:
    """A room joined by a 6 m channel is cut off at 9 m clearance, joined at 2 m."""
    lake = Boundary(
        (
            (-40.0, -30.0),
            (80.0, -30.0),
            (80.0, 45.0),
            (23.0, 45.0),
            (23.0, 50.0),
            (40.0, 50.0),
            (40.0, 80.0),
            (0.0, 80.0),
            (0.0, 50.0),
            (17.0, 50.0),
            (17.0, 45.0),
            (-40.0, 45.0),
        )
    )
    assert not connected((0.0, 30.0), (20.0, 65.0), (), lake, 9.0)
    assert connected((0.0, 30.0), (20.0, 65.0), (), lake, 2.0)
    # a ring of buoys round the goal closes it off; with one buoy gone it is open
    ring = [Circle(20.0 * math.cos(a), 20.0 * math.sin(a), 6.0) for a in np.arange(8) * math.pi / 4]
    assert not connected((0.0, 0.0), (60.0, 0.0), ring, None, 3.0)
    assert connected((0.0, 0.0), (60.0, 0.0), ring[1:], None, 3.0)


@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.builds(
            Circle,
            st.floats(min_value=-30.0, max_value=60.0),
            st.floats(min_value=10.0, max_value=70.0),
            st.floats(min_value=1.0, max_value=8.0),
        ),
        min_size=1,
        max_size=5,
    )
)
def test_connected_holds_wherever_the_planner_finds_a_path(obstacles: list[Circle]) -> None:
    """connected() is a necessary condition: a planned clear path implies it."""
    lake = Boundary(((-60.0, -40.0), (90.0, -40.0), (90.0, 130.0), (-60.0, 130.0)))
    start, goal = Pose(0.0, 0.0, 0.5 * math.pi), (30.0, 90.0)
    try:
        plan(start, goal, 0.5 * math.pi, 20.0, 12.0, obstacles, lake, 9.0)
    except GuidanceError:
        return
    assert connected(start.point, goal, obstacles, lake, 9.0)
