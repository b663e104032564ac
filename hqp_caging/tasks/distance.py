"""Inter-vessel distance task: keep the rope slack (paper section IV-D)."""

from __future__ import annotations

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.geometry import separation
from hqp_caging.tasks.task import SetTask, TaskKind

__all__ = ["DistanceTask"]


class DistanceTask(SetTask):
    """Upper bound on the separation: sigma_d = |p_s - p_p| <= bound [m].

    Jacobian [-d^T/r, d^T/r] (1 x 4), unit norm. The task is violated (the
    paper's activation) when r > bound; its velocity target is
    ``lambda_d (bound - r)`` [m/s]. At r = 0 the direction ``fallback`` is used.

    Args:
        bound: activation threshold [m]; the paper uses 14 m (rope 20 m).
        gain: lambda_d [1/s]; the paper uses 1.0.
        fallback: unit vector used as port -> starboard direction when the
            vessels coincide (default east).
        name: task name.

    """

    def __init__(
        self,
        bound: float = 14.0,
        gain: float = 1.0,
        fallback: FloatArray | None = None,
        name: str = "distance",
    ) -> None:
        super().__init__(name, 1, TaskKind.UPPER, bound, gain)
        self.fallback = fallback

    def compute_value(self, p: FloatArray) -> FloatArray:
        """Separation r [m]."""
        return np.array([separation(p).r])

    def compute_jacobian(self, p: FloatArray) -> FloatArray:
        """[-d_hat, d_hat] (1 x 4), dimensionless."""
        u = separation(p, self.fallback).direction
        return np.array([[-u[0], -u[1], u[0], u[1]]])
