"""Formation orientation task (paper section IV-B, eq. 9-11)."""

from __future__ import annotations

import math

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.geometry import SEPARATION_EPS, wrap_angle
from hqp_caging.tasks.task import EqualityTask

__all__ = ["OrientationTask"]


class OrientationTask(EqualityTask):
    """Advancing direction of the formation: sigma_o = atan2(d_y, d_x) + pi/2 [rad].

    ``d = p_s - p_p``; the port vessel is on the left of the advancing direction.
    The Jacobian is J_o = 1/r^2 [d_y, -d_x, -d_y, d_x] (1 x 4), whose norm is
    2/r: it is well defined for every r > 0 and its pseudo-inverse, of norm
    r/2, vanishes smoothly as r -> 0. At r = 0 (vessels on top of each other)
    the angle is undefined: the Jacobian is returned as zeros and the error as
    0, so the task asks for nothing rather than producing NaN.

    The error is wrapped to (-pi, pi]: sigma_tilde = wrap(sigma_d - sigma), so
    the formation always turns the short way.

    Args:
        desired: sigma_o,d [rad] (ENU, counter-clockwise from east).
        gain: lambda_o [1/s]; the paper uses 1.0.
        desired_rate: sigma_dot_o,d [rad/s].
        name: task name.

    """

    def __init__(
        self,
        desired: float,
        gain: float = 1.0,
        desired_rate: float = 0.0,
        name: str = "orientation",
    ) -> None:
        super().__init__(name, 1, gain, desired, desired_rate)

    def compute_value(self, p: FloatArray) -> FloatArray:
        """Formation angle atan2(d_y, d_x) + pi/2, wrapped [rad]."""
        dx = float(p[2] - p[0])
        dy = float(p[3] - p[1])
        return np.array([wrap_angle(math.atan2(dy, dx) + 0.5 * math.pi)])

    def compute_jacobian(self, p: FloatArray) -> FloatArray:
        """J_o = 1/r^2 [d_y, -d_x, -d_y, d_x] [rad/m]; zeros at r = 0."""
        dx = float(p[2] - p[0])
        dy = float(p[3] - p[1])
        r2 = dx * dx + dy * dy
        if r2 < SEPARATION_EPS**2:
            return np.zeros((1, 4))
        return np.array([[dy, -dx, -dy, dx]]) / r2

    def compute_error(self, p: FloatArray) -> FloatArray:
        """Wrapped error wrap(sigma_d - sigma) [rad]; 0 at r = 0."""
        dx = float(p[2] - p[0])
        dy = float(p[3] - p[1])
        if dx * dx + dy * dy < SEPARATION_EPS**2:
            return np.zeros(1)
        return np.array([wrap_angle(float(self.desired[0] - self.compute_value(p)[0]))])
