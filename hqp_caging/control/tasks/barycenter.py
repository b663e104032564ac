"""Barycenter task (paper section IV-A, eq. 6-8)."""

from __future__ import annotations

from hqp_caging.control.tasks.task import EqualityTask, Row, TaskEvaluation
from hqp_caging.interfaces.geometry import Vec4

__all__ = ["BARYCENTER_ROWS", "BarycenterTask"]

#: The constant Jacobian 1/2 [I2 I2]; every evaluation returns this very object.
BARYCENTER_ROWS: tuple[Row, Row] = ((0.5, 0.0, 0.5, 0.0), (0.0, 0.5, 0.0, 0.5))


class BarycenterTask(EqualityTask):
    """Mean position of the two vessels: sigma_b = (p_p + p_s) / 2 [m].

    Jacobian J_b = 1/2 [I2 I2] (constant, full row rank, J_b^+ = 2 J_b^T).

    Args:
        desired: sigma_b,d, desired barycenter (x, y) [m].
        gain: Lambda_b [1/s], scalar or 2x2; the paper uses 0.1 I2.
        desired_rate: sigma_dot_b,d [m/s].
        name: task name.
    """

    def __init__(
        self,
        desired: object,
        gain: object = 0.1,
        desired_rate: object = 0.0,
        name: str = "barycenter",
    ) -> None:
        super().__init__(name, 2, gain, desired, desired_rate)

    def value(self, q: Vec4) -> tuple[float, float]:
        """Barycenter (p_p + p_s) / 2 [m]."""
        return (0.5 * (q[0] + q[2]), 0.5 * (q[1] + q[3]))

    def rows(self, q: Vec4) -> tuple[Row, Row]:
        """Constant rows 1/2 [I2 I2]."""
        return BARYCENTER_ROWS

    def evaluate_at(self, q: Vec4) -> TaskEvaluation:
        """Evaluate at ``q`` [m]: :meth:`EqualityTask.evaluate_at` written out for two rows."""
        diag = self._gain_diag
        if diag is None or type(self) is not BarycenterTask:
            return super().evaluate_at(q)
        v0 = 0.5 * (q[0] + q[2])
        v1 = 0.5 * (q[1] + q[3])
        d0, d1 = self.desired
        r0, r1 = self.desired_rate
        g0, g1 = diag
        return TaskEvaluation(
            self.name,
            self.kind,
            (v0, v1),
            BARYCENTER_ROWS,
            (r0 + g0 * (d0 - v0), r1 + g1 * (d1 - v1)),
            self._no_violation,
        )
