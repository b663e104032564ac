"""Common base of every task function (paper section III-B and IV).

A task maps the stacked positions ``p = [p_port, p_starboard]`` in R^4 [m] to a
task variable ``sigma`` in R^m, with Jacobian ``J = d sigma / d p`` (m x 4).
Evaluating a task at ``p`` gives a :class:`TaskEvaluation`: a linear objective
or constraint on the stacked velocity ``v`` in R^4 [m/s] that the mergers
consume, so that NSB and HQP see exactly the same data.

Two kinds of task:

* equality tasks (barycenter, orientation): ``J v = sigma_dot_d + Lambda sigma_tilde``
  with ``sigma_tilde = sigma_d - sigma`` (paper eq. 2);
* set-based tasks (collision, distance, cross, obstacle) keep ``sigma`` on one
  side of a bound ``b``. They are *violated* when ``sigma`` is past ``b`` (the
  paper's activation thresholds). Their velocity target is
  ``lambda (b - sigma)``: NSB, when it activates such a task, imposes
  ``J v = lambda (b - sigma)``; HQP imposes the inequality
  ``J v <= lambda (b - sigma)`` (upper bound) or ``>=`` (lower bound), a
  first-order barrier that lets ``sigma`` approach ``b`` no faster than
  exponentially.
"""

from __future__ import annotations

import enum
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError
from hqp_caging.geometry import validate_positions

__all__ = ["EqualityTask", "SetTask", "Task", "TaskEvaluation", "TaskKind"]


class TaskKind(enum.Enum):
    """How a task's rows constrain the velocity."""

    EQUALITY = "equality"
    """``J v = target``."""
    UPPER = "upper"
    """Set-based, ``sigma <= bound``: ``J v <= target``."""
    LOWER = "lower"
    """Set-based, ``sigma >= bound``: ``J v >= target``."""


@dataclass(frozen=True)
class TaskEvaluation:
    """A task evaluated at one configuration: what the mergers need.

    Attributes:
        name: task name (unique within a priority list).
        kind: equality or set-based (upper / lower bound).
        value: sigma (m,).
        jacobian: J (m x 4), in the units of sigma per metre.
        target: velocity-space target (m,): for an equality task
            ``sigma_dot_d + Lambda sigma_tilde``; for a set-based task
            ``lambda (b - sigma)`` (the bound on ``J v``).
        violated: per row, True when sigma is past the bound (set-based tasks
            only; all False for equality tasks).

    """

    name: str
    kind: TaskKind
    value: FloatArray
    jacobian: FloatArray
    target: FloatArray
    violated: tuple[bool, ...]

    @property
    def dim(self) -> int:
        """Number of rows m."""
        return int(self.jacobian.shape[0])

    @property
    def is_set_based(self) -> bool:
        """True for collision, distance, cross and obstacle-like tasks."""
        return self.kind is not TaskKind.EQUALITY


