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

The merge loop runs at 1 Hz on the boats but thousands of times a second in
studies, so subclasses implement their maths on plain floats
(:meth:`Task.value`, :meth:`Task.rows` on a 4-tuple); the numpy accessors
:meth:`Task.compute_value` and :meth:`Task.compute_jacobian` wrap them.
"""

from __future__ import annotations

import enum
import functools
import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import Vec4, as_vec4

__all__ = ["EqualityTask", "Row", "SetTask", "Task", "TaskEvaluation", "TaskKind"]

#: One Jacobian row over p = [x_p, y_p, x_s, y_s].
Row = tuple[float, float, float, float]


class TaskKind(enum.Enum):
    """How a task's rows constrain the velocity."""

    EQUALITY = "equality"
    """``J v = target``."""
    UPPER = "upper"
    """Set-based, ``sigma <= bound``: ``J v <= target``."""
    LOWER = "lower"
    """Set-based, ``sigma >= bound``: ``J v >= target``."""


class TaskEvaluation(NamedTuple):
    """A task evaluated at one configuration: what the mergers need.

    Attributes:
        name: task name (unique within a priority list).
        kind: equality or set-based (upper / lower bound).
        value: sigma, one entry per row.
        rows: Jacobian rows J (m rows over the 4 stacked coordinates), in the
            units of sigma per metre.
        target: velocity-space target per row: for an equality task
            ``sigma_dot_d + Lambda sigma_tilde``; for a set-based task
            ``lambda (b - sigma)`` (the bound on ``J v``).
        violated: per row, True when sigma is past the bound (set-based tasks
            only; all False for equality tasks).
    """

    name: str
    kind: TaskKind
    value: tuple[float, ...]
    rows: tuple[Row, ...]
    target: tuple[float, ...]
    violated: tuple[bool, ...]

    @property
    def dim(self) -> int:
        """Number of rows m."""
        return len(self.rows)

    @property
    def jacobian(self) -> FloatArray:
        """J as an (m x 4) array."""
        return np.array(self.rows, dtype=np.float64).reshape(len(self.rows), 4)

    @property
    def is_set_based(self) -> bool:
        """True for collision, distance, cross and obstacle-like tasks."""
        return self.kind is not TaskKind.EQUALITY


