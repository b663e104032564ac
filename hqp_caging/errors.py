"""The project's exception hierarchy: one root, leaf classes that carry their data.

Every error raised on purpose by hqp-caging derives from :class:`HqpCagingError`,
so a caller can catch the whole family with one ``except``. Leaf classes keep the
offending field and value as attributes, and their message names them, so that a
command-line front end can print one line and exit with status 2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = [
    "ConfigError",
    "DeadlineError",
    "GuidanceError",
    "HqpCagingError",
    "OutputError",
    "SearchBudgetError",
    "SolverError",
    "StateError",
    "UnknownBackendError",
    "require_finite",
    "require_int_range",
    "require_nonnegative",
    "require_positive",
]


class HqpCagingError(Exception):
    """Root of every exception raised on purpose by hqp-caging."""


class ConfigError(HqpCagingError, ValueError):
    """A configuration value (gain, threshold, limit, scenario field) is invalid.

    Attributes:
        field: dotted name of the offending field, e.g. ``"barycenter.gain"``.
        value: the rejected value.
        reason: what is wrong with it.
    """

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}: {reason} (got {value!r})")


class DeadlineError(HqpCagingError):
    """A run overran the wall-clock budget its caller gave it.

    Attributes:
        budget_s: the budget [s].
    """

    def __init__(self, budget_s: float) -> None:
        self.budget_s = budget_s
        super().__init__(f"timed out: wall-time budget of {budget_s:g} s exceeded")


def require_finite(field: str, value: object) -> float:
    """``value`` as a float, or :class:`ConfigError` naming ``field`` unless it is finite."""
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise ConfigError(field, value, "must be a finite number")
    return float(value)


def require_positive(field: str, value: object) -> float:
    """``value`` as a float, or :class:`ConfigError` naming ``field`` unless finite and > 0."""
    v = require_finite(field, value)
    if v <= 0.0:
        raise ConfigError(field, value, "must be > 0")
    return v


def require_nonnegative(field: str, value: object) -> float:
    """``value`` as a float, or :class:`ConfigError` naming ``field`` unless finite and >= 0."""
    v = require_finite(field, value)
    if v < 0.0:
        raise ConfigError(field, value, "must be >= 0")
    return v


def require_int_range(field: str, value: object, minimum: int, maximum: int | None = None) -> int:
    """``value`` as an int, or :class:`ConfigError` naming ``field``.

    Accepted: an integer (not a bool) in [``minimum``, ``maximum``]; no upper bound when
    ``maximum`` is None.
    """
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(field, value, "must be an integer")
    if value < minimum:
        raise ConfigError(field, value, f"must be >= {minimum}")
    if maximum is not None and value > maximum:
        raise ConfigError(field, value, f"must be <= {maximum}")
    return value


class UnknownBackendError(ConfigError):
    """A solver backend name is not registered or not installed.

    Attributes:
        name: the requested backend name.
        available: the names that are registered and installed.
    """

    def __init__(self, name: str, available: Sequence[str], field: str = "backend") -> None:
        self.name = name
        self.available = tuple(available)
        super().__init__(
            field, name, f"unknown solver backend; available: {', '.join(self.available)}"
        )


class StateError(HqpCagingError, ValueError):
    """A run-time input (position, velocity, sensor reading) is not usable.

    Attributes:
        field: name of the offending input, e.g. ``"p"``.
        value: the rejected value.
        reason: what is wrong with it.
    """

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}: {reason} (got {value!r})")


class SolverError(HqpCagingError, RuntimeError):
    """A QP backend failed to return a usable solution.

    Mergers catch this and move down their fallback chain; it reaches the caller
    only when a backend is used directly.

    Attributes:
        backend: name of the backend that failed.
        reason: human-readable cause (status, violated bound, exception text).
    """

    def __init__(self, backend: str, reason: str) -> None:
        self.backend = backend
        self.reason = reason
        super().__init__(f"{backend}: {reason}")


class OutputError(HqpCagingError, RuntimeError):
    """Writing a run's outputs failed.

    Attributes:
        what: the output (``"figures"``, ...).
        reason: human-readable cause.
    """

    def __init__(self, what: str, reason: str) -> None:
        self.what = what
        self.reason = reason
        super().__init__(f"{what}: {reason}")


class GuidanceError(HqpCagingError, RuntimeError):
    """No flyable path exists between a start pose and a goal.

    Raised by the guidance planner when every path it can build (direct
    bounded-curvature paths and paths through via-poses) comes closer than the
    required clearance to an obstacle or the boundary, or when the start or the
    final leg already does.

    Attributes:
        start: the start pose (x [m], y [m], heading [rad]).
        goal: the goal point (x, y) [m].
        reason: what blocks the path, e.g. ``"final leg within 3.2 m of obstacle 1"``.
    """

    def __init__(
        self, start: tuple[float, float, float], goal: tuple[float, float], reason: str
    ) -> None:
        self.start = start
        self.goal = goal
        self.reason = reason
        super().__init__(
            f"no path from ({start[0]:.1f}, {start[1]:.1f}, {start[2]:.2f} rad) "
            f"to ({goal[0]:.1f}, {goal[1]:.1f}): {reason}"
        )


class SearchBudgetError(GuidanceError):
    """The planner spent its search budget before it found a clear path.

    Not a proof that no path exists (a :class:`GuidanceError` is): the
    request was stopped to bound its work. The search graph's rows computed so
    far are kept, so a later request among the same obstacles goes further.
    """
