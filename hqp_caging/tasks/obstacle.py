"""Static circular obstacle avoidance for both vessels (the paper's future work)."""

from __future__ import annotations

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError
from hqp_caging.geometry import SEPARATION_EPS
from hqp_caging.tasks.task import SetTask, TaskKind

__all__ = ["ObstacleTask"]


class ObstacleTask(SetTask):
    """Distance of each vessel from a circular obstacle's centre, kept >= radius + margin.

    sigma = [|p_p - c|, |p_s - c|] [m] (2 rows, one per vessel); Jacobian rows
    [u_p^T, 0] and [0, u_s^T] with u_i = (p_i - c)/|p_i - c| (2 x 4). A vessel
    exactly at the centre uses u = (1, 0). Each row is violated when the vessel
    is closer than ``radius + margin``; its velocity target is
    ``lambda (radius + margin - |p_i - c|)`` [m/s].

    Args:
        center: obstacle centre c (x, y) [m].
        radius: obstacle radius [m], > 0.
        margin: clearance kept from the obstacle's edge [m], >= 0.
        gain: lambda [1/s].
        name: task name.

    """

    def __init__(
        self,
        center: FloatArray | tuple[float, float],
        radius: float,
        margin: float = 2.0,
        gain: float = 1.0,
        name: str = "obstacle",
    ) -> None:
        c = np.asarray(center, dtype=float).reshape(-1)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ConfigError(f"{name}.center", center, "must be two finite coordinates")
        if not radius > 0.0:
            raise ConfigError(f"{name}.radius", radius, "must be > 0")
        if not margin >= 0.0:
            raise ConfigError(f"{name}.margin", margin, "must be >= 0")
        super().__init__(name, 2, TaskKind.LOWER, radius + margin, gain)
        self.center = c
        self.radius = float(radius)
        self.margin = float(margin)

    def _offsets(self, p: FloatArray) -> tuple[FloatArray, FloatArray]:
        rel = np.stack([p[0:2] - self.center, p[2:4] - self.center])
        dist = np.hypot(rel[:, 0], rel[:, 1])
        return rel, dist

    def compute_value(self, p: FloatArray) -> FloatArray:
        """Distances of port and starboard from the centre [m]."""
        return self._offsets(p)[1]

    def compute_jacobian(self, p: FloatArray) -> FloatArray:
        """Block-diagonal unit rows (2 x 4)."""
        rel, dist = self._offsets(p)
        jac = np.zeros((2, 4))
        for i in range(2):
            u = rel[i] / dist[i] if dist[i] > SEPARATION_EPS else np.array([1.0, 0.0])
            jac[i, 2 * i : 2 * i + 2] = u
        return jac
