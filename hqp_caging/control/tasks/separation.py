"""Shared maths of the two tasks on the inter-vessel separation r = |p_s - p_p|."""

from __future__ import annotations

import math

from hqp_caging.control.tasks.task import Row, SetTask, TaskEvaluation, TaskKind
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import SEPARATION_EPS, Vec4

__all__ = ["check_fallback", "separation_evaluation", "separation_row", "separation_value"]


def check_fallback(name: str, fallback: object) -> tuple[float, float]:
    """Validate and normalise task ``name``'s fallback direction (2 finite numbers, not zero)."""
    if fallback is None:
        return (1.0, 0.0)
    if type(fallback) is tuple and len(fallback) == 2:
        fx, fy = fallback
        if type(fx) is float and type(fy) is float:  # what the supervisor passes every tick
            n = math.hypot(fx, fy)
            if math.isfinite(n) and n != 0.0:
                return (fx / n, fy / n)
    try:
        fx, fy = (float(c) for c in fallback)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name}.fallback", fallback, "must be two numbers") from exc
    n = math.hypot(fx, fy)
    if not math.isfinite(n) or n == 0.0:
        raise ConfigError(f"{name}.fallback", fallback, "must be a finite non-zero vector")
    return (fx / n, fy / n)


def separation_value(q: Vec4) -> tuple[float]:
    """R = |p_s - p_p| [m]."""
    return (math.hypot(q[2] - q[0], q[3] - q[1]),)


def separation_row(q: Vec4, fallback: tuple[float, float]) -> tuple[Row]:
    """[-d_hat, d_hat] with d_hat = (p_s - p_p)/r, or ``fallback`` when r = 0."""
    dx = q[2] - q[0]
    dy = q[3] - q[1]
    r = math.hypot(dx, dy)
    if r < SEPARATION_EPS:
        ux, uy = fallback
    else:
        ux, uy = dx / r, dy / r
    return ((-ux, -uy, ux, uy),)


def separation_evaluation(task: SetTask, fallback: tuple[float, float], q: Vec4) -> TaskEvaluation:
    """``task.evaluate_at(q)`` of a one-row separation task (collision, distance).

    :meth:`SetTask.evaluate_at` with :func:`separation_value` and
    :func:`separation_row` computed from one separation: the same floats.
    """
    dx = q[2] - q[0]
    dy = q[3] - q[1]
    r = math.hypot(dx, dy)
    if r < SEPARATION_EPS:
        ux, uy = fallback
    else:
        ux, uy = dx / r, dy / r
    b = task.bound
    bad = r > b if task.kind is TaskKind.UPPER else r < b
    return TaskEvaluation(
        task.name, task.kind, (r,), ((-ux, -uy, ux, uy),), (task.gain * (b - r),), (bad,)
    )
