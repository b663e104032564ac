"""The one-pass merges' input: the limits and the evaluated tasks as one list of floats.

Both compiled one-pass merges (:mod:`~hqp_caging.control.hqp.backends.daqp_fused`,
:mod:`~hqp_caging.control.hqp.lex_fused`) read the same layout: a header of
eight words (the task count; 1 and the no-backward row's (-cos, -sin) of the
axis and its tolerance [m/s], or four zeros without it; the hard tolerance
[m/s]; the speed polygon's offset [m/s]; its side count), then per task its
kind code (0 equality, 1 upper, 2 lower), its row count, its rows (four
words each) and its targets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hqp_caging.control.merger import VelocityLimits
from hqp_caging.control.tasks.task import TaskEvaluation, TaskKind

__all__ = ["pack_tasks"]

_EQUALITY = TaskKind.EQUALITY
_UPPER = TaskKind.UPPER
_cos = math.cos
_sin = math.sin


def pack_tasks(
    evaluations: Sequence[TaskEvaluation],
    limits: VelocityLimits,
    hard_tolerance: float,
    offset: float,
    sides: int,
) -> tuple[list[float], list[str]]:
    """The words of ``evaluations`` under ``limits`` (see the module doc).

    ``hard_tolerance`` [m/s], ``offset`` [m/s] and ``sides`` describe the
    merge's hard check and speed polygon. Returns the words and the tasks'
    names in priority order (a plain tuple: this runs in every merge).
    """
    axis = limits.backward_axis
    if axis is None:
        data: list[float] = [len(evaluations), 0.0, 0.0, 0.0, 0.0, hard_tolerance, offset, sides]
    else:
        data = [
            len(evaluations),
            1.0,
            -_cos(axis),
            -_sin(axis),
            limits.backward_tolerance,
            hard_tolerance,
            offset,
            sides,
        ]
    names: list[str] = []
    append = names.append
    for name, kind, _, rows, tgt, _ in evaluations:
        append(name)
        # the kernel's kind codes (an Enum's hash is computed in Python: no dict)
        data += (0.0 if kind is _EQUALITY else (1.0 if kind is _UPPER else 2.0), len(rows))
        for row in rows:
            data += row
        data += tgt
    return data, names
