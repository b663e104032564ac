"""Dubins paths: endpoints, curvature bound, closed-form lengths, optimality relations."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hqp_caging.errors import StateError
from hqp_caging.guidance.dubins import WORDS, dubins_paths, shortest_dubins
from hqp_caging.guidance.path import Pose
from hqp_caging.interfaces.geometry import wrap_angle
from tests.guidance.strategies import poses, radii


def _reverse(p: Pose) -> Pose:
    return Pose(p.x, p.y, wrap_angle(p.heading + math.pi))


def _mirror(p: Pose) -> Pose:
    return Pose(p.x, -p.y, -p.heading)


@given(poses(), poses(), radii)
def test_every_word_reaches_the_end_pose(a: Pose, b: Pose, r: float) -> None:
    """Each feasible word, flown from the start, ends at the end pose with its heading."""
    paths = dubins_paths(a, b, r)
    assert {p.word for p in paths} >= {"LSL", "RSR"}  # these always exist
    for p in paths:
        end = p.path().end
        assert math.hypot(end.x - b.x, end.y - b.y) < 1e-6, p.word
        assert abs(wrap_angle(end.heading - b.heading)) < 1e-6, p.word


@given(poses(), poses(), radii)
def test_curvature_never_exceeds_one_over_r(a: Pose, b: Pose, r: float) -> None:
    """Every piece is a straight line or an arc of exactly radius R; no piece is negative."""
    for p in dubins_paths(a, b, r):
        assert all(length >= 0.0 for length in p.lengths)
        assert p.path().max_curvature <= 1.0 / r + 1e-12
        for seg in p.segments():
            assert seg.straight or seg.radius == pytest.approx(r)
        for letter, length in zip(p.word, p.lengths, strict=True):
            if letter != "S":
                assert length <= 2.0 * math.pi * r + 1e-9  # no arc turns more than once


@given(poses(), poses(), radii)
def test_shortest_is_the_shortest_word_and_no_shorter_than_the_chord(
    a: Pose, b: Pose, r: float
) -> None:
    """The shortest path is no longer than any word and no shorter than the straight line."""
    best = shortest_dubins(a, b, r)
    assert all(best.length <= p.length + 1e-12 for p in dubins_paths(a, b, r))
    assert best.length >= math.dist(a.point, b.point) - 1e-9
    assert best.word in WORDS


@given(poses(), poses(), radii)
def test_mirror_and_reversal_symmetry(a: Pose, b: Pose, r: float) -> None:
    """Mirroring the plane keeps the length (L and R swap); flying it backwards keeps it too."""
    d = shortest_dubins(a, b, r).length
    assert shortest_dubins(_mirror(a), _mirror(b), r).length == pytest.approx(d, abs=1e-6)
    assert shortest_dubins(_reverse(b), _reverse(a), r).length == pytest.approx(d, abs=1e-6)


@given(poses(), poses(), poses(), radii)
def test_triangle_inequality(a: Pose, b: Pose, c: Pose, r: float) -> None:
    """Going through a third pose is never shorter (the shortest path is optimal over chains)."""
    direct = shortest_dubins(a, c, r).length
    via = shortest_dubins(a, b, r).length + shortest_dubins(b, c, r).length
    assert direct <= via + 1e-6


@given(poses(), poses(), radii, st.floats(min_value=0.2, max_value=5.0))
def test_scaling(a: Pose, b: Pose, r: float, k: float) -> None:
    """Scaling the plane and the radius by k scales the shortest length by k."""
    d = shortest_dubins(a, b, r).length
    sa = Pose(k * a.x, k * a.y, a.heading)
    sb = Pose(k * b.x, k * b.y, b.heading)
    assert shortest_dubins(sa, sb, k * r).length == pytest.approx(k * d, rel=1e-6, abs=1e-6)


R = 5.0


@pytest.mark.parametrize(
    ("end", "length", "word"),
    [
        (Pose(30.0, 0.0, 0.0), 30.0, None),  # straight ahead
        (Pose(R, R, math.pi / 2), 0.5 * math.pi * R, "L"),  # left quarter turn
        (Pose(R, -R, -math.pi / 2), 0.5 * math.pi * R, "R"),  # right quarter turn
        (Pose(0.0, 2 * R, math.pi), math.pi * R, "L"),  # left U-turn
        (Pose(0.0, -2 * R, math.pi), math.pi * R, "R"),  # right U-turn
        (Pose(0.0, 0.0, 0.0), 0.0, None),  # already there
        (Pose(0.0, 0.0, math.pi), 7.0 * math.pi * R / 3.0, None),  # turn round on the spot
        (Pose(20.0, 2 * R, 0.0), None, None),  # lateral offset 2R: an S-bend
    ],
)
def test_closed_form_lengths(end: Pose, length: float | None, word: str | None) -> None:
    """Cases with known shortest lengths (from (0, 0) heading east, R = 5 m)."""
    best = shortest_dubins(Pose(0.0, 0.0, 0.0), end, R)
    if length is None:
        # S-bend: the turning circles' centres are x apart on one line; the inner
        # tangent leaves at asin(2R / x) and is sqrt(x^2 - 4 R^2) long
        x = end.x
        expected = 2.0 * R * math.asin(2.0 * R / x) + math.sqrt(x * x - 4.0 * R * R)
        assert best.length == pytest.approx(expected, abs=1e-9)
        assert best.word == "LSR"
        return
    assert best.length == pytest.approx(length, abs=1e-9)
    if word is not None:
        assert set(best.word.replace("S", "")) <= {word} or best.length == pytest.approx(0.0)


def test_radius_must_be_positive() -> None:
    """A zero, negative or infinite radius raises StateError."""
    a, b = Pose(0.0, 0.0, 0.0), Pose(10.0, 0.0, 0.0)
    for r in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(StateError):
            dubins_paths(a, b, r)
