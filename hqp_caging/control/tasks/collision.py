"""Collision avoidance between the two vessels (paper section IV-C, eq. 12-13)."""

from __future__ import annotations

from hqp_caging.control.tasks.separation import (
    check_fallback,
    separation_evaluation,
    separation_row,
    separation_value,
)
from hqp_caging.control.tasks.task import Row, SetTask, TaskEvaluation, TaskKind
from hqp_caging.interfaces.geometry import Vec4

__all__ = ["CollisionTask"]


class CollisionTask(SetTask):
    """Lower bound on the separation: sigma_c = |p_s - p_p| >= bound [m].

    Same task function and Jacobian [-d^T/r, d^T/r] as the distance task
    (the paper: "formally equivalent"), active in the opposite region. Its null
    space holds every motion that keeps r constant. At r = 0 (vessels on top
    of each other) the separation direction is undefined: ``fallback`` is
    used, so the task still pushes the vessels apart instead of producing NaN;
    the mission passes the desired port -> starboard direction.

    Args:
        bound: activation threshold [m]; the paper uses 8 m.
        gain: lambda [1/s]; the paper gives no value: 1.0, like the distance task.
        fallback: direction used as port -> starboard at r = 0 (default east).
        name: task name.
    """

    def __init__(
        self,
        bound: float = 8.0,
        gain: float = 1.0,
        fallback: object = None,
        name: str = "collision",
    ) -> None:
        super().__init__(name, 1, TaskKind.LOWER, bound, gain)
        self.fallback = check_fallback(name, fallback)

    def value(self, q: Vec4) -> tuple[float]:
        """Separation r [m]."""
        return separation_value(q)

    def rows(self, q: Vec4) -> tuple[Row]:
        """[-d_hat, d_hat], dimensionless."""
        return separation_row(q, self.fallback)

    def evaluate_at(self, q: Vec4) -> TaskEvaluation:
        """Evaluate at ``q`` [m] (the separation computed once; the same floats)."""
        if type(self) is not CollisionTask:  # a subclass may redefine value or rows
            return super().evaluate_at(q)
        return separation_evaluation(self, self.fallback, q)
