"""Keep both vessels inside a boundary polygon (a shoreline): the merger's safety net.

The planner keeps its paths clear of the boundary; this task holds each boat
off the shore whatever the reference does (point guidance while a plan is
pending, a chase after an object drifting ashore, a peer's manoeuvre).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hqp_caging.control.tasks.task import Row, SetTask, TaskKind
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import SEPARATION_EPS, Vec4

__all__ = ["BoundaryTask"]


class BoundaryTask(SetTask):
    """Signed distance of each vessel from a simple polygon's edges, kept >= ``margin``.

    sigma = [s(p_p), s(p_s)] [m] (2 rows, one per vessel), where s(p) is the
    distance from p to the nearest point c of the polygon's edges, positive
    inside and negative outside. Its gradient points inward: (p - c)/|p - c|
    inside, (c - p)/|p - c| outside, the nearest edge's inward normal on the
    edge itself. Jacobian rows [grad_p^T, 0] and [0, grad_s^T] (2 x 4). Each
    row is violated when its vessel is closer to the boundary than
    ``margin`` (or outside it); its velocity target is
    ``lambda (margin - s)`` [m/s], inward.

    An evaluation costs O(number of vertices); the last one is kept, so the
    supervisor's nearness check and the merger's evaluation at the same
    positions share it.

    Args:
        vertices: the polygon's corners (x, y) [m], at least 3, in either
            winding order, the first not repeated at the end; edges must not
            cross (the scenario's boundary is checked for that).
        margin: clearance kept inside the boundary [m], >= 0.
        gain: lambda [1/s].
        name: task name.
    """

    #: lambda [1/s] when none is given.
    DEFAULT_GAIN = 1.0

    def __init__(
        self,
        vertices: Sequence[Sequence[float]],
        margin: float = 2.0,
        gain: float = DEFAULT_GAIN,
        name: str = "boundary",
    ) -> None:
        try:
            a = np.array(vertices, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{name}.vertices", vertices, "must be pairs of numbers [m]") from exc
        if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 3:
            raise ConfigError(f"{name}.vertices", vertices, "needs at least 3 (x, y) vertices")
        if not np.isfinite(a).all():
            raise ConfigError(f"{name}.vertices", vertices, "must be finite")
        b = np.roll(a, -1, axis=0)
        area = 0.5 * float(np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]))
        if abs(area) < 1e-9:
            raise ConfigError(f"{name}.vertices", vertices, "polygon has no area")
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ConfigError(f"{name}.margin", margin, "must be a finite number >= 0 [m]")
        super().__init__(name, 2, TaskKind.LOWER, float(margin), gain)
        self.margin = float(margin)
        self._a = a
        self._edge = b - a
        self._len2 = np.einsum("ij,ij->i", self._edge, self._edge)
        if not (self._len2 > 0.0).all():
            raise ConfigError(f"{name}.vertices", vertices, "repeats a vertex")
        # inward normal of each edge: left of it for a counter-clockwise polygon
        side = 1.0 if area > 0.0 else -1.0
        self._normal = side * np.stack([-self._edge[:, 1], self._edge[:, 0]], axis=1)
        self._normal /= np.sqrt(self._len2)[:, None]
        self._last: tuple[Vec4, tuple[float, float], tuple[Row, Row]] | None = None

    @property
    def vertices(self) -> tuple[tuple[float, float], ...]:
        """The polygon's corners (x, y) [m]."""
        return tuple((float(x), float(y)) for x, y in self._a)

    def _evaluate(self, q: Vec4) -> tuple[tuple[float, float], tuple[Row, Row]]:
        """(signed distances, gradient rows) at ``q``, from the last call when ``q`` repeats."""
        last = self._last
        if last is not None and last[0] == q:
            return last[1], last[2]
        pts = np.array(((q[0], q[1]), (q[2], q[3])), dtype=np.float64)
        a, e = self._a, self._edge
        rel = pts[:, None, :] - a[None, :, :]  # (2, n, 2)
        t = np.clip(np.einsum("knj,nj->kn", rel, e) / self._len2, 0.0, 1.0)
        near = a[None, :, :] + t[:, :, None] * e[None, :, :]
        gap = pts[:, None, :] - near
        d2 = np.einsum("knj,knj->kn", gap, gap)
        k = np.argmin(d2, axis=1)
        # inside: an odd number of edges crossed by a ray towards +x
        ay, by = a[:, 1], a[:, 1] + e[:, 1]
        values: list[float] = []
        grads: list[tuple[float, float]] = []
        for i in range(2):
            x, y = pts[i]
            spans = (ay > y) != (by > y)
            with np.errstate(divide="ignore", invalid="ignore"):
                cross_x = a[:, 0] + (y - ay) * e[:, 0] / e[:, 1]
            inside = bool(np.count_nonzero(spans & (x < cross_x)) % 2)
            j = int(k[i])
            d = math.sqrt(float(d2[i, j]))
            if d > SEPARATION_EPS:
                gx, gy = (float(v) / d for v in gap[i, j])
                grads.append((gx, gy) if inside else (-gx, -gy))
            else:  # on the edge: its inward normal
                grads.append((float(self._normal[j, 0]), float(self._normal[j, 1])))
            values.append(d if inside else -d)
        (ux, uy), (wx, wy) = grads
        out = ((values[0], values[1]), ((ux, uy, 0.0, 0.0), (0.0, 0.0, wx, wy)))
        self._last = (q, out[0], out[1])
        return out

    def value(self, q: Vec4) -> tuple[float, float]:
        """Signed distances of port and starboard from the boundary [m], positive inside."""
        return self._evaluate(q)[0]

    def rows(self, q: Vec4) -> tuple[Row, Row]:
        """Block-diagonal inward unit rows (2 x 4)."""
        return self._evaluate(q)[1]
