"""Formation orientation task (paper section IV-B, eq. 9-11)."""

from __future__ import annotations

import math

from hqp_caging.control.tasks.task import EqualityTask, Row, TaskEvaluation
from hqp_caging.interfaces.geometry import SEPARATION_EPS, Vec4, wrap_angle

__all__ = ["OrientationTask"]

_EPS2 = SEPARATION_EPS**2


class OrientationTask(EqualityTask):
    """Advancing direction of the formation: sigma_o = atan2(d_y, d_x) + pi/2 [rad].

    ``d = p_s - p_p``; the port vessel is on the left of the advancing direction.
    The Jacobian is J_o = 1/r^2 [d_y, -d_x, -d_y, d_x] (1 x 4), whose norm is
    2/r: it is defined for every r > 0 and its pseudo-inverse, of norm r/2,
    vanishes smoothly as r -> 0. At r = 0 (vessels on top of each other) the
    angle is undefined: the Jacobian is returned as zeros and the error as 0,
    so the task asks for nothing rather than producing NaN.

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

    def value(self, q: Vec4) -> tuple[float]:
        """Formation angle atan2(d_y, d_x) + pi/2, wrapped [rad]."""
        return (wrap_angle(math.atan2(q[3] - q[1], q[2] - q[0]) + 0.5 * math.pi),)

    def rows(self, q: Vec4) -> tuple[Row]:
        """J_o = 1/r^2 [d_y, -d_x, -d_y, d_x] [rad/m]; zeros at r = 0."""
        dx = q[2] - q[0]
        dy = q[3] - q[1]
        r2 = dx * dx + dy * dy
        if r2 < _EPS2:
            return ((0.0, 0.0, 0.0, 0.0),)
        return ((dy / r2, -dx / r2, -dy / r2, dx / r2),)

    def error_from_value(self, value: tuple[float, ...]) -> tuple[float]:
        """Wrapped error wrap(sigma_d - sigma) [rad]."""
        return (wrap_angle(self.desired[0] - value[0]),)

    def error(self, q: Vec4) -> tuple[float]:
        """Wrapped error wrap(sigma_d - sigma) [rad]; 0 at r = 0."""
        dx = q[2] - q[0]
        dy = q[3] - q[1]
        if dx * dx + dy * dy < _EPS2:
            return (0.0,)
        return self.error_from_value(self.value(q))

    def evaluate_at(self, q: Vec4) -> TaskEvaluation:
        """Evaluate at ``q`` [m]; asks nothing (zero row and target) at r = 0."""
        dx = q[2] - q[0]
        dy = q[3] - q[1]
        r2 = dx * dx + dy * dy
        value = (wrap_angle(math.atan2(dy, dx) + 0.5 * math.pi),)
        if r2 < _EPS2:
            return TaskEvaluation(
                self.name, self.kind, value, ((0.0, 0.0, 0.0, 0.0),), (0.0,), (False,)
            )
        err = wrap_angle(self.desired[0] - value[0])
        target = (self.desired_rate[0] + self.gain[0][0] * err,)
        row = (dy / r2, -dx / r2, -dy / r2, dx / r2)
        return TaskEvaluation(self.name, self.kind, value, (row,), target, (False,))
