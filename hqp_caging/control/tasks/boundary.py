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
from hqp_caging.interfaces.geometry import Vec4
from hqp_caging.interfaces.polygon import depth_and_inward, edges_of, inward_normals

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
            a, b = edges_of(np.array(vertices, dtype=np.float64))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{name}.vertices", vertices, "must be pairs of numbers [m]") from exc
        if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 3:
            raise ConfigError(f"{name}.vertices", vertices, "needs at least 3 (x, y) vertices")
        if not np.isfinite(a).all():
            raise ConfigError(f"{name}.vertices", vertices, "must be finite")
        area = 0.5 * float(np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]))
        if abs(area) < 1e-9:
            raise ConfigError(f"{name}.vertices", vertices, "polygon has no area")
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ConfigError(f"{name}.margin", margin, "must be a finite number >= 0 [m]")
        super().__init__(name, 2, TaskKind.LOWER, float(margin), gain)
        self.margin = float(margin)
        self._edges = (a, b)
        if not (np.hypot(*(b - a).T) > 0.0).all():
            raise ConfigError(f"{name}.vertices", vertices, "repeats a vertex")
        self._normals = inward_normals(a, b)
        self._last: tuple[Vec4, tuple[float, float], tuple[Row, Row]] | None = None

    @property
    def vertices(self) -> tuple[tuple[float, float], ...]:
        """The polygon's corners (x, y) [m]."""
        return tuple((float(x), float(y)) for x, y in self._edges[0])

    def _evaluate(self, q: Vec4) -> tuple[tuple[float, float], tuple[Row, Row]]:
        """(signed distances, gradient rows) at ``q``, from the last call when ``q`` repeats."""
        last = self._last
        if last is not None and last[0] == q:
            return last[1], last[2]
        pts = np.array(((q[0], q[1]), (q[2], q[3])), dtype=np.float64)
        depth, inward = depth_and_inward(*self._edges, self._normals, pts)
        (ux, uy), (wx, wy) = inward.tolist()
        values = (float(depth[0]), float(depth[1]))
        rows: tuple[Row, Row] = ((ux, uy, 0.0, 0.0), (0.0, 0.0, wx, wy))
        self._last = (q, values, rows)
        return values, rows

    def value(self, q: Vec4) -> tuple[float, float]:
        """Signed distances of port and starboard from the boundary [m], positive inside."""
        return self._evaluate(q)[0]

    def rows(self, q: Vec4) -> tuple[Row, Row]:
        """Block-diagonal inward unit rows (2 x 4)."""
        return self._evaluate(q)[1]
