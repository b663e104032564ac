"""Collision avoidance between the two vessels (paper section IV-C, eq. 12-13)."""

from __future__ import annotations

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.geometry import separation
from hqp_caging.tasks.task import SetTask, TaskKind

__all__ = ["CollisionTask"]


class CollisionTask(SetTask):
    """Lower bound on the separation: sigma_c = |p_s - p_p| >= bound [m].

    Same task function and Jacobian [-d^T/r, d^T/r] as the distance task
    (the paper: "formally equivalent"), active in the opposite region. Its null
    space holds every motion that keeps r constant. At r = 0 (vessels on top
    of each other) the separation direction is undefined: ``fallback`` is used,
    so the task still pushes the vessels apart instead of producing NaN; the
    mission passes the desired port -> starboard direction.

    Args:
        bound: activation threshold [m]; the paper uses 8 m.
        gain: lambda [1/s]; the paper gives no value, 1.0 like the distance task.
        fallback: unit vector used as port -> starboard direction at r = 0.
        name: task name.

    """

    def __init__(
        self,
        bound: float = 8.0,
        gain: float = 1.0,
        fallback: FloatArray | None = None,
        name: str = "collision",
    ) -> None:
        super().__init__(name, 1, TaskKind.LOWER, bound, gain)
        self.fallback = fallback

    def compute_value(self, p: FloatArray) -> FloatArray:
        """Separation r [m]."""
        return np.array([separation(p).r])

    def compute_jacobian(self, p: FloatArray) -> FloatArray:
        """[-d_hat, d_hat] (1 x 4), dimensionless."""
        u = separation(p, self.fallback).direction
        return np.array([[-u[0], -u[1], u[0], u[1]]])
