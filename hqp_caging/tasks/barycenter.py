"""Barycenter task (paper section IV-A, eq. 6-8)."""

from __future__ import annotations

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.tasks.task import EqualityTask

__all__ = ["BarycenterTask"]

_JACOBIAN = 0.5 * np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]])


class BarycenterTask(EqualityTask):
    """Mean position of the two vessels: sigma_b = (p_p + p_s) / 2 [m].

    Jacobian J_b = 1/2 [I2 I2] (constant, full row rank, so J_b^+ = 2 J_b^T).

    Args:
        desired: sigma_b,d, desired barycenter (x, y) [m].
        gain: Lambda_b [1/s]; the paper uses 0.1 I2.
        desired_rate: sigma_dot_b,d [m/s].
        name: task name.

    """

    def __init__(
        self,
        desired: FloatArray | tuple[float, float],
        gain: float | FloatArray = 0.1,
        desired_rate: float | FloatArray = 0.0,
        name: str = "barycenter",
    ) -> None:
        super().__init__(name, 2, gain, np.asarray(desired, dtype=float), desired_rate)

    def compute_value(self, p: FloatArray) -> FloatArray:
        """Barycenter (p_p + p_s) / 2 [m]."""
        return 0.5 * (p[0:2] + p[2:4])

    def compute_jacobian(self, p: FloatArray) -> FloatArray:
        """Constant Jacobian 1/2 [I2 I2] (2 x 4)."""
        return _JACOBIAN.copy()
