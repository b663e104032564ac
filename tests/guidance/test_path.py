"""Paths of lines and arcs: geometry, G1 continuity, projection, sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hqp_caging.errors import StateError
from hqp_caging.guidance.path import Path, Pose, Segment, arc, line
from hqp_caging.interfaces.geometry import wrap_angle
from tests.guidance.strategies import chained_paths, coords


def quarter_then_line() -> Path:
    """East 10 m, a left quarter circle of radius 5 m, north 10 m."""
    return Path.chain(Pose(0.0, 0.0, 0.0), [(0.0, 10.0), (0.2, 0.5 * math.pi * 5.0), (0.0, 10.0)])


def test_point_heading_curvature_of_a_known_path() -> None:
    """Positions, tangents and curvature along line, arc and line are the closed-form ones."""
    p = quarter_then_line()
    assert p.length == pytest.approx(20.0 + 2.5 * math.pi)
    assert p.point(5.0) == pytest.approx((5.0, 0.0))
    s_mid = 10.0 + 1.25 * math.pi  # half-way round the arc
    c = (10.0, 5.0)
    assert p.point(s_mid) == pytest.approx(
        (c[0] + 5.0 * math.cos(-math.pi / 4), c[1] + 5.0 * math.sin(-math.pi / 4))
    )
    assert p.heading(s_mid) == pytest.approx(math.pi / 4)
    assert p.curvature(s_mid) == pytest.approx(0.2)
    assert p.curvature(2.0) == 0.0
    assert p.end.point == pytest.approx((15.0, 15.0))
    assert p.end.heading == pytest.approx(math.pi / 2)
    assert p.tangent(p.length) == pytest.approx((0.0, 1.0), abs=1e-12)
    # clamped outside [0, length]
    assert p.point(-3.0) == pytest.approx((0.0, 0.0))
    assert p.point(1e3) == pytest.approx((15.0, 15.0))


def test_arc_and_line_helpers() -> None:
    """arc() turns left for a positive sweep and right for a negative one."""
    left = arc(Pose(0.0, 0.0, 0.0), 4.0, math.pi)
    right = arc(Pose(0.0, 0.0, 0.0), 4.0, -math.pi)
    assert left.end.point == pytest.approx((0.0, 8.0), abs=1e-12)
    assert right.end.point == pytest.approx((0.0, -8.0), abs=1e-12)
    assert left.length == pytest.approx(4.0 * math.pi)
    assert line(Pose(1.0, 1.0, math.pi / 2), 3.0).end.point == pytest.approx((1.0, 4.0))
    with pytest.raises(StateError):
        arc(Pose(0.0, 0.0, 0.0), 0.0, 1.0)


def test_non_g1_junctions_are_refused() -> None:
    """A position gap or a heading jump between segments raises StateError; so does no segment."""
    a = line(Pose(0.0, 0.0, 0.0), 10.0)
    with pytest.raises(StateError, match="G1"):
        Path([a, line(Pose(10.0, 0.1, 0.0), 5.0)])
    with pytest.raises(StateError, match="G1"):
        Path([a, line(Pose(10.0, 0.0, 0.1), 5.0)])
    with pytest.raises(StateError):
        Path([])
    assert Path([a, line(Pose(10.0, 0.0, 2.0 * math.pi), 5.0)]).length == pytest.approx(15.0)


def test_non_finite_inputs_are_refused() -> None:
    """NaN poses, negative lengths and NaN query points raise StateError."""
    with pytest.raises(StateError):
        Pose(math.nan, 0.0, 0.0)
    with pytest.raises(StateError):
        Segment(Pose(0.0, 0.0, 0.0), 0.0, -1.0)
    with pytest.raises(StateError):
        quarter_then_line().project((math.nan, 0.0))


@given(chained_paths())
def test_chained_paths_are_g1_continuous(path: Path) -> None:
    """Each segment starts where the previous ends, with its heading."""
    for a, b in zip(path.segments, path.segments[1:], strict=False):
        end = a.end
        assert math.hypot(end.x - b.start.x, end.y - b.start.y) < 1e-9
        assert abs(wrap_angle(end.heading - b.start.heading)) < 1e-9


@given(chained_paths(), coords, coords)
def test_projection_is_the_closest_point(path: Path, x: float, y: float) -> None:
    """project() finds the nearest point of the path (checked against dense sampling)."""
    proj = path.project((x, y))
    pts = path.sample(0.01)
    brute = float(np.min(np.hypot(pts[:, 0] - x, pts[:, 1] - y)))
    assert proj.distance <= brute + 1e-9
    assert proj.distance >= brute - 0.005 - 1e-9
    assert math.dist(path.point(proj.s), proj.point) < 1e-9
    assert proj.distance == pytest.approx(math.dist(proj.point, (x, y)), abs=1e-9)
    # the offset splits into cross-track and along-track parts in the tangent frame
    assert math.hypot(proj.cross_track, proj.along_track) == pytest.approx(proj.distance, abs=1e-6)


@given(chained_paths(), st.floats(min_value=0.0, max_value=1.0), st.floats(-5.0, 5.0))
def test_cross_track_sign_is_positive_left(path: Path, frac: float, offset: float) -> None:
    """A point offset along the left normal has that signed cross-track error."""
    s = frac * path.length
    px, py = path.point(s)
    h = path.heading(s)
    kappa_max = path.max_curvature
    # keep the offset inside every turning circle so the projection stays at s
    offset = max(min(offset, 0.4 / max(kappa_max, 1e-9)), -0.4 / max(kappa_max, 1e-9))
    q = (px - offset * math.sin(h), py + offset * math.cos(h))
    proj = path.project(q)
    if abs(proj.s - s) < 1e-6:
        assert proj.cross_track == pytest.approx(offset, abs=1e-6)
    else:  # another stretch of the path is as close or closer
        assert proj.distance <= abs(offset) + 1e-9


def test_along_track_before_the_start_and_past_the_end() -> None:
    """Points beyond the ends project onto them with the along-track overshoot."""
    p = quarter_then_line()
    before = p.project((-4.0, 1.0))
    assert before.s == 0.0
    assert before.along_track == pytest.approx(-4.0)
    assert before.cross_track == pytest.approx(1.0)
    past = p.project((14.0, 22.0))
    assert past.s == pytest.approx(p.length)
    assert past.along_track == pytest.approx(7.0)
    assert past.cross_track == pytest.approx(1.0)  # x = 14 is left of a path heading north


def test_window_restricts_the_projection() -> None:
    """With a window, the closest point is searched in it only."""
    # a hairpin: north 30 m, left U-turn of radius 4 m, south 30 m (8 m apart)
    p = Path.chain(Pose(0.0, 0.0, math.pi / 2), [(0.0, 30.0), (0.25, 4.0 * math.pi), (0.0, 30.0)])
    q = (-5.0, 10.0)  # 5 m left of the first leg, 3 m right of the return leg
    assert p.project(q).s > 30.0
    windowed = p.project(q, 0.0, 20.0)
    assert windowed.s == pytest.approx(10.0)
    assert windowed.cross_track == pytest.approx(5.0)
    with pytest.raises(StateError):
        p.project(q, 50.0, 40.0)


@given(chained_paths(), st.floats(min_value=0.05, max_value=5.0))
def test_sampling_spacing_and_junctions(path: Path, step: float) -> None:
    """Samples are at most ``step`` apart along the path and include every junction."""
    s = path.sample_s(step)
    assert s[0] == 0.0
    assert s[-1] == pytest.approx(path.length)
    assert float(np.max(np.diff(s))) <= step + 1e-9
    for k in range(len(path.segments)):
        assert float(np.min(np.abs(s - path.segment_start(k)))) < 1e-9
    pts = path.sample(step)
    assert pts.shape[1] == 2
    assert pts[0] == pytest.approx(path.start.point)
    assert pts[-1] == pytest.approx(path.end.point)
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    assert float(np.max(gaps)) <= step + 1e-9
    # every junction once: no two consecutive points coincide
    assert float(np.min(gaps)) > 0.0
    for seg in path.segments:
        if seg.length > 0.0:
            ends = np.hypot(pts[:, 0] - seg.end.x, pts[:, 1] - seg.end.y)
            assert float(np.min(ends)) < 1e-9


def test_window_on_an_arc_of_several_laps_finds_the_right_lap() -> None:
    """On a circle flown three times, a window on the second lap projects onto the second lap."""
    r = 10.0
    lap = 2.0 * math.pi * r
    p = Path.chain(Pose(r, 0.0, math.pi / 2), [(1.0 / r, 3.0 * lap)])
    q = (0.0, 12.0)  # a quarter lap round, 2 m outside
    assert p.project(q).s == pytest.approx(0.25 * lap)
    second = p.project(q, lap, 2.0 * lap)
    assert second.s == pytest.approx(1.25 * lap)
    assert second.cross_track == pytest.approx(-2.0)  # outside a left turn is right
    clipped = p.project(q, 1.3 * lap, 1.5 * lap)  # the angle is behind the window: its start
    assert clipped.s == pytest.approx(1.3 * lap)


def _scan_projection(p: Path, q: tuple[float, float], lo: float, hi: float) -> tuple[float, int]:
    """(s, segment) of the closest point by testing every segment against the window."""
    best: tuple[float, float, int] | None = None
    start = 0.0
    for k, seg in enumerate(p.segments):
        a, b = start, start + seg.length
        start = b
        if b < lo or a > hi:
            continue
        u = seg.closest(q, lo - a, hi - a)
        dist = math.dist(seg.point(u), q)
        if best is None or dist < best[0] - 1e-12:
            best = (dist, a + u, k)
    assert best is not None
    return best[1], best[2]


def test_projection_searches_exactly_the_segments_in_its_window() -> None:
    """The window's segments found by bisection are those a scan of every segment keeps.

    A chain with zero-length segments and junctions on the window's ends: the
    projection's arc length and segment are the scan's, bit for bit.
    """
    rng = np.random.default_rng(7)
    pieces = [
        (0.0, 10.0),
        (0.1, 5.0),
        (0.0, 0.0),
        (-0.2, 7.0),
        (0.0, 12.0),
        (0.0, 0.0),
        (0.05, 9.0),
    ]
    p = Path.chain(Pose(1.0, -2.0, 0.3), pieces)
    starts = [p.segment_start(k) for k in range(len(p.segments))] + [p.length]
    for _ in range(400):
        q = (float(rng.uniform(-10.0, 40.0)), float(rng.uniform(-20.0, 30.0)))
        ends = list(rng.uniform(-5.0, p.length + 5.0, 2)) + starts
        lo_i, hi_i = rng.integers(0, len(ends), 2)
        lo, hi = sorted((float(ends[lo_i]), float(ends[hi_i])))
        if max(lo, 0.0) > min(hi, p.length):
            continue
        proj = p.project(q, lo, hi)
        s, k = _scan_projection(p, q, max(lo, 0.0), min(hi, p.length))
        assert (proj.s, proj.segment) == (s, k)


def _scan_locate(p: Path, s: float) -> tuple[int, float]:
    """(segment, local arc length) by a scan: the last segment whose start is <= s (clamped)."""
    s = min(max(s, 0.0), p.length)
    k = 0
    for i in range(len(p.segments)):
        if p.segment_start(i) <= s:
            k = i
    return k, s - p.segment_start(k)


def test_locate_is_the_last_segment_starting_at_or_before_s() -> None:
    """At junctions, over zero-length segments, outside the path and at NaN: a scan's answer."""
    pieces = [(0.0, 10.0), (0.0, 0.0), (0.0, 0.0), (0.1, 5.0), (0.0, 0.0), (-0.2, 7.0)]
    p = Path.chain(Pose(0.0, 0.0, 0.0), pieces)
    junctions = [p.segment_start(k) for k in range(len(p.segments))] + [p.length]
    rng = np.random.default_rng(3)
    for s in [*junctions, -1.0, p.length + 1.0, *rng.uniform(-2.0, p.length + 2.0, 200)]:
        assert p.locate(float(s)) == _scan_locate(p, float(s))
    k, u = p.locate(math.nan)
    assert k == 0 and math.isnan(u)
