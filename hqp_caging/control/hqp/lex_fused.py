"""A sequential backend's whole merge with its level loop compiled: stack, levels, statuses.

Around the level QPs of a sequential backend
(:class:`~hqp_caging.control.hqp.lexicographic.LexicographicSolver`) the
merger's Python path builds a
:class:`~hqp_caging.control.hqp.problem.HierarchicalProblem` and then
evaluates the answer (each task's status and residual, the hard check): on
this project's stacks work of the order of the solves. :class:`FusedLexMerge`
packs the task rows into one float buffer (the input format of the fused
DAQP merge, :mod:`~hqp_caging.control.hqp.backends._daqp_kernel`) and the
compiled level loop (:func:`~hqp_caging.control.hqp._lex_kernel.lex_begin_packed`)
writes the stack as :func:`~hqp_caging.control.hqp.problem.build_problem`
does, runs the levels (Python makes only the solver's bare calls) and
evaluates the answer with the operations of
:meth:`~hqp_caging.control.hqp.problem.HierarchicalProblem.task_status` and
``hard_status``. So a merge answers as the merger's Python path on the same
backend does, bit for bit (the tests compare them field by field).

Whenever that answer would not be taken as it is (a solver failure, a hard
bound exceeded, input that is not 4-entry rows with one target each),
:meth:`FusedLexMerge.merge` returns None and the merger takes its Python
path from the start, which then does what it does alone (fallbacks with
their reasons). An instance is not thread-safe (its buffers are shared).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from itertools import compress
from typing import TYPE_CHECKING, Any

import numpy as np

from hqp_caging.control.hqp.packing import pack_tasks
from hqp_caging.control.hqp.problem import DEFAULT_REGULARIZATION, _polygon
from hqp_caging.control.merger import MergeResult, VelocityLimits, make_result
from hqp_caging.control.tasks.task import TaskEvaluation
from hqp_caging.errors import SolverError

if TYPE_CHECKING:
    from hqp_caging.control.hqp.lexicographic import LexicographicSolver

__all__ = ["FusedLexMerge"]

_TOL = 1e-7  # hard_status's saturation tolerance
_hypot = math.hypot
_NO_X = np.zeros(0)  # the first step's (unused) solution


class FusedLexMerge:
    """The stack, the level loop and the checks of a sequential backend's merge.

    Args:
        solver: the sequential backend (its level solver, workspace and name).
        kernel: the compiled level loop's module
            (:mod:`hqp_caging.control.hqp._lex_kernel`).
        merger: the merger name put in the results.

    Attributes:
        regularization: Tikhonov weight of the level QPs (the merger's).
        solver_s: time spent in the level solver's calls in the latest merge [s].
        qp_calls: level QPs solved in the latest merge.
    """

    def __init__(self, solver: LexicographicSolver, kernel: Any, merger: str = "hqp") -> None:
        self.solver = solver
        self.merger = merger
        self.regularization = DEFAULT_REGULARIZATION
        self.solver_s = 0.0
        self.qp_calls = 0
        self._kernel = kernel
        self._v_max = math.nan  # the polygon whose normals fin holds
        self._sides = 0
        self._offset = 0.0
        self._fin = np.zeros(512)
        self._fin_view = self._fin.data
        self._packers: dict[int, Any] = {}
        self._spans: list[tuple[str]] = []

    def _set_polygon(self, v_max: float, sides: int, size: int = 0) -> None:
        """Room for ``size`` input entries, and the polygon's normals at the input's end."""
        fin = self._fin
        if size + 2 * sides > fin.size:
            fin = self._fin = np.zeros(2 * (size + 2 * sides) + 64)
            self._fin_view = fin.data
        _, normals, offset = _polygon(v_max, sides)
        fin[fin.size - 2 * sides :] = [c for xy in normals for c in xy]
        self._v_max = v_max
        self._sides = sides
        self._offset = offset

    def merge(
        self,
        evaluations: Sequence[TaskEvaluation],
        limits: VelocityLimits,
        sides: int,
        hard_tolerance: float,
    ) -> MergeResult | None:
        """The merge's result with a ``sides``-gon speed bound, or None (take the Python path).

        ``hard_tolerance`` [m/s]: how far a hard bound may be exceeded (more
        gives None: the Python path rejects the answer and falls back).
        """
        v_max = limits.v_max
        if v_max != self._v_max or sides != self._sides:
            self._set_polygon(v_max, sides)
        offset = self._offset
        data, names = pack_tasks(evaluations, limits, hard_tolerance, offset, sides)
        counts = [len(e.rows) for e in evaluations]
        total = sum(counts)
        widest = max(counts, default=0)
        size = len(data)
        if size + 2 * sides > self._fin.size:
            self._set_polygon(v_max, sides, size)
        pack = self._packers.get(size)
        if pack is None:
            pack = self._packers[size] = struct.Struct(f"{size}d").pack_into
        try:
            pack(self._fin_view, 0, *data)
        except struct.error:  # an entry that is not a number
            return None
        solver = self.solver
        nt = len(names)
        rows_needed = 2 * sides + 2 + total
        cap = solver._cap
        if rows_needed > cap[0] or widest > cap[1] or nt > cap[2]:
            solver._allocate(rows_needed, widest, nt)
        kern = self._kernel
        ws = solver._ws
        ws[kern.F_MU] = self.regularization
        iws = solver._iws
        if kern.lex_begin_packed(self._fin, ws, iws, size) != 0:
            return None
        code = kern.lex_step(ws, iws, _NO_X)
        spans = self._spans
        if len(spans) != nt:
            spans = self._spans = [("",)] * nt
        try:
            v, spent, calls = solver._run(code, kern, spans)
        except SolverError:
            return None
        self.solver_s = spent
        self.qp_calls = calls
        at = int(iws[kern.I_OUT])
        out = ws[at : at + 2 + 2 * nt].tolist()
        # hard_status's arithmetic, on the kernel's polygon support and backward excess.
        v0, v1, v2, v3 = v.tolist()
        top = max(_hypot(v0, v1), _hypot(v2, v3))
        worst = max(top - v_max, 0.0)
        saturated = False
        if top >= offset - _TOL:
            speed = out[0] - offset
            worst = max(worst, speed)
            saturated = speed >= -_TOL
        if out[1] > worst:
            worst = out[1]
        if not worst <= hard_tolerance:
            return None
        return make_result(
            v,
            self.merger,
            solver.name,
            tuple(compress(names, out[2 + nt :])),
            saturated,
            (),
            dict(zip(names, out[2 : 2 + nt], strict=False)),  # the lengths match
        )