def _positive_scalar(field: str, value: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(field, value, "must be a number") from exc
    if not math.isfinite(x) or x <= 0.0:
        raise ConfigError(field, value, "must be a finite number > 0")
    return x


def _finite_vector(field: str, value: object, dim: int) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ConfigError(field, value, f"must be {dim} numbers") from exc
    if arr.size == 1 and dim > 1:
        arr = np.full(dim, float(arr[0]))
    if arr.shape != (dim,):
        raise ConfigError(field, value, f"must have {dim} components")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(field, value, "must be finite")
    return arr


def _gain_matrix(field: str, value: float | FloatArray, dim: int) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.eye(dim) * _positive_scalar(field, float(arr))
    if arr.shape == (dim,):
        return np.diag([_positive_scalar(field, float(g)) for g in arr])
    if arr.shape != (dim, dim) or not np.all(np.isfinite(arr)):
        raise ConfigError(field, value, f"must be a positive scalar or a {dim}x{dim} matrix")
    sym = 0.5 * (arr + arr.T)
    if np.min(np.linalg.eigvalsh(sym)) <= 0.0:
        raise ConfigError(field, value, "must be positive definite")
    return arr.copy()


class Task(ABC):
    """Base class of all task functions.

    Subclasses implement :meth:`compute_value` and :meth:`compute_jacobian`
    (and :meth:`compute_error` when the error is not a plain difference), and
    set :attr:`kind` and :attr:`dim`.

    Attributes:
        name: task name used in logs and merge results.
        kind: equality or set-based.
        dim: task dimension m.

    """

    kind: TaskKind
    dim: int

    def __init__(self, name: str) -> None:
        self.name = name

    @abstractmethod
    def compute_value(self, p: FloatArray) -> FloatArray:
        """Task variable sigma(p), shape (m,).

        Args:
            p: stacked positions [m], shape (4,).

        """

    @abstractmethod
    def compute_jacobian(self, p: FloatArray) -> FloatArray:
        """Jacobian d sigma / d p, shape (m, 4).

        Args:
            p: stacked positions [m], shape (4,).

        """

    @abstractmethod
    def evaluate(self, p: FloatArray) -> TaskEvaluation:
        """Evaluate the task at ``p`` (validated) for the mergers."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


class EqualityTask(Task):
    """A task that tracks a desired value: ``J v = sigma_dot_d + Lambda sigma_tilde``.

    Attributes:
        gain: Lambda, positive-definite (m x m) [1/s].
        desired: sigma_d (m,).
        desired_rate: sigma_dot_d (m,) [units of sigma per second].

    """

    kind = TaskKind.EQUALITY

    def __init__(
        self,
        name: str,
        dim: int,
        gain: float | FloatArray,
        desired: float | FloatArray,
        desired_rate: float | FloatArray = 0.0,
    ) -> None:
        super().__init__(name)
        self.dim = dim
        self.gain = _gain_matrix(f"{name}.gain", gain, dim)
        self.desired = _finite_vector(f"{name}.desired", desired, dim)
        self.desired_rate = _finite_vector(f"{name}.desired_rate", desired_rate, dim)

    def compute_error(self, p: FloatArray) -> FloatArray:
        """Task error sigma_tilde = sigma_d - sigma(p), shape (m,)."""
        return self.desired - self.compute_value(p)

    def evaluate(self, p: FloatArray) -> TaskEvaluation:
        """Evaluate the task at ``p`` [m]: target = sigma_dot_d + Lambda sigma_tilde."""
        p = validate_positions(p)
        value = self.compute_value(p)
        target = self.desired_rate + self.gain @ self.compute_error(p)
        return TaskEvaluation(
            name=self.name,
            kind=self.kind,
            value=value,
            jacobian=self.compute_jacobian(p),
            target=target,
            violated=(False,) * self.dim,
        )


class SetTask(Task):
    """A set-based task that keeps every row of sigma on one side of ``bound``.

    Attributes:
        kind: :attr:`TaskKind.UPPER` (sigma <= bound) or :attr:`TaskKind.LOWER`.
        bound: b, the activation threshold, in the units of sigma.
        gain: lambda > 0 [1/s]: the velocity target is ``lambda (b - sigma)``.

    """

    def __init__(self, name: str, dim: int, kind: TaskKind, bound: float, gain: float) -> None:
        super().__init__(name)
        if kind is TaskKind.EQUALITY:
            raise ConfigError(
                f"{name}.kind", kind, "a set-based task needs an upper or lower bound"
            )
        self.dim = dim
        self.kind = kind
        b = float(bound)
        if not math.isfinite(b):
            raise ConfigError(f"{name}.bound", bound, "must be finite")
        self.bound = b
        self.gain = _positive_scalar(f"{name}.gain", gain)

    def evaluate(self, p: FloatArray) -> TaskEvaluation:
        """Evaluate the task at ``p`` [m]: target = lambda (bound - sigma) per row."""
        p = validate_positions(p)
        value = self.compute_value(p)
        if self.kind is TaskKind.UPPER:
            violated = tuple(bool(s > self.bound) for s in value)
        else:
            violated = tuple(bool(s < self.bound) for s in value)
        return TaskEvaluation(
            name=self.name,
            kind=self.kind,
            value=value,
            jacobian=self.compute_jacobian(p),
            target=self.gain * (self.bound - value),
            violated=violated,
        )
