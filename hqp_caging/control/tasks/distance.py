"""Inter-vessel distance task: keep the rope slack (paper section IV-D)."""

from __future__ import annotations

from hqp_caging.control.tasks.separation import (
    check_fallback,
    separation_evaluation,
    separation_row,
    separation_value,
)
from hqp_caging.control.tasks.task import Row, SetTask, TaskEvaluation, TaskKind
from hqp_caging.interfaces.geometry import Vec4

__all__ = ["DistanceTask"]


class DistanceTask(SetTask):
    """Upper bound on the separation: sigma_d = |p_s - p_p| <= bound [m].

    Jacobian [-d^T/r, d^T/r] (1 x 4), unit norm. The task is violated (the
    paper's activation) when r > bound; its velocity target is
    ``lambda_d (bound - r)`` [m/s]. At r = 0 the direction ``fallback`` is used.

    Args:
        bound: activation threshold [m]; the paper uses 14 m (rope 20 m).
        gain: lambda_d [1/s]; the paper uses 1.0.
        fallback: direction used as port -> starboard when the vessels
            coincide (default east).
        name: task name.
    """

    def __init__(
        self,
        bound: float = 14.0,
        gain: float = 1.0,
        fallback: object = None,
        name: str = "distance",
    ) -> None:
        super().__init__(name, 1, TaskKind.UPPER, bound, gain)
        self.fallback = check_fallback(name, fallback)

    def value(self, q: Vec4) -> tuple[float]:
        """Separation r [m]."""
        return separation_value(q)

    def rows(self, q: Vec4) -> tuple[Row]:
        """[-d_hat, d_hat], dimensionless."""
        return separation_row(q, self.fallback)

    def evaluate_at(self, q: Vec4) -> TaskEvaluation:
        """Evaluate at ``q`` [m] (the separation computed once; the same floats)."""
        if type(self) is not DistanceTask:  # a subclass may redefine value or rows
            return super().evaluate_at(q)
        return separation_evaluation(self, self.fallback, q)
