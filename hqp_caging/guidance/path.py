"""Planar paths made of straight lines and circular arcs (G1-continuous).

A :class:`Path` is a chain of :class:`Segment` s, each a start pose, a
constant curvature (0 for a straight line, +1/R for a left turn, -1/R for a
right turn) and a length. Consecutive segments join with the same position
and the same heading (G1 continuity; the curvature may jump). The path is
parametrised by its arc length s in [0, length] [m].

Conventions: local frame x east, y north [m]; headings counter-clockwise from
east [rad] (ENU); curvature positive to the left [1/m]. The signed cross-track
error of a point is its offset along the path's left normal at the closest
point: positive when the point lies to the left of the path.
"""

from __future__ import annotations

import bisect
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hqp_caging._types import FloatArray, fast_init
from hqp_caging.errors import StateError
from hqp_caging.interfaces.geometry import wrap_angle

__all__ = ["Path", "Pose", "Projection", "Segment", "arc", "line"]

#: Below this curvature [1/m] a segment is straight.
STRAIGHT_EPS = 1e-12
#: Junction tolerances of G1 continuity: position [m] and heading [rad].
G1_POSITION_TOL = 1e-6
G1_HEADING_TOL = 1e-6


def _finite(field: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise StateError(field, value, "must be finite")
    return v


@fast_init
@dataclass(frozen=True)
class Pose:
    """A planar pose.

    Attributes:
        x: east [m].
        y: north [m].
        heading: direction of travel [rad], ENU, counter-clockwise from east.
    """

    x: float
    y: float
    heading: float

    def __post_init__(self) -> None:
        x, y, h = self.x, self.y, self.heading
        if (
            type(x) is float
            and type(y) is float
            and type(h) is float
            and math.isfinite(x)
            and math.isfinite(y)
            and math.isfinite(h)
        ):
            return  # plain finite floats (every pose the planner builds): nothing to report
        _finite("pose.x", self.x)
        _finite("pose.y", self.y)
        _finite("pose.heading", self.heading)

    @property
    def point(self) -> tuple[float, float]:
        """(x, y) [m]."""
        return (self.x, self.y)

    def as_tuple(self) -> tuple[float, float, float]:
        """(x [m], y [m], heading [rad])."""
        return (self.x, self.y, self.heading)


@fast_init
@dataclass(frozen=True)
class Projection:
    """Closest point of a path to a query point.

    Attributes:
        s: arc length of the closest point [m], in [0, path length].
        point: the closest point (x, y) [m].
        heading: path tangent angle at ``s`` [rad].
        curvature: path curvature at ``s`` [1/m].
        cross_track: signed offset of the query point along the left normal at
            ``s`` [m] (positive to the left of the path).
        along_track: offset of the query point along the tangent at ``s`` [m]:
            zero inside the path, negative before its start, positive past its end.
        distance: Euclidean distance from the query point to ``point`` [m].
        segment: index of the segment holding ``s``.
    """

    s: float
    point: tuple[float, float]
    heading: float
    curvature: float
    cross_track: float
    along_track: float
    distance: float
    segment: int


@fast_init
@dataclass(frozen=True)
class Segment:
    """A straight line or a circular arc of constant curvature.

    Attributes:
        start: pose at the segment's start.
        curvature: kappa [1/m]: 0 straight, > 0 left turn, < 0 right turn.
        length: arc length [m], >= 0.
    """

    start: Pose
    curvature: float
    length: float

    def __post_init__(self) -> None:
        if not (type(self.curvature) is float and math.isfinite(self.curvature)):
            _finite("segment.curvature", self.curvature)
        if not (math.isfinite(self.length) and self.length >= 0.0):
            raise StateError("segment.length", self.length, "must be finite and >= 0")

    @property
    def straight(self) -> bool:
        """True for a straight line."""
        return abs(self.curvature) < STRAIGHT_EPS

    @property
    def radius(self) -> float:
        """Turning radius 1/|kappa| [m] (inf for a straight line)."""
        return math.inf if self.straight else 1.0 / abs(self.curvature)

    @property
    def center(self) -> tuple[float, float]:
        """Centre of the arc's circle [m] (the start point for a straight line)."""
        if self.straight:
            return self.start.point
        h = self.start.heading
        k = 1.0 / self.curvature
        return (self.start.x - k * math.sin(h), self.start.y + k * math.cos(h))

    def heading(self, s: float) -> float:
        """Tangent angle at local arc length ``s`` [m] (not wrapped) [rad]."""
        return self.start.heading + self.curvature * s

    @functools.cached_property
    def _trig(self) -> tuple[bool, float, float]:
        """(straight, cos, sin of the start heading), computed once (the same floats)."""
        h0 = self.start.heading
        return self.straight, math.cos(h0), math.sin(h0)

    @functools.cached_property
    def _circle(self) -> tuple[float, float, float, float, float]:
        """An arc's centre, radius, start angle seen from the centre and lap length [m, rad]."""
        cx, cy = self.center
        rho = 1.0 / abs(self.curvature)
        a0 = math.atan2(self.start.y - cy, self.start.x - cx)
        return cx, cy, rho, a0, 2.0 * math.pi * rho

    def point(self, s: float) -> tuple[float, float]:
        """Position at local arc length ``s`` [m] (``s`` may lie outside [0, length])."""
        straight, c0, s0 = self._trig
        if straight:
            return (self.start.x + s * c0, self.start.y + s * s0)
        k = self.curvature
        h = self.start.heading + k * s
        return (
            self.start.x + (math.sin(h) - s0) / k,
            self.start.y - (math.cos(h) - c0) / k,
        )

    def points(self, s: FloatArray) -> FloatArray:
        """Positions at local arc lengths ``s`` [m], shape (n, 2)."""
        h0 = self.start.heading
        if self.straight:
            return np.column_stack(
                (self.start.x + s * math.cos(h0), self.start.y + s * math.sin(h0))
            )
        k = self.curvature
        h = h0 + k * s
        return np.column_stack(
            (
                self.start.x + (np.sin(h) - math.sin(h0)) / k,
                self.start.y - (np.cos(h) - math.cos(h0)) / k,
            )
        )

    @functools.cached_property
    def end(self) -> Pose:
        """Pose at the segment's end (heading wrapped to (-pi, pi]), computed once."""
        x, y = self.point(self.length)
        return Pose(x, y, wrap_angle(self.heading(self.length)))

    def closest(self, q: tuple[float, float], lo: float = 0.0, hi: float = math.inf) -> float:
        """Local arc length [m] in ``[lo, hi]`` (within [0, length]) of the point closest to ``q``.

        Exact: a line's closest point is the clamped projection; on an arc the
        distance to ``q`` is smallest at the angle of ``q`` seen from the
        centre (on any lap of an arc turning more than once) and grows away
        from it, so the closest point is that angle's first lap in the
        window, or else an end of the window. Ties go to the smaller arc length.
        """
        lo = max(lo, 0.0)
        hi = min(hi, self.length)
        qx, qy = q
        straight, c0, s0 = self._trig
        if straight:
            along = (qx - self.start.x) * c0 + (qy - self.start.y) * s0
            return min(max(along, lo), hi)
        cx, cy, rho, a0, lap = self._circle
        cands = [lo, hi]
        if math.hypot(qx - cx, qy - cy) > 1e-12:
            sign = 1.0 if self.curvature > 0.0 else -1.0
            aq = math.atan2(qy - cy, qx - cx)
            s_circle = ((sign * (aq - a0)) % (2.0 * math.pi)) * rho
            if s_circle < lo:
                s_circle += math.ceil((lo - s_circle) / lap) * lap
            if s_circle <= hi:
                cands.insert(0, s_circle)
        best = cands[0]
        best_d = math.dist(self.point(best), q)
        for c in cands[1:]:
            d = math.dist(self.point(c), q)
            if d < best_d - 1e-12:
                best, best_d = c, d
        return best


def line(start: Pose, length: float) -> Segment:
    """A straight segment of ``length`` [m] from ``start``."""
    return Segment(start, 0.0, length)


def arc(start: Pose, radius: float, sweep: float) -> Segment:
    """A circular arc from ``start``.

    Args:
        start: start pose.
        radius: turning radius [m], > 0.
        sweep: turned angle [rad]: > 0 turns left (counter-clockwise), < 0 right.
    """
    if not (math.isfinite(radius) and radius > 0.0):
        raise StateError("arc.radius", radius, "must be finite and > 0")
    _finite("arc.sweep", sweep)
    return Segment(start, math.copysign(1.0 / radius, sweep), abs(sweep) * radius)


class Path:
    """A G1-continuous chain of straight and circular segments.

    Args:
        segments: the segments in order; zero-length ones are kept (they carry
            no length). At each junction the next segment must start at the
            previous one's end position (within 1e-6 m) with its heading
            (within 1e-6 rad).

    Raises:
        StateError: no segment, or a junction that is not G1-continuous.
    """

    def __init__(self, segments: Sequence[Segment]) -> None:
        segs = tuple(segments)
        if not segs:
            raise StateError("path.segments", segments, "a path needs at least one segment")
        for k in range(1, len(segs)):
            a, b = segs[k - 1].end, segs[k].start
            gap = math.hypot(a.x - b.x, a.y - b.y)
            turn = abs(wrap_angle(a.heading - b.heading))
            if gap > G1_POSITION_TOL or turn > G1_HEADING_TOL:
                raise StateError(
                    f"path.segments[{k}]",
                    (gap, turn),
                    "not G1-continuous with the previous segment (position gap [m], "
                    "heading jump [rad])",
                )
        self.segments: tuple[Segment, ...] = segs
        starts = [0.0]
        for seg in segs:
            starts.append(starts[-1] + seg.length)
        self._starts = starts
        self.length: float = starts[-1]

    @classmethod
    def chain(cls, start: Pose, pieces: Sequence[tuple[float, float]]) -> Path:
        """Build a path from ``start`` by chaining (curvature [1/m], length [m]) pieces."""
        segs: list[Segment] = []
        pose = start
        for kappa, length in pieces:
            seg = Segment(pose, kappa, length)
            segs.append(seg)
            pose = seg.end
        return cls(segs)

    def __repr__(self) -> str:
        parts = ", ".join(
            f"{'S' if s.straight else ('L' if s.curvature > 0 else 'R')}{s.length:.2f}"
            for s in self.segments
        )
        return f"Path({parts}; length={self.length:.2f} m)"

    # ------------------------------------------------------------ look-up
    @property
    def start(self) -> Pose:
        """Pose at s = 0."""
        return self.segments[0].start

    @property
    def end(self) -> Pose:
        """Pose at s = length."""
        return self.segments[-1].end

    def locate(self, s: float) -> tuple[int, float]:
        """(segment index, local arc length [m]) of the path's arc length ``s`` (clamped)."""
        s = min(max(s, 0.0), self.length)
        starts = self._starts
        if not s >= 0.0:  # NaN: the first segment
            return 0, s - starts[0]
        # the last segment whose start <= s (the starts do not decrease): at a
        # junction (and over zero-length segments) the later segment holds s
        lo = bisect.bisect_right(starts, s, 0, len(self.segments)) - 1
        return lo, s - starts[lo]

    def segment_start(self, index: int) -> float:
        """Arc length [m] at which segment ``index`` starts."""
        return self._starts[index]

    def point(self, s: float) -> tuple[float, float]:
        """Position at arc length ``s`` [m] (clamped to [0, length])."""
        k, u = self.locate(s)
        return self.segments[k].point(u)

    @functools.cached_property
    def packed(self) -> FloatArray:
        """The path as one float array, for the compiled line-of-sight reference.

        ``[n, length, starts (n + 1), then 13 floats per segment]``: start x, y
        [m], heading [rad], curvature [1/m], length [m], straight (1.0 / 0.0),
        the start heading's cosine and sine (:attr:`Segment._trig`'s floats),
        and an arc's centre x, y [m], radius [m], start angle [rad] and lap
        length [m] (:attr:`Segment._circle`'s floats; zeros for a line).
        Computed once (see :mod:`hqp_caging.guidance._los_kernel`).
        """
        values: list[float] = [float(len(self.segments)), self.length, *self._starts]
        for seg in self.segments:
            straight, c0, s0 = seg._trig
            circle = (0.0,) * 5 if straight else seg._circle
            start = seg.start
            values += (start.x, start.y, start.heading, seg.curvature, seg.length)
            values += (1.0 if straight else 0.0, c0, s0, *circle)
        return np.array(values, dtype=np.float64)

    @functools.cached_property
    def end_point(self) -> tuple[float, float]:
        """``point(length)``, computed once [m]."""
        return self.point(self.length)

    def heading(self, s: float) -> float:
        """Tangent angle at arc length ``s`` [m], wrapped to (-pi, pi] [rad]."""
        k, u = self.locate(s)
        return wrap_angle(self.segments[k].heading(u))

    def tangent(self, s: float) -> tuple[float, float]:
        """Unit tangent at arc length ``s`` [m]."""
        h = self.heading(s)
        return (math.cos(h), math.sin(h))

    def curvature(self, s: float) -> float:
        """Curvature at arc length ``s`` [m] [1/m] (the later segment's at a junction)."""
        k, _ = self.locate(s)
        return self.segments[k].curvature

    def pose(self, s: float) -> Pose:
        """Pose at arc length ``s`` [m]."""
        x, y = self.point(s)
        return Pose(x, y, self.heading(s))

    @property
    def max_curvature(self) -> float:
        """Largest |curvature| over the segments of non-zero length [1/m]."""
        return max((abs(seg.curvature) for seg in self.segments if seg.length > 0.0), default=0.0)

    # --------------------------------------------------------- projection
    def project(
        self,
        q: tuple[float, float],
        s_min: float = -math.inf,
        s_max: float = math.inf,
    ) -> Projection:
        """Closest point of the path (restricted to ``[s_min, s_max]``) to ``q`` [m].

        Exact for lines and arcs: each segment's closest point is found in
        closed form and the nearest of them is kept (the earliest on a tie).
        The window lets a follower keep to the stretch it is on where the path
        passes near itself.

        Raises:
            StateError: ``q`` is not finite or the window is empty.
        """
        s, px, py, h, kappa, cross, along, dist, k = self.project_parts(q, s_min, s_max)
        return Projection(
            s=s,
            point=(px, py),
            heading=wrap_angle(h),
            curvature=kappa,
            cross_track=cross,
            along_track=along,
            distance=dist,
            segment=k,
        )

    def project_parts(
        self,
        q: tuple[float, float],
        s_min: float = -math.inf,
        s_max: float = math.inf,
    ) -> tuple[float, float, float, float, float, float, float, float, int]:
        """:meth:`project`'s numbers without the record (the per-tick follower's path).

        Returns (s, x, y, heading, curvature, cross_track, along_track,
        distance, segment) [m, m, m, rad, 1/m, m, m, m, -], the heading not
        wrapped (:meth:`project` wraps it).

        Raises:
            StateError: ``q`` is not finite or the window is empty.
        """
        qx, qy = q[0], q[1]
        if not (type(qx) is float and math.isfinite(qx)):  # plain floats: _finite's values
            qx = _finite("q.x", qx)
        if not (type(qy) is float and math.isfinite(qy)):
            qy = _finite("q.y", qy)
        lo = max(s_min, 0.0)
        hi = min(s_max, self.length)
        if lo > hi:
            raise StateError("project.window", (s_min, s_max), "empty window on the path")
        best: tuple[float, float, int] | None = None  # (distance, s, segment)
        starts = self._starts
        segments = self.segments
        qq = (qx, qy)
        # The segments overlapping the window, in order: segment k spans
        # [starts[k], starts[k + 1]] (starts[k + 1] is starts[k] + its length, the
        # same float) and the starts do not decrease, so they are the k from the
        # first with starts[k + 1] >= lo to the last with starts[k] <= hi.
        k = bisect.bisect_left(starts, lo, 1, len(starts)) - 1
        n = len(segments)
        while k < n:
            a = starts[k]
            if a > hi:
                break
            seg = segments[k]
            straight, c0, s0 = seg._trig
            if straight:  # seg.closest and seg.point of a line, inline (the same floats)
                start = seg.start
                sx, sy = start.x, start.y
                along = (qx - sx) * c0 + (qy - sy) * s0
                u = min(max(along, max(lo - a, 0.0)), min(hi - a, seg.length))
                dist = math.dist((sx + u * c0, sy + u * s0), qq)
            else:
                u = seg.closest(qq, lo - a, hi - a)
                dist = math.dist(seg.point(u), qq)
            if best is None or dist < best[0] - 1e-12:
                best = (dist, a + u, k)
            k += 1
        assert best is not None  # the window overlaps at least one segment
        dist, s, k = best
        seg = segments[k]
        u = s - starts[k]
        px, py = seg.point(u)
        h = seg.start.heading + seg.curvature * u  # seg.heading(u)
        dx, dy = qx - px, qy - py
        sin_h, cos_h = math.sin(h), math.cos(h)
        cross = -dx * sin_h + dy * cos_h
        along = dx * cos_h + dy * sin_h
        inside = 1e-9 < s < self.length - 1e-9 or self.length == 0.0
        if inside or (s <= 1e-9 and along > 0.0) or (s >= self.length - 1e-9 and along < 0.0):
            along = 0.0  # the offset is normal to the path, bar rounding
        return s, px, py, h, seg.curvature, cross, along, dist, k

    # ----------------------------------------------------------- sampling
    def sample_s(self, step: float) -> FloatArray:
        """Arc lengths [m] every at most ``step`` [m], including every segment's ends."""
        if not (math.isfinite(step) and step > 0.0):
            raise StateError("sample.step", step, "must be finite and > 0")
        parts: list[FloatArray] = []
        for k, seg in enumerate(self.segments):
            n = max(1, math.ceil(seg.length / step))
            parts.append(self._starts[k] + np.linspace(0.0, seg.length, n + 1))
        return np.unique(np.concatenate(parts))

    def sample(self, step: float) -> FloatArray:
        """Points every at most ``step`` [m] along the path, shape (n, 2) [m].

        Segment ends are included, so the polyline through the points has
        vertices on every junction (for plotting and clearance checks); each
        junction appears once (a segment's first point is the previous one's
        last), and zero-length segments add no point.
        """
        if not (math.isfinite(step) and step > 0.0):
            raise StateError("sample.step", step, "must be finite and > 0")
        parts: list[FloatArray] = []
        for seg in self.segments:
            if parts and seg.length == 0.0:
                continue
            n = max(1, math.ceil(seg.length / step))
            pts = seg.points(np.linspace(0.0, seg.length, n + 1))
            parts.append(pts[1:] if parts else pts)
        return np.vstack(parts)

    def then(self, other: Path) -> Path:
        """The path followed by ``other`` (which must start at this one's end pose)."""
        return Path((*self.segments, *other.segments))
