"""The HQP default's whole merge in one compiled call: stack, DAQP, statuses, checks.

On the bench's stacks (4 variables, about 38 rows) DAQP solves in a few
microseconds, and building :class:`~hqp_caging.control.hqp.problem.HierarchicalProblem`,
each row's status, the dependent-rows test, the hard check and the result
cost several times that in Python. :class:`FusedDaqpMerge` hands the task
rows to one numba kernel (:mod:`hqp_caging.control.hqp.backends._daqp_kernel`)
that writes the stack into preallocated buffers, calls DAQP's C entry point
``daqp_quadprog`` by name (with the structs and settings of
:class:`~hqp_caging.control.hqp.backends.daqp_c.DaqpDirect`) and evaluates the
answer with the same operations as the Python path, so that a merge answers
the same bit for bit (a probe at start-up and the tests check it).

Whenever the answer cannot be taken as it is (DAQP's exit flag, a non-finite
solution, dependent active rows, an all-zero task row, a hard bound
exceeded), :meth:`FusedDaqpMerge.merge` returns None and the merger takes the
Python path from the start, which then does exactly what it did before.

Used only when numba imports, DAQP's direct call is verified
(:class:`DaqpDirect`), and DAQP's symbols can be made visible to numba's
linker; otherwise the merger keeps the Python path. The kernel is compiled
once and cached by numba next to its source (``cache=True``); a later process
loads it. An instance is not thread-safe (its buffers are shared between calls).
"""

from __future__ import annotations

import logging
import math
import struct
from collections.abc import Sequence
from itertools import compress
from typing import Any, NamedTuple

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.control.hqp.backends.daqp_c import DaqpDirect
from hqp_caging.control.hqp.problem import _polygon, build_problem
from hqp_caging.control.merger import VelocityLimits
from hqp_caging.control.tasks.task import TaskEvaluation, TaskKind

__all__ = ["FusedDaqpMerge", "FusedOutcome"]

log = logging.getLogger(__name__)

_EQUALITY = TaskKind.EQUALITY
_UPPER = TaskKind.UPPER
_TOL = 1e-7  # the Python path's activity / saturation tolerance
_hypot = math.hypot
_cos = math.cos
_sin = math.sin


class FusedOutcome(NamedTuple):
    """What one fused merge found.

    Attributes:
        v: stacked velocity [m/s] (a new array).
        active: names of the tasks with an active row, in priority order.
        saturated: True when a speed-polygon row is active.
        residuals: per task, the norm of its unmet part [units of sigma / s].
        excess: largest hard-bound violation [m/s].
        solver_s: DAQP's own setup + solve time [s].
    """

    v: FloatArray
    active: tuple[str, ...]
    saturated: bool
    residuals: dict[str, float]
    excess: float
    solver_s: float


