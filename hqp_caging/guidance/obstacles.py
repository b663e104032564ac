"""Obstacles the formation keeps clear of: circles and a boundary polygon.

The planner checks a path for *clearance* c [m]: every point of the path
(the barycenter's track) at least c from every circle's rim and from every
edge of the boundary, and inside the boundary. With c at least half the
formation's width plus a margin, both boats and the rope between them (which
trails along the barycenter's track) stay clear.

The check is on points sampled every h [m] along the path; since the
distance to an obstacle changes by at most 1 m per metre of path, asking for
c + h/2 at the samples guarantees c everywhere in between.
:func:`segment_gaps` gives the exact (closed-form) gap of lines and arcs,
which decides that test without sampling wherever the gap is at least
c + h/2 or below c; :func:`connected` is a necessary condition for any
clear path between two points (a grid test of the free space).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError, require_finite, require_positive
from hqp_caging.guidance.path import Path
from hqp_caging.interfaces.polygon import (
    depth_and_inward,
    edges_of,
    inside,
    inward_normals,
    nearest_on_edges,
)

__all__ = [
    "Boundary",
    "Circle",
    "ClearanceReport",
    "circle_gaps",
    "clearance_of_points",
    "connected",
    "path_clearance",
    "path_gap",
    "path_segments",
    "segment_gaps",
]


@dataclass(frozen=True)
class Circle:
    """A circular obstacle.

    Attributes:
        x: centre east [m].
        y: centre north [m].
        radius: radius [m], > 0.
    """

    x: float
    y: float
    radius: float

    def __post_init__(self) -> None:
        require_finite("circle.x", self.x)
        require_finite("circle.y", self.y)
        require_positive("circle.radius", self.radius)

    def gap(self, points: FloatArray) -> FloatArray:
        """Distance from each point (n, 2) [m] to the rim (negative inside) [m]."""
        return np.hypot(points[:, 0] - self.x, points[:, 1] - self.y) - self.radius


def _brief(verts: tuple[tuple[float, float], ...]) -> object:
    """The vertices for an error message: all of a small polygon, else their count."""
    return verts if len(verts) <= 8 else f"{len(verts)} vertices"


def _first_crossing(verts: tuple[tuple[float, float], ...]) -> tuple[int, int] | None:
    """The first pair (i, j), i < j, of non-adjacent polygon edges that properly cross, or None.

    Edge k runs from vertex k to vertex k + 1 (mod n); the test is the strict
    orientation test (touching or collinear edges do not count), one edge
    against all later ones at a time (n numpy passes of length < n).
    """
    a = np.asarray(verts, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    n = len(a)
    for i in range(n - 2):
        j = np.arange(i + 2, n - 1 if i == 0 else n)  # not the edge itself nor its neighbours
        if len(j) == 0:
            continue
        p, q = a[i], b[i]
        c, d = a[j], b[j]
        o1 = (q[0] - p[0]) * (c[:, 1] - p[1]) - (q[1] - p[1]) * (c[:, 0] - p[0])
        o2 = (q[0] - p[0]) * (d[:, 1] - p[1]) - (q[1] - p[1]) * (d[:, 0] - p[0])
        o3 = (d[:, 0] - c[:, 0]) * (p[1] - c[:, 1]) - (d[:, 1] - c[:, 1]) * (p[0] - c[:, 0])
        o4 = (d[:, 0] - c[:, 0]) * (q[1] - c[:, 1]) - (d[:, 1] - c[:, 1]) * (q[0] - c[:, 0])
        hit = np.flatnonzero((o1 * o2 < 0.0) & (o3 * o4 < 0.0))
        if len(hit):
            return i, int(j[hit[0]])
    return None


#: Most vertices of a boundary polygon: every clearance check of a planned
#: path costs one distance per edge (a shoreline is simplified to this).
MAX_BOUNDARY_VERTICES = 1000


@dataclass(frozen=True)
class Boundary:
    """A simple polygon the formation must stay inside (e.g. a lake's shore).

    Attributes:
        vertices: the corners (x, y) [m], in either winding order, at least 3,
            without repeating the first at the end; edges must not cross.
    """

    vertices: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        verts = tuple((float(x), float(y)) for x, y in self.vertices)
        object.__setattr__(self, "vertices", verts)
        if len(verts) < 3:
            raise ConfigError("boundary.vertices", self.vertices, "needs at least 3 vertices")
        for k, (x, y) in enumerate(verts):
            require_finite(f"boundary.vertices[{k}].x", x)
            require_finite(f"boundary.vertices[{k}].y", y)
        n = len(verts)
        for k in range(n):
            if verts[k] == verts[(k + 1) % n]:
                where = f"corners {k} and {k + 1}" if k < n - 1 else "the first repeated at the end"
                raise ConfigError(
                    "boundary.vertices",
                    _brief(verts),
                    f"repeats a vertex ({where}): give each corner once",
                )
        if abs(self.signed_area) < 1e-9:
            raise ConfigError("boundary.vertices", _brief(verts), "polygon has no area")
        if len(verts) > MAX_BOUNDARY_VERTICES:
            raise ConfigError(
                "boundary.vertices",
                f"{len(verts)} vertices",
                f"at most {MAX_BOUNDARY_VERTICES} (simplify the shoreline)",
            )
        crossing = _first_crossing(verts)
        if crossing is not None:
            i, j = crossing
            n = len(verts)
            edges = {i: (verts[i], verts[(i + 1) % n]), j: (verts[j], verts[(j + 1) % n])}
            raise ConfigError("boundary.vertices", edges, f"edges {i} and {j} cross")

    @property
    def signed_area(self) -> float:
        """Shoelace area [m^2]: positive for counter-clockwise vertices."""
        v = self.vertices
        return 0.5 * sum(
            v[k][0] * v[(k + 1) % len(v)][1] - v[(k + 1) % len(v)][0] * v[k][1]
            for k in range(len(v))
        )

    def _edges(self) -> tuple[FloatArray, FloatArray]:
        return edges_of(self.vertices)

    def contains(self, points: FloatArray) -> FloatArray:
        """Boolean mask (n,): the points (n, 2) [m] strictly inside (even-odd rule)."""
        return inside(*self._edges(), points)

    def edge_distance(self, points: FloatArray) -> FloatArray:
        """Distance from each point (n, 2) [m] to the nearest edge [m]."""
        return np.asarray(np.min(nearest_on_edges(*self._edges(), points)[1], axis=1))

    def gap(self, points: FloatArray) -> FloatArray:
        """Signed distance to the boundary [m]: positive inside, negative outside."""
        dist = self.edge_distance(points)
        return np.where(self.contains(points), dist, -dist)

    def pulled_inside(
        self, point: tuple[float, float], clearance: float, rounds: int = 8
    ) -> tuple[float, float]:
        """``point`` [m] if it is ``clearance`` [m] inside, else a point moved in to that depth.

        Each round moves the point along the inward direction from its nearest
        boundary point (the nearest edge's inward normal on the edge itself,
        :func:`~hqp_caging.interfaces.polygon.depth_and_inward`) by what it
        lacks, and takes half that step where the full one gets no deeper (the
        far shore of a narrow passage); in a concave corner a few rounds settle
        it. Where no point of that depth is found within ``rounds`` (a passage
        narrower than twice ``clearance``) the deepest point seen is returned.
        """
        a, b = self._edges()
        normals = inward_normals(a, b)

        def probe(p: FloatArray) -> tuple[float, FloatArray]:
            depth, inward = depth_and_inward(a, b, normals, p[None, :])
            return float(depth[0]), inward[0]

        p = np.array([float(point[0]), float(point[1])])
        depth, inward = probe(p)
        best, deepest = p, depth
        for _ in range(rounds):
            if depth >= clearance:
                break
            step = p + (clearance - depth) * inward
            step_depth, step_inward = probe(step)
            if step_depth <= depth:
                step = 0.5 * (p + step)
                step_depth, step_inward = probe(step)
            p, depth, inward = step, step_depth, step_inward
            if depth > deepest:
                best, deepest = p, depth
        return (float(best[0]), float(best[1]))


def circle_gaps(points: FloatArray, circles: FloatArray) -> FloatArray:
    """Distances (n, m) [m] from points (n, 2) to the rims of circles (m, 3) = (x, y, radius)."""
    dx = points[:, 0][:, None] - circles[:, 0][None, :]
    dy = points[:, 1][:, None] - circles[:, 1][None, :]
    return np.asarray(np.hypot(dx, dy) - circles[:, 2][None, :])


@dataclass(frozen=True)
class ClearanceReport:
    """The smallest clearance of a set of points.

    Attributes:
        gap: smallest distance to an obstacle's rim or the boundary [m]
            (negative: a point is inside an obstacle or outside the boundary;
            inf when there is nothing to avoid).
        index: index of the point where it occurs (-1 with nothing to avoid).
        blocker: what is closest there: ``"obstacle k"`` or ``"boundary"``
            (empty with nothing to avoid).
    """

    gap: float
    index: int
    blocker: str


def clearance_of_points(
    points: FloatArray, obstacles: Sequence[Circle] = (), boundary: Boundary | None = None
) -> ClearanceReport:
    """Smallest gap of ``points`` (n, 2) [m] to the obstacles and the boundary."""
    best = ClearanceReport(math.inf, -1, "")
    if len(points) == 0:
        return best
    if obstacles:
        c = np.array([(o.x, o.y, o.radius) for o in obstacles])
        g = circle_gaps(points, c)
        flat = int(np.argmin(g))
        i, k = divmod(flat, g.shape[1])
        best = ClearanceReport(float(g[i, k]), i, f"obstacle {k}")
    if boundary is not None:
        gb = boundary.gap(points)
        j = int(np.argmin(gb))
        if gb[j] < best.gap:
            best = ClearanceReport(float(gb[j]), j, "boundary")
    return best


def path_clearance(
    path: Path,
    obstacles: Sequence[Circle] = (),
    boundary: Boundary | None = None,
    step: float = 0.25,
) -> ClearanceReport:
    """Smallest gap of ``path`` to the obstacles and the boundary, sampled every ``step`` [m].

    The true smallest gap is within ``step / 2`` [m] of the reported one
    (``index`` counts the samples of :meth:`Path.sample`).
    """
    return clearance_of_points(path.sample(step), obstacles, boundary)


# ------------------------------------------------------------------ analytic clearance
#
# A segment is a row (x0, y0, h0, kappa, length): start point [m], start heading
# [rad], curvature [1/m] (0: straight) and arc length [m]. The distances below are
# exact (closed form), not sampled.

_TWO_PI = 2.0 * math.pi
BoolArray = npt.NDArray[np.bool_]


def _point_line_distance(
    qx: FloatArray, qy: FloatArray, ax: FloatArray, ay: FloatArray, bx: FloatArray, by: FloatArray
) -> FloatArray:
    """Distance from points q to the straight segments a-b (broadcast) [m]."""
    dx, dy = bx - ax, by - ay
    len2 = dx * dx + dy * dy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(len2 > 0.0, ((qx - ax) * dx + (qy - ay) * dy) / len2, 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.asarray(np.hypot(qx - (ax + t * dx), qy - (ay + t * dy)))


class _Arcs:
    """Geometry of a batch of segments (N,) for the distance formulas, broadcastable."""

    def __init__(self, segs: FloatArray) -> None:
        x0, y0, h0, k, length = (segs[:, i][:, None] for i in range(5))
        self.straight = np.abs(k) < 1e-12
        ks = np.where(self.straight, 1.0, k)
        self.x0, self.y0 = x0, y0
        h1 = h0 + k * length
        self.x1 = np.where(
            self.straight, x0 + length * np.cos(h0), x0 + (np.sin(h1) - np.sin(h0)) / ks
        )
        self.y1 = np.where(
            self.straight, y0 + length * np.sin(h0), y0 - (np.cos(h1) - np.cos(h0)) / ks
        )
        self.cx = x0 - np.sin(h0) / ks
        self.cy = y0 + np.cos(h0) / ks
        self.rho = 1.0 / np.abs(ks)
        self.sign = np.sign(ks)
        self.a0 = np.arctan2(y0 - self.cy, x0 - self.cx)
        self.sweep = np.abs(k) * length

    def on_arc(self, px: FloatArray, py: FloatArray) -> BoolArray:
        """True where the direction of p seen from the centre lies within the arc's sweep."""
        ang = np.arctan2(py - self.cy, px - self.cx)
        t = np.mod(self.sign * (ang - self.a0), _TWO_PI)
        return np.asarray((t <= self.sweep) | (self.sweep >= _TWO_PI), dtype=bool)

    def point_distance(self, qx: FloatArray, qy: FloatArray) -> FloatArray:
        """Exact distance from points q to the segments [m] (lines and arcs)."""
        line = _point_line_distance(qx, qy, self.x0, self.y0, self.x1, self.y1)
        ends = np.minimum(
            np.hypot(qx - self.x0, qy - self.y0), np.hypot(qx - self.x1, qy - self.y1)
        )
        radial = np.abs(np.hypot(qx - self.cx, qy - self.cy) - self.rho)
        arc = np.where(self.on_arc(qx, qy), radial, ends)
        return np.asarray(np.where(self.straight, line, arc))

    def edge_distance(
        self, px: FloatArray, py: FloatArray, qx: FloatArray, qy: FloatArray
    ) -> FloatArray:
        """Exact distance from the segments to the straight edges p-q [m].

        Zero where they cross; otherwise the smallest of: the edge's ends to
        the segment, the segment's ends to the edge, and (arcs) the arc's points
        whose radius is normal to the edge (where the two can be closest with
        both points inside).
        """
        d = np.minimum(self.point_distance(px, py), self.point_distance(qx, qy))
        d = np.minimum(d, _point_line_distance(self.x0, self.y0, px, py, qx, qy))
        d = np.minimum(d, _point_line_distance(self.x1, self.y1, px, py, qx, qy))
        # straight segments: a proper crossing

        def orient(
            ax: FloatArray,
            ay: FloatArray,
            bx: FloatArray,
            by: FloatArray,
            cx: FloatArray,
            cy: FloatArray,
        ) -> FloatArray:
            return np.asarray((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))

        o1 = orient(self.x0, self.y0, self.x1, self.y1, px, py)
        o2 = orient(self.x0, self.y0, self.x1, self.y1, qx, qy)
        o3 = orient(px, py, qx, qy, self.x0, self.y0)
        o4 = orient(px, py, qx, qy, self.x1, self.y1)
        cross_line = (o1 * o2 < 0.0) & (o3 * o4 < 0.0)
        # arcs: the points of the arc nearest to and farthest from the edge's line
        ex, ey = qx - px, qy - py
        elen = np.maximum(np.hypot(ex, ey), 1e-300)
        nx, ny = -ey / elen, ex / elen
        arc_d = d
        for sgn in (1.0, -1.0):
            tx, ty = self.cx + sgn * self.rho * nx, self.cy + sgn * self.rho * ny
            dt = _point_line_distance(tx, ty, px, py, qx, qy)
            arc_d = np.where(self.on_arc(tx, ty), np.minimum(arc_d, dt), arc_d)
        # arcs: a crossing of the edge with the circle inside the sweep
        fx, fy = px - self.cx, py - self.cy
        a = ex * ex + ey * ey
        b = 2.0 * (fx * ex + fy * ey)
        c = fx * fx + fy * fy - self.rho * self.rho
        disc = b * b - 4.0 * a * c
        root = np.sqrt(np.maximum(disc, 0.0))
        cross_arc = np.zeros(np.broadcast(arc_d, disc).shape, dtype=bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            for t in ((-b - root) / (2.0 * a), (-b + root) / (2.0 * a)):
                hit = (disc >= 0.0) & (t >= 0.0) & (t <= 1.0)
                hit &= self.on_arc(px + t * ex, py + t * ey)
                cross_arc |= hit
        out = np.where(self.straight, np.where(cross_line, 0.0, d), np.where(cross_arc, 0.0, arc_d))
        return np.asarray(out)


def segment_gaps(
    segs: FloatArray,
    circles: FloatArray,
    boundary: Boundary | None = None,
    floor: float = math.inf,
) -> FloatArray:
    """Smallest gap [m] of each segment (N, 5) to circles (M, 3) and the boundary's edges.

    ``segs`` rows are (x0 [m], y0 [m], h0 [rad], kappa [1/m], length [m]);
    ``circles`` rows (x, y, radius) [m]. The gap to a circle is the distance to
    its rim (negative when the segment enters it); to the boundary it is the
    distance to the nearest edge, unsigned: whether the segment is inside is
    for the caller to check on one of its points (a segment that keeps a
    positive gap to every edge stays on one side).

    Exact (closed form) where it is below ``floor`` [m]; a segment whose
    bounding disc (its arc-length midpoint, radius min(length / 2, 2 rho))
    keeps ``floor`` from everything gets that lower bound instead, which is
    at least ``floor`` (enough to decide a threshold at or below it).
    """
    segs = np.asarray(segs, dtype=np.float64)
    n = len(segs)
    out = np.full(n, math.inf)
    if n == 0:
        return out
    c = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
    x0, y0, h0, k, length = (segs[:, i] for i in range(5))
    straight = np.abs(k) < 1e-12
    ks = np.where(straight, 1.0, k)
    half = 0.5 * length
    hm = h0 + k * half
    mx = np.where(straight, x0 + half * np.cos(h0), x0 + (np.sin(hm) - np.sin(h0)) / ks)
    my = np.where(straight, y0 + half * np.sin(h0), y0 - (np.cos(hm) - np.cos(h0)) / ks)
    reach = np.where(straight, half, np.minimum(half, 2.0 / np.abs(ks)))
    bounded = math.isfinite(floor)
    if len(c):
        if bounded:  # lower bounds from the bounding discs; exact where they are below floor
            lb = np.hypot(mx[:, None] - c[:, 0][None, :], my[:, None] - c[:, 1][None, :])
            lb = lb - c[:, 2][None, :] - reach[:, None]
        else:
            lb = np.full((n, len(c)), -math.inf)
        i, j = np.nonzero(lb < floor)
        g = lb.copy()
        if len(i):
            geo = _Arcs(segs[i])
            g[i, j] = geo.point_distance(c[j, 0][:, None], c[j, 1][:, None])[:, 0] - c[j, 2]
        out = np.minimum(out, np.min(g, axis=1))
    if boundary is not None:
        a, b = boundary._edges()
        if bounded:
            lb = _point_line_distance(
                mx[:, None],
                my[:, None],
                a[:, 0][None, :],
                a[:, 1][None, :],
                b[:, 0][None, :],
                b[:, 1][None, :],
            )
            lb = lb - reach[:, None]
        else:
            lb = np.full((n, len(a)), -math.inf)
        i, j = np.nonzero(lb < floor)
        g = lb.copy()
        if len(i):
            geo = _Arcs(segs[i])
            col = (a[j, 0][:, None], a[j, 1][:, None], b[j, 0][:, None], b[j, 1][:, None])
            g[i, j] = geo.edge_distance(*col)[:, 0]
        out = np.minimum(out, np.min(g, axis=1))
    return out


def path_segments(path: Path) -> FloatArray:
    """The segments of ``path`` as rows (x0, y0, h0, kappa, length), shape (n, 5)."""
    return np.array(
        [(s.start.x, s.start.y, s.start.heading, s.curvature, s.length) for s in path.segments],
        dtype=np.float64,
    ).reshape(-1, 5)


def path_gap(
    path: Path,
    obstacles: Sequence[Circle] = (),
    boundary: Boundary | None = None,
    floor: float = math.inf,
) -> float:
    """Exact smallest gap [m] of ``path`` to the obstacles' rims and the boundary.

    Negative when the path enters an obstacle or starts outside the boundary;
    inf with nothing to avoid. Above ``floor`` [m] the answer may be a lower
    bound that is itself at least ``floor`` (:func:`segment_gaps`).
    """
    circles = np.array([(o.x, o.y, o.radius) for o in obstacles], dtype=np.float64).reshape(-1, 3)
    gap = float(np.min(segment_gaps(path_segments(path), circles, boundary, floor)))
    if boundary is not None and not bool(boundary.contains(np.array([path.start.point]))[0]):
        gap = -abs(gap)
    return gap


#: Largest grid of :func:`connected` [cells].
_MAX_CELLS = 250_000


def connected(
    a: tuple[float, float],
    b: tuple[float, float],
    obstacles: Sequence[Circle] = (),
    boundary: Boundary | None = None,
    clearance: float = 0.0,
    cell_m: float = 1.0,
) -> bool:
    """False only when no path keeping ``clearance`` [m] can join ``a`` and ``b`` [m].

    A necessary condition for a clear path, tested on a grid of ``cell_m``
    [m]: a cell counts as free when its centre is within half its diagonal
    of the clearance (so every cell that holds a point at the clearance is
    free), and free cells touching at a side or a corner join. A clear path
    from ``a`` to ``b`` crosses a chain of such cells, so when the cells of
    ``a`` and ``b`` are not joined no clear path exists. (The converse does
    not hold: joined cells may hide a passage slightly too narrow.)
    """
    from scipy import ndimage

    cell = require_positive("connected.cell_m", cell_m)
    pts = [a, b, *((o.x, o.y) for o in obstacles)]
    if boundary is not None:
        pts += list(boundary.vertices)
    reach = clearance + max((o.radius for o in obstacles), default=0.0) + 2.0 * cell
    lo = np.min(np.asarray(pts), axis=0) - reach
    hi = np.max(np.asarray(pts), axis=0) + reach
    # at most _MAX_CELLS cells: a coarser grid is still a necessary condition
    cell = max(cell, math.sqrt(float((hi[0] - lo[0]) * (hi[1] - lo[1])) / _MAX_CELLS))
    lo = lo - 2.0 * cell
    hi = hi + 2.0 * cell
    nx = math.ceil((hi[0] - lo[0]) / cell) + 1
    ny = math.ceil((hi[1] - lo[1]) / cell) + 1
    xs = lo[0] + cell * np.arange(nx)
    ys = lo[1] + cell * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    centres = np.column_stack((gx.ravel(), gy.ravel()))
    g = np.full(len(centres), math.inf)
    if obstacles:
        c = np.array([(o.x, o.y, o.radius) for o in obstacles])
        g = np.min(circle_gaps(centres, c), axis=1)
    if boundary is not None:
        g = np.minimum(g, boundary.gap(centres))
    free = (g >= clearance - 0.5 * math.sqrt(2.0) * cell).reshape(nx, ny)
    labels, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))

    def label_of(p: tuple[float, float]) -> int:
        i = round((p[0] - lo[0]) / cell)
        j = round((p[1] - lo[1]) / cell)
        return int(labels[i, j])

    la, lb = label_of(a), label_of(b)
    return la != 0 and la == lb
