"""Points against a simple polygon (a shoreline): inside or not, and the nearest edge points.

Shared by the planner's boundary (:class:`hqp_caging.guidance.Boundary`) and
the merger's boundary task (:class:`hqp_caging.control.tasks.BoundaryTask`).
A polygon is given by its edges: the corners ``a`` (m, 2) [m] and the next
corners ``b`` (each edge runs from ``a[k]`` to ``b[k]``).
"""

from __future__ import annotations

import numpy as np

from hqp_caging._types import FloatArray

__all__ = ["depth_and_inward", "edges_of", "inside", "inward_normals", "nearest_on_edges"]

#: Below this distance [m] a point is on an edge: its direction is the edge's normal.
ON_EDGE_M = 1e-9


def edges_of(vertices: object) -> tuple[FloatArray, FloatArray]:
    """The edges (a, b) of the polygon of ``vertices`` ((m, 2) [m], the first not repeated)."""
    a = np.asarray(vertices, dtype=np.float64)
    return a, np.roll(a, -1, axis=0)


def inside(a: FloatArray, b: FloatArray, points: FloatArray) -> FloatArray:
    """Boolean mask (n,): the points (n, 2) [m] strictly inside (even-odd rule)."""
    x = points[:, 0][:, None]
    y = points[:, 1][:, None]
    ay, by = a[:, 1][None, :], b[:, 1][None, :]
    ax, bx = a[:, 0][None, :], b[:, 0][None, :]
    straddle = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = ax + (y - ay) * (bx - ax) / (by - ay)
    hits = straddle & (x < xcross)
    return np.asarray(np.count_nonzero(hits, axis=1) % 2 == 1)


def nearest_on_edges(
    a: FloatArray, b: FloatArray, points: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Per point (n, 2) [m] and edge: the nearest edge point (n, m, 2) and its distance (n, m)."""
    d = b - a
    len2 = np.maximum(np.sum(d * d, axis=1), 1e-300)
    rel = points[:, None, :] - a[None, :, :]
    t = np.clip(np.sum(rel * d[None, :, :], axis=2) / len2[None, :], 0.0, 1.0)
    closest = a[None, :, :] + t[:, :, None] * d[None, :, :]
    dist = np.hypot(points[:, None, 0] - closest[:, :, 0], points[:, None, 1] - closest[:, :, 1])
    return closest, dist


def inward_normals(a: FloatArray, b: FloatArray) -> FloatArray:
    """Each edge's unit normal (m, 2) pointing into the polygon (either winding order)."""
    area = 0.5 * float(np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]))
    d = b - a
    side = 1.0 if area > 0.0 else -1.0  # left of the edges of a counter-clockwise polygon
    n = side * np.stack([-d[:, 1], d[:, 0]], axis=1)
    return np.asarray(n / np.hypot(d[:, 0], d[:, 1])[:, None])


def depth_and_inward(
    a: FloatArray, b: FloatArray, normals: FloatArray, points: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Signed distance (n,) [m] of each point (n, 2) from the edges (+ inside), and its gradient.

    The gradient (n, 2) is the unit direction inward: away from the nearest
    edge point inside, towards it outside, the nearest edge's ``normals`` row
    (:func:`inward_normals`) within :data:`ON_EDGE_M` of it.
    """
    closest, dist = nearest_on_edges(a, b, points)
    rows = np.arange(len(points))
    k = np.argmin(dist, axis=1)
    r = dist[rows, k]
    sign = np.where(inside(a, b, points), 1.0, -1.0)
    away = points - closest[rows, k]
    with np.errstate(divide="ignore", invalid="ignore"):
        direction = sign[:, None] * away / r[:, None]
    on_edge = r <= ON_EDGE_M
    direction[on_edge] = normals[k[on_edge]]
    return sign * r, direction
