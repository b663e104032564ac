"""The boundary polygon's checks: crossing edges, no area, too many vertices; short messages."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hqp_caging.errors import ConfigError
from hqp_caging.guidance.obstacles import MAX_BOUNDARY_VERTICES, Boundary, _first_crossing


def _reference_crossing(v: list[tuple[float, float]]) -> tuple[int, int] | None:
    """Every pair of non-adjacent edges in turn, the strict orientation test (the definition)."""

    def orient(p: tuple[float, float], q: tuple[float, float], r: tuple[float, float]) -> float:
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    n = len(v)
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue
            a, b, c, d = v[i], v[(i + 1) % n], v[j], v[(j + 1) % n]
            if orient(a, b, c) * orient(a, b, d) < 0.0 and orient(c, d, a) * orient(c, d, b) < 0.0:
                return i, j
    return None


points = st.tuples(
    st.integers(min_value=-20, max_value=20).map(float),
    st.integers(min_value=-20, max_value=20).map(float),
)


@settings(max_examples=300)
@given(st.lists(points, min_size=3, max_size=14))
def test_first_crossing_is_the_definitions_first_pair(v: list[tuple[float, float]]) -> None:
    """The vectorised test finds the same first crossing pair as the pairwise definition."""
    assert _first_crossing(tuple(v)) == _reference_crossing(v)


def test_bow_tie_is_refused_naming_its_two_edges_briefly() -> None:
    with pytest.raises(ConfigError, match="edges 0 and 2 cross") as info:
        Boundary(((0.0, 0.0), (10.0, 10.0), (10.0, 0.0), (0.0, 4.0)))
    assert info.value.field == "boundary.vertices"
    assert len(str(info.value)) < 200


def test_a_star_shaped_shore_of_many_vertices_is_accepted() -> None:
    n = MAX_BOUNDARY_VERTICES
    verts = tuple(
        (
            (100.0 + 5.0 * math.sin(9.0 * t)) * math.cos(t),
            (100.0 + 5.0 * math.sin(9.0 * t)) * math.sin(t),
        )
        for t in (2.0 * math.pi * k / n for k in range(n))
    )
    assert len(Boundary(verts).vertices) == n


def test_too_many_vertices_is_one_short_error() -> None:
    n = MAX_BOUNDARY_VERTICES + 1
    verts = tuple((math.cos(2 * math.pi * k / n), math.sin(2 * math.pi * k / n)) for k in range(n))
    with pytest.raises(ConfigError, match=f"at most {MAX_BOUNDARY_VERTICES}") as info:
        Boundary(verts)
    assert len(str(info.value)) < 200


def test_no_area_message_is_brief_for_a_long_polygon() -> None:
    flat = tuple((float(k), 0.0) for k in range(50))
    with pytest.raises(ConfigError, match="no area") as info:
        Boundary(flat)
    assert "50 vertices" in str(info.value)


SQUARE = ((0.0, 0.0), (40.0, 0.0), (40.0, 40.0), (0.0, 40.0))
#: An L-shaped shore: the square without its north-east quarter (a concave corner at (20, 20)).
ELL = ((0.0, 0.0), (40.0, 0.0), (40.0, 20.0), (20.0, 20.0), (20.0, 40.0), (0.0, 40.0))


def _depth(b: Boundary, p: tuple[float, float]) -> float:
    return float(b.gap(np.array([p]))[0])


@pytest.mark.parametrize("verts", [SQUARE, SQUARE[::-1], ELL, ELL[::-1]])
def test_pulled_inside_keeps_deep_points_and_moves_the_others_to_the_depth(
    verts: tuple[tuple[float, float], ...],
) -> None:
    b = Boundary(verts)
    assert b.pulled_inside((9.0, 10.0), 8.0) == (9.0, 10.0)  # deep enough: unchanged
    for p in [(39.0, 10.0), (45.0, 10.0), (10.0, -30.0), (40.0, 0.0), (30.0, 30.0), (23.0, 23.0)]:
        q = b.pulled_inside(p, 8.0)
        assert _depth(b, q) >= 8.0 - 1e-9, (p, q)
        # and no farther from where it was than the depth it lacked, plus the corner's detour
        assert math.dist(p, q) <= max(0.0, 8.0 - _depth(b, p)) * math.sqrt(2.0) + 1e-9, (p, q)


def test_a_passage_narrower_than_the_depth_gives_its_deepest_point_seen() -> None:
    b = Boundary(((0.0, 0.0), (100.0, 0.0), (100.0, 10.0), (0.0, 10.0)))  # 10 m wide
    q = b.pulled_inside((50.0, 12.0), 8.0)
    assert _depth(b, q) == pytest.approx(5.0)  # the centre line, 5 m from both shores


@pytest.mark.parametrize(
    ("verts", "where"),
    [
        (((0.0, 0.0), (40.0, 0.0), (40.0, 40.0), (0.0, 40.0), (0.0, 0.0)), "the first repeated"),
        (((0.0, 0.0), (40.0, 0.0), (40.0, 0.0), (40.0, 40.0), (0.0, 40.0)), "corners 1 and 2"),
    ],
)
def test_a_repeated_vertex_is_refused_at_load(
    verts: tuple[tuple[float, float], ...], where: str
) -> None:
    """A zero-length edge (a closed ring, a doubled corner) is refused where the boundary enters.

    The merger's boundary task refuses it too; before, the scenario loaded and
    every tick of the mission then failed on it.
    """
    with pytest.raises(ConfigError, match=f"repeats a vertex \\({where}") as info:
        Boundary(verts)
    assert info.value.field == "boundary.vertices"


@settings(max_examples=300)
@given(st.lists(points, min_size=3, max_size=8))
def test_every_boundary_the_loader_accepts_the_boundary_task_accepts(
    v: list[tuple[float, float]],
) -> None:
    """The scenario's boundary and the merger's boundary task agree on what is a polygon."""
    from hqp_caging.control.tasks.boundary import BoundaryTask

    try:
        shore = Boundary(tuple(v))
    except ConfigError:
        return
    assert BoundaryTask(shore.vertices).vertices == shore.vertices