class FusedDaqpMerge:
    """The stack, DAQP's call and the checks of a ``daqp-hier`` merge in one kernel.

    Args:
        direct: a verified direct DAQP call (its settings are used).

    Attributes:
        available: False when numba, the linker step or the start-up probe
            failed (then :meth:`merge` must not be called).
    """

    def __init__(self, direct: DaqpDirect) -> None:
        self.available = False
        self._direct = direct
        self._fin = np.zeros(0)
        self._fin_view = self._fin.data
        self._key: tuple[float, int] | None = None  # the polygon whose normals fin holds
        self._offset = 0.0
        self._fws = np.zeros(512)
        self._packers: dict[int, Any] = {}
        try:
            self._kernel, self._out_head, words, self._int_word = self._load()
            self._mem = np.zeros(self._int_word + 64, dtype=np.int64)
            self._mem[2 * words] = direct.settings_address
            self.available = self._probe()
        except Exception as exc:  # numba's errors have no common root
            log.info("fused DAQP merge unavailable: %s: %s", type(exc).__name__, exc)
            self.available = False

    @staticmethod
    def _load() -> tuple[Any, int, int, int]:
        import daqp
        import llvmlite.binding as llvm

        llvm.load_library_permanently(daqp.__file__)
        from hqp_caging.control.hqp.backends import _daqp_kernel as kern

        return kern.fused_merge, kern.OUT_HEAD, kern.STRUCT_WORDS, kern.INT_WORD

    def _input(self, size: int, v_max: float, sides: int) -> FloatArray:
        """The input buffer, with room for ``size`` entries and the polygon's normals."""
        fin = self._fin
        if size + 2 * sides > fin.size:
            fin = self._fin = np.zeros(2 * (size + 2 * sides) + 64)
            self._fin_view = fin.data
            self._key = None
        if self._key != (v_max, sides):
            _, normals, offset = _polygon(v_max, sides)
            fin[fin.size - 2 * sides :] = [c for xy in normals for c in xy]
            self._key = (v_max, sides)
            self._offset = offset
        return fin

    def merge(
        self, evaluations: Sequence[TaskEvaluation], limits: VelocityLimits, sides: int
    ) -> FusedOutcome | None:
        """The merge's outcome with a ``sides``-gon speed bound, or None (take the Python path)."""
        v_max = limits.v_max
        if self._key != (v_max, sides):
            self._input(0, v_max, sides)
        offset = self._offset
        axis = limits.backward_axis
        nt = len(evaluations)
        if axis is None:
            data: list[float] = [nt, 0.0, 0.0, 0.0, 0.0, v_max, offset, sides]
        else:
            tol = limits.backward_tolerance
            data = [nt, 1.0, -_cos(axis), -_sin(axis), tol, v_max, offset, sides]
        names: list[str] = []
        mt = 0
        for name, kind, _, rows, tgt, _ in evaluations:
            names.append(name)
            m = len(rows)
            # the kernel's kind codes (an Enum's hash is computed in Python: no dict)
            data += (0.0 if kind is _EQUALITY else (1.0 if kind is _UPPER else 2.0), m)
            for row in rows:
                data += row
            data += tgt
            mt += m
        size = len(data)
        if size != 8 + 2 * nt + 5 * mt:  # a row not of 4 entries, or targets not one per row
            return None
        m = 2 * sides + (0 if axis is None else 2) + mt
        fin = self._fin
        if size + 2 * sides > fin.size:
            fin = self._input(size, v_max, sides)
        fws = self._fws
        if self._out_head + 2 * nt + 6 * m + 96 > fws.size:
            fws = self._fws = np.zeros(2 * (self._out_head + 2 * nt + 6 * m + 96))
        mem = self._mem
        if 2 * (self._int_word + 1) + m + nt + 1 > 2 * mem.size:
            words = self._int_word + m + nt + 64
            mem = np.zeros(words, dtype=np.int64)
            mem[: self._int_word] = self._mem[: self._int_word]
            self._mem = mem
        pack = self._packers.get(size)
        if pack is None:
            pack = self._packers[size] = struct.Struct(f"{size}d").pack_into
        pack(self._fin_view, 0, *data)
        if self._kernel(fin, fws, mem):
            return None
        head_n = self._out_head
        out = fws[: head_n + 2 * nt].tolist()
        v0, v1, v2, v3 = out[:4]
        # hard_status's arithmetic on the kernel's polygon support and backward excess.
        top = max(_hypot(v0, v1), _hypot(v2, v3))
        worst = max(top - v_max, 0.0)
        saturated = False
        if top >= offset - _TOL:
            speed = out[5] - offset
            worst = max(worst, speed)
            saturated = speed >= -_TOL
        if out[6] > worst:
            worst = out[6]
        return FusedOutcome(
            fws[:4].copy(),
            tuple(compress(names, out[head_n + nt :])),
            saturated,
            dict(zip(names, out[head_n : head_n + nt], strict=True)),
            worst,
            out[7],
        )

    def _probe(self) -> bool:
        """One saturated stack merged here and by the Python path: the same answer, bit for bit."""
        evaluations = [
            TaskEvaluation(
                "pair",
                TaskKind.EQUALITY,
                (0.0, 0.0),
                ((1.0, 0.0, 1.0, 0.0), (0.0, 1.0, 0.0, 1.0)),
                (5.0, -4.0),
                (False, False),
            ),
            TaskEvaluation(
                "gap", TaskKind.UPPER, (0.0,), ((1.0, 0.0, -1.0, 0.0),), (0.5,), (False,)
            ),
            TaskEvaluation(
                "spread", TaskKind.LOWER, (0.0,), ((0.0, 1.0, 0.0, -1.0),), (-0.25,), (False,)
            ),
        ]
        limits = VelocityLimits(v_max=1.4, backward_axis=0.3)
        sides = 16
        out = self.merge(evaluations, limits, sides)
        problem = build_problem(evaluations, limits)
        assert problem.packed is not None
        from hqp_caging.control.hqp.backends.daqp_hier import sense_and_breaks

        sense, breaks = sense_and_breaks(problem)
        ref = self._direct.solve_packed(problem.packed, problem.M.shape[0], 4, sense, breaks)
        if out is None or ref is None:
            log.info("fused DAQP merge: probe not solved, using the Python path")
            return False
        v, _ = ref
        status = problem.task_status(v)
        excess, saturated = problem.hard_status(v)
        same = (
            out.v.tobytes() == v.tobytes()
            and out.active == status.active
            and out.residuals == status.residuals
            and out.saturated == saturated
            and saturated
            and out.excess == excess
        )
        if not same:
            log.info("fused DAQP merge differs from the Python path on the probe, not used")
        return same
