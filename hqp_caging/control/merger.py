"""What every task merger shares: velocity limits, the result type and the interface.

Both mergers (:class:`hqp_caging.control.nsb.NSBMerger` and
:class:`hqp_caging.control.hqp.HQPMerger`) take a priority-ordered list of tasks
(highest priority first), the stacked positions ``p`` [m] and the hard
:class:`VelocityLimits`, and return a :class:`MergeResult` with the stacked
velocity command ``v = [v_port, v_starboard]`` in R^4 [m/s]. Each vessel
applies its own 2-D part (:meth:`MergeResult.velocity`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from hqp_caging._types import FloatArray, fast_init
from hqp_caging.control.tasks.task import Task, TaskEvaluation, TaskKind
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import PORT, STARBOARD, as_vec4

__all__ = [
    "DEFAULT_BACKEND",
    "FallbackEvent",
    "MergeResult",
    "Merger",
    "Role",
    "VelocityLimits",
    "evaluate_tasks",
    "make_result",
]

#: The HQP backend used unless one is named (verified against the reference; see
#: :mod:`hqp_caging.control.hqp.backends`).
DEFAULT_BACKEND = "daqp-hier"

Role = Literal["port", "starboard"]


@fast_init
@dataclass(frozen=True)
class VelocityLimits:
    """Hard limits on the stacked velocity, kept above every task.

    Attributes:
        v_max: per-vessel speed bound |v_i| <= v_max [m/s] (QBoat-I: 1.5); how
            a QP writes this disk is the HQP merger's own option
            (:class:`~hqp_caging.control.hqp.speed.SpeedBound`).
        backward_axis: if not None, the formation's advancing direction [rad]
            (ENU): each vessel's velocity component along it must be
            >= -backward_tolerance (no backward motion, paper section VI).
        backward_tolerance: allowed backward speed [m/s], >= 0.
    """

    v_max: float = 1.5
    backward_axis: float | None = None
    backward_tolerance: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.v_max) and self.v_max > 0.0):
            raise ConfigError("v_max", self.v_max, "must be a finite speed > 0 [m/s]")
        if self.backward_axis is not None and not math.isfinite(self.backward_axis):
            raise ConfigError("backward_axis", self.backward_axis, "must be finite [rad]")
        if not (math.isfinite(self.backward_tolerance) and self.backward_tolerance >= 0.0):
            raise ConfigError("backward_tolerance", self.backward_tolerance, "must be >= 0 [m/s]")


@dataclass(frozen=True)
class FallbackEvent:
    """One step down a fallback chain.

    Attributes:
        backend: the backend that failed.
        reason: why it failed.
    """

    backend: str
    reason: str


@dataclass(frozen=True)
class MergeResult:
    """Output of one merge.

    Attributes:
        v: stacked velocity command [m/s], shape (4,).
        merger: ``"nsb"`` or ``"hqp"``.
        backend: what produced ``v``: an HQP backend name, ``"nsb"`` or ``"zero"``.
        active: names of the tasks that shaped ``v`` (equality tasks, and the
            set-based tasks that were activated / whose inequality is active).
        saturated: True when a speed bound limited ``v``.
        fallbacks: failed backends, in order, with reasons.
        residuals: per task, |achieved - target| of its active rows in velocity
            space [units of sigma per second].
    """

    v: FloatArray
    merger: str
    backend: str
    active: tuple[str, ...] = ()
    saturated: bool = False
    fallbacks: tuple[FallbackEvent, ...] = ()
    residuals: dict[str, float] = field(default_factory=dict)

    def velocity(self, role: Role) -> FloatArray:
        """2-D velocity command [m/s] of the ``"port"`` or ``"starboard"`` vessel."""
        if role == "port":
            return np.array(self.v[PORT], dtype=np.float64)
        if role == "starboard":
            return np.array(self.v[STARBOARD], dtype=np.float64)
        raise ConfigError("role", role, "must be 'port' or 'starboard'")

    @property
    def speeds(self) -> tuple[float, float]:
        """Commanded speeds (port, starboard) [m/s]."""
        return (float(math.hypot(self.v[0], self.v[1])), float(math.hypot(self.v[2], self.v[3])))


_new = object.__new__


def make_result(
    v: FloatArray,
    merger: str,
    backend: str,
    active: tuple[str, ...],
    saturated: bool,
    fallbacks: tuple[FallbackEvent, ...],
    residuals: dict[str, float],
) -> MergeResult:
    """The same object as ``MergeResult(v, merger, backend, ...)``, built faster.

    The frozen dataclass's ``__init__`` sets each field through
    ``object.__setattr__``; the mergers' hot path fills the instance dict at once.
    """
    res: MergeResult = _new(MergeResult)
    res.__dict__.update(
        v=v,
        merger=merger,
        backend=backend,
        active=active,
        saturated=saturated,
        fallbacks=fallbacks,
        residuals=residuals,
    )
    return res


def sample_hierarchy(target: float, gap: float) -> list[TaskEvaluation]:
    """Three evaluated tasks for the mergers' start-up checks (probes and warm-ups).

    An upper bound on a gap of ``gap`` [m] (violated when negative), a turn,
    and a barycenter pair asking for (``target``, -0.8 ``target``) [m/s]
    (beyond the speed bound when large).
    """
    return [
        TaskEvaluation("gap", TaskKind.UPPER, (0.0,), ((-0.6, 0.8, 0.6, -0.8),), (gap,), (True,)),
        TaskEvaluation(
            "turn", TaskKind.EQUALITY, (0.0,), ((0.1, 0.7, -0.1, -0.7),), (0.2,), (False,)
        ),
        TaskEvaluation(
            "pair",
            TaskKind.EQUALITY,
            (0.0, 0.0),
            ((0.5, 0.0, 0.5, 0.0), (0.0, 0.5, 0.0, 0.5)),
            (target, -0.8 * target),
            (False, False),
        ),
    ]


class Merger(Protocol):
    """Interface shared by NSB and HQP."""

    name: str

    def merge(
        self, tasks: Sequence[Task], p: object, limits: VelocityLimits | None = None
    ) -> MergeResult:
        """Merge ``tasks`` (highest priority first) at stacked positions ``p`` [m]."""
        ...


def evaluate_tasks(tasks: Sequence[Task], p: object) -> list[TaskEvaluation]:
    """Evaluate a priority list at ``p`` [m] after validating ``p`` once.

    Raises:
        StateError: if ``p`` is not 4 finite coordinates.
        ConfigError: if two tasks share a name.
    """
    q = as_vec4(p)
    names = {t.name for t in tasks}
    if len(names) != len(tasks):
        raise ConfigError("tasks", [t.name for t in tasks], "task names must be unique")
    return [t.evaluate_at(q) for t in tasks]


def zero_velocity() -> FloatArray:
    """The always-safe command: both vessels stop."""
    return np.zeros(4)
