"""Obstacles the formation keeps clear of: circles and a boundary polygon.

The planner checks a path for *clearance* c [m]: every point of the path
(the barycenter's track) at least c from every circle's rim and from every
edge of the boundary, and inside the boundary. With c at least half the
formation's width plus a margin, both boats and the rope between them (which
trails along the barycenter's track) stay clear.

The check is on points sampled every h [m] along the path; since the
distance to an obstacle changes by at most 1 m per metre of path, asking for
c + h/2 at the samples guarantees c everywhere in between.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError, require_finite, require_positive
from hqp_caging.guidance.path import Path

__all__ = [
    "Boundary",
    "Circle",
    "ClearanceReport",
    "circle_gaps",
    "clearance_of_points",
    "path_clearance",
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


def _segments_cross(
    a: tuple[float, float], b: tuple[float, float], c: tuple[float, float], d: tuple[float, float]
) -> bool:
    def orient(p: tuple[float, float], q: tuple[float, float], r: tuple[float, float]) -> float:
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    o1, o2 = orient(a, b, c), orient(a, b, d)
    o3, o4 = orient(c, d, a), orient(c, d, b)
    return (o1 * o2 < 0.0) and (o3 * o4 < 0.0)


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
        if abs(self.signed_area) < 1e-9:
            raise ConfigError("boundary.vertices", self.vertices, "polygon has no area")
        n = len(verts)
        for i in range(n):
            for j in range(i + 1, n):
                if j == i + 1 or (i == 0 and j == n - 1):
                    continue  # adjacent edges share a vertex
                if _segments_cross(verts[i], verts[(i + 1) % n], verts[j], verts[(j + 1) % n]):
                    raise ConfigError(
                        "boundary.vertices", self.vertices, f"edges {i} and {j} cross"
                    )

    @property
    def signed_area(self) -> float:
        """Shoelace area [m^2]: positive for counter-clockwise vertices."""
        v = self.vertices
        return 0.5 * sum(
            v[k][0] * v[(k + 1) % len(v)][1] - v[(k + 1) % len(v)][0] * v[k][1]
            for k in range(len(v))
        )

    def _edges(self) -> tuple[FloatArray, FloatArray]:
        a = np.asarray(self.vertices, dtype=np.float64)
        return a, np.roll(a, -1, axis=0)

    def contains(self, points: FloatArray) -> FloatArray:
        """Boolean mask (n,): the points (n, 2) [m] strictly inside (even-odd rule)."""
        a, b = self._edges()
        x = points[:, 0][:, None]
        y = points[:, 1][:, None]
        ay, by = a[:, 1][None, :], b[:, 1][None, :]
        ax, bx = a[:, 0][None, :], b[:, 0][None, :]
        straddle = (ay > y) != (by > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xcross = ax + (y - ay) * (bx - ax) / (by - ay)
        hits = straddle & (x < xcross)
        return np.asarray(np.count_nonzero(hits, axis=1) % 2 == 1)

    def edge_distance(self, points: FloatArray) -> FloatArray:
        """Distance from each point (n, 2) [m] to the nearest edge [m]."""
        a, b = self._edges()
        d = b - a
        len2 = np.maximum(np.sum(d * d, axis=1), 1e-300)
        rel = points[:, None, :] - a[None, :, :]
        t = np.clip(np.sum(rel * d[None, :, :], axis=2) / len2[None, :], 0.0, 1.0)
        closest = a[None, :, :] + t[:, :, None] * d[None, :, :]
        dist = np.hypot(
            points[:, None, 0] - closest[:, :, 0], points[:, None, 1] - closest[:, :, 1]
        )
        return np.asarray(np.min(dist, axis=1))

    def gap(self, points: FloatArray) -> FloatArray:
        """Signed distance to the boundary [m]: positive inside, negative outside."""
        dist = self.edge_distance(points)
        return np.where(self.contains(points), dist, -dist)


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