def positive_scalar(field: str, value: object) -> float:
    """Return ``value`` as a finite float > 0, or raise ConfigError naming ``field``."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ConfigError(field, value, "must be a number") from exc
    if not math.isfinite(x) or x <= 0.0:
        raise ConfigError(field, value, "must be a finite number > 0")
    return x


def finite_vector(field: str, value: object, dim: int) -> tuple[float, ...]:
    """Return ``value`` as ``dim`` finite floats (a scalar is broadcast)."""
    # Plain numbers and tuples of them (what the supervisor passes every tick)
    # without numpy; the same floats as the general path below.
    if isinstance(value, float | int):
        x = float(value)
        if math.isfinite(x):
            return (x,) * dim
    elif (
        isinstance(value, tuple)
        and len(value) == dim
        and all(isinstance(v, float | int) for v in value)
    ):
        out = tuple([float(v) for v in value])
        if all(map(math.isfinite, out)):
            return out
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
    return tuple(float(x) for x in arr)


@functools.lru_cache(maxsize=128)
def _scalar_gain(g: float, dim: int) -> tuple[tuple[float, ...], ...]:
    """G I as a row tuple (shared: the tuples are immutable)."""
    return tuple(tuple([g if i == j else 0.0 for j in range(dim)]) for i in range(dim))


def _plain_vector(value: object, dim: int) -> tuple[float, ...] | None:
    """``value`` as ``dim`` floats if it is a finite float or a tuple of them, else None."""
    if type(value) is float:
        return (value,) * dim if math.isfinite(value) else None
    if type(value) is tuple and len(value) == dim:
        for v in value:
            if type(v) is not float or not math.isfinite(v):
                return None
        return value
    return None


def _plain_positive(value: object) -> float | None:
    """``value`` if it is a float in (0, inf), else None."""
    if type(value) is float and 0.0 < value < math.inf:
        return value
    return None


@functools.lru_cache(maxsize=128)
def _gain_diagonal(gain: tuple[tuple[float, ...], ...]) -> tuple[float, ...] | None:
    """The diagonal of a gain matrix if it is diagonal, else None (shared: immutable)."""
    dim = len(gain)
    diagonal = all(gain[i][j] == 0.0 for i in range(dim) for j in range(dim) if i != j)
    return tuple(gain[i][i] for i in range(dim)) if diagonal else None


def gain_matrix(field: str, value: object, dim: int) -> tuple[tuple[float, ...], ...]:
    """Return a positive-definite gain (scalar, diagonal or full) as a row tuple."""
    if isinstance(value, float | int):
        return _scalar_gain(positive_scalar(field, value), dim)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigError(field, value, "must be a number or a matrix") from exc
    if arr.ndim == 0:
        arr = np.eye(dim) * positive_scalar(field, float(arr))
    elif arr.shape == (dim,):
        arr = np.diag([positive_scalar(field, float(g)) for g in arr])
    elif arr.shape != (dim, dim) or not np.all(np.isfinite(arr)):
        raise ConfigError(field, value, f"must be a positive scalar or a {dim}x{dim} matrix")
    elif np.min(np.linalg.eigvalsh(0.5 * (arr + arr.T))) <= 0.0:
        raise ConfigError(field, value, "must be positive definite")
    return tuple(tuple(float(x) for x in row) for row in arr)


class Task(ABC):
    """Base class of all task functions.

    Subclasses set :attr:`kind` and :attr:`dim` and implement :meth:`value`
    and :meth:`rows` on a 4-tuple of floats ``q = (x_p, y_p, x_s, y_s)`` [m].

    Attributes:
        name: task name used in logs and merge results.
        kind: equality or set-based.
        dim: task dimension m.
    """

    kind: TaskKind
    dim: int

    def __init__(self, name: str) -> None:
        if not isinstance(name, str) or not name:
            raise ConfigError("name", name, "must be a non-empty string")
        self.name = name

    @abstractmethod
    def value(self, q: Vec4) -> tuple[float, ...]:
        """Task variable sigma at ``q`` [m], one float per row."""

    @abstractmethod
    def rows(self, q: Vec4) -> tuple[Row, ...]:
        """Jacobian rows d sigma / d p at ``q`` [m]."""

    @abstractmethod
    def evaluate_at(self, q: Vec4) -> TaskEvaluation:
        """Evaluate at an already validated 4-tuple ``q`` [m]."""

    def compute_value(self, p: FloatArray) -> FloatArray:
        """sigma(p) as an array (m,); ``p`` [m] is validated."""
        return np.array(self.value(as_vec4(p)), dtype=np.float64)

    def compute_jacobian(self, p: FloatArray) -> FloatArray:
        """D sigma / d p as an (m x 4) array; ``p`` [m] is validated."""
        return np.array(self.rows(as_vec4(p)), dtype=np.float64).reshape(self.dim, 4)

    def evaluate(self, p: FloatArray) -> TaskEvaluation:
        """Evaluate the task at stacked positions ``p`` [m] (validated)."""
        return self.evaluate_at(as_vec4(p))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


class EqualityTask(Task):
    """A task that tracks a desired value: ``J v = sigma_dot_d + Lambda sigma_tilde``.

    Attributes:
        gain: Lambda, positive definite (m x m) [1/s], as row tuples.
        desired: sigma_d (m,).
        desired_rate: sigma_dot_d (m,) [units of sigma per second].
    """

    kind = TaskKind.EQUALITY

    def __init__(
        self,
        name: str,
        dim: int,
        gain: object,
        desired: object,
        desired_rate: object = 0.0,
    ) -> None:
        super().__init__(name)
        self.dim = dim
        # Plain floats (what the supervisor passes every tick) are checked without
        # building the error messages' field names; anything else takes the general path.
        g = _plain_positive(gain)
        if g is not None:
            self.gain = _scalar_gain(g, dim)
            self._gain_diag: tuple[float, ...] | None = (g,) * dim  # _gain_diagonal's value
        else:
            self.gain = gain_matrix(f"{name}.gain", gain, dim)
            self._gain_diag = _gain_diagonal(self.gain)
        des = _plain_vector(desired, dim)
        self.desired = des if des is not None else finite_vector(f"{name}.desired", desired, dim)
        rate = _plain_vector(desired_rate, dim)
        self.desired_rate = (
            rate if rate is not None else finite_vector(f"{name}.desired_rate", desired_rate, dim)
        )
        self._no_violation = (False,) * dim

    def error(self, q: Vec4) -> tuple[float, ...]:
        """Task error sigma_tilde = sigma_d - sigma(q)."""
        return self.error_from_value(self.value(q))

    def error_from_value(self, value: tuple[float, ...]) -> tuple[float, ...]:
        """Task error sigma_d - sigma from an already computed sigma."""
        return tuple([d - s for d, s in zip(self.desired, value, strict=True)])

    def compute_error(self, p: FloatArray) -> FloatArray:
        """Task error sigma_tilde as an array (m,); ``p`` [m] is validated."""
        return np.array(self.error(as_vec4(p)), dtype=np.float64)

    def evaluate_at(self, q: Vec4) -> TaskEvaluation:
        """Evaluate at ``q`` [m]: target = sigma_dot_d + Lambda sigma_tilde."""
        value = self.value(q)
        err = self.error_from_value(value)
        if self._gain_diag is not None:
            target = tuple(
                [
                    r + g * e
                    for r, g, e in zip(self.desired_rate, self._gain_diag, err, strict=False)
                ]
            )
        else:
            target = tuple(
                [
                    rate + sum([g * e for g, e in zip(grow, err, strict=False)])
                    for rate, grow in zip(self.desired_rate, self.gain, strict=False)
                ]
            )
        return TaskEvaluation(self.name, self.kind, value, self.rows(q), target, self._no_violation)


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
            raise ConfigError(f"{name}.kind", kind, "a set-based task needs an upper/lower bound")
        self.dim = dim
        self.kind = kind
        if type(bound) is float and math.isfinite(bound):
            b = bound
        else:
            try:
                b = float(bound)
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"{name}.bound", bound, "must be a number") from exc
            if not math.isfinite(b):
                raise ConfigError(f"{name}.bound", bound, "must be finite")
        self.bound = b
        g = _plain_positive(gain)
        self.gain = g if g is not None else positive_scalar(f"{name}.gain", gain)

    def evaluate_at(self, q: Vec4) -> TaskEvaluation:
        """Evaluate at ``q`` [m]: target = lambda (bound - sigma) per row."""
        value = self.value(q)
        b = self.bound
        g = self.gain
        if len(value) == 1:
            s0 = value[0]
            bad = s0 > b if self.kind is TaskKind.UPPER else s0 < b
            return TaskEvaluation(
                self.name, self.kind, value, self.rows(q), (g * (b - s0),), (bad,)
            )
        if self.kind is TaskKind.UPPER:
            violated = tuple([s > b for s in value])
        else:
            violated = tuple([s < b for s in value])
        target = tuple([g * (b - s) for s in value])
        return TaskEvaluation(self.name, self.kind, value, self.rows(q), target, violated)
