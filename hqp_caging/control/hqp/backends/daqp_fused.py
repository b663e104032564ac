"""The HQP default's whole merge in one compiled call: stack, DAQP, statuses, checks.

On this project's stacks (4 variables, 20-40 rows) the Python work around
DAQP's call (building :class:`~hqp_caging.control.hqp.problem.HierarchicalProblem`,
each row's status, the dependent-rows test, the hard check, the result)
outweighs the solve (docs/solvers.md). :class:`FusedDaqpMerge` hands the task
rows to one numba kernel (:mod:`hqp_caging.control.hqp.backends._daqp_kernel`)
that writes the stack into preallocated buffers, calls DAQP's C entry point
``daqp_quadprog`` by name (with the settings of
:class:`~hqp_caging.control.hqp.backends.daqp_c.DaqpDirect`) and evaluates the
answer with the same operations as the Python path, so that a merge answers
the same bit for bit (a probe at start-up and the tests check it).

Whenever the answer cannot be taken as it is (DAQP's exit flag, a non-finite
solution, dependent active rows, a hard bound exceeded, input that is not
4-entry rows with one target each), :meth:`FusedDaqpMerge.merge` returns None
and the merger takes the Python path from the start, which then does exactly
what it would have done alone. All-zero task rows are left out of DAQP's
stack as the Python path leaves them out.

Used only when numba imports, DAQP's direct call is verified
(:class:`DaqpDirect`), DAQP's symbols can be made visible to numba's linker
and the probe agrees; otherwise the merger keeps the Python path. The kernel
is compiled once and cached by numba next to its source (``cache=True``); a
later process loads it. An instance is not thread-safe (its buffers are
shared between calls).
"""

from __future__ import annotations

import logging
import math
import struct
from collections.abc import Sequence
from itertools import compress
from typing import Any

import numpy as np

from hqp_caging.control.hqp.backends.daqp_c import DaqpDirect
from hqp_caging.control.hqp.packing import pack_tasks
from hqp_caging.control.hqp.problem import _polygon, build_problem
from hqp_caging.control.merger import MergeResult, VelocityLimits, make_result
from hqp_caging.control.tasks.task import TaskEvaluation, TaskKind

__all__ = ["FusedDaqpMerge"]

log = logging.getLogger(__name__)

_TOL = 1e-7  # the Python path's activity / saturation tolerance
_hypot = math.hypot


class FusedDaqpMerge:
    """The stack, DAQP's call and the checks of a ``daqp-hier`` merge in one kernel.

    Args:
        direct: a verified direct DAQP call (its settings are used).
        backend: the backend name put in the results.
        merger: the merger name put in the results.

    Attributes:
        available: False when numba, the linker step or the start-up probe
            failed (then :meth:`merge` must not be called).
        solver_s: DAQP's own setup + solve time in the latest merge [s].
    """

    def __init__(self, direct: DaqpDirect, backend: str = "daqp-hier", merger: str = "hqp") -> None:
        self.available = False
        self.backend = backend
        self.merger = merger
        self.solver_s = 0.0
        self._direct = direct
        self._v_max = math.nan  # the polygon whose normals fin holds
        self._sides = 0
        self._offset = 0.0
        self._fin = np.zeros(512)
        self._fin_view = self._fin.data
        self._fws = np.zeros(1024)
        self._packers: dict[int, Any] = {}
        try:
            self._kernel, self._out_head, words, self._int_word = self._load()
            self._mem = np.zeros(self._int_word + 256, dtype=np.int64)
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

    def _grow(self) -> None:
        """Twice the workspace and the struct / integer buffer (a stack larger than before)."""
        self._fws = np.zeros(2 * self._fws.size)
        mem = np.zeros(2 * self._mem.size, dtype=np.int64)
        mem[: self._int_word] = self._mem[: self._int_word]
        self._mem = mem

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
        fws = self._fws
        code = self._kernel(self._fin, fws, self._mem, size)
        while code == 6:  # a larger stack than before
            self._grow()
            fws = self._fws
            code = self._kernel(self._fin, fws, self._mem, size)
        if code != 0 and code != 7:
            return None
        nt = len(names)
        head = self._out_head
        out = fws[: head + 2 * nt].tolist()
        saturated = False
        if code == 7:
            # hard_status's arithmetic on the kernel's polygon support and backward excess.
            top = max(_hypot(out[0], out[1]), _hypot(out[2], out[3]))
            worst = max(top - v_max, 0.0)
            if top >= offset - _TOL:
                speed = out[5] - offset
                worst = max(worst, speed)
                saturated = speed >= -_TOL
            if out[6] > worst:
                worst = out[6]
            if not worst <= hard_tolerance:
                return None
        self.solver_s = out[7]
        return make_result(
            fws[:4].copy(),
            self.merger,
            self.backend,
            tuple(compress(names, out[head + nt :])),
            saturated,
            (),
            dict(zip(names, out[head : head + nt], strict=False)),  # the lengths match
        )

    def _probe(self) -> bool:
        """Two stacks (one saturated) merged here and by the Python path: the same, bit for bit."""
        from hqp_caging.control.hqp.backends.daqp_hier import sense_and_breaks

        for target, saturates in ((5.0, True), (0.5, False)):
            evaluations = [
                TaskEvaluation(
                    "pair",
                    TaskKind.EQUALITY,
                    (0.0, 0.0),
                    ((1.0, 0.0, 1.0, 0.0), (0.0, 1.0, 0.0, 1.0)),
                    (target, -0.8 * target),
                    (False, False),
                ),
                TaskEvaluation(
                    "gap", TaskKind.UPPER, (0.0,), ((1.0, 0.0, -1.0, 0.0),), (0.5,), (False,)
                ),
                TaskEvaluation(
                    "spread", TaskKind.LOWER, (0.0,), ((0.0, 1.0, 0.0, -1.0),), (-0.25,), (False,)
                ),
            ]
            limits = VelocityLimits(v_max=1.4, backward_axis=0.3, backward_tolerance=2.0)
            out = self.merge(evaluations, limits, 16, 1e-6)
            problem = build_problem(evaluations, limits)
            assert problem.packed is not None
            sense, breaks = sense_and_breaks(problem)
            ref = self._direct.solve_packed(problem.packed, problem.M.shape[0], 4, sense, breaks)
            if out is None or ref is None:
                log.info("fused DAQP merge: probe not solved, using the Python path")
                return False
            v, _ = ref
            status = problem.task_status(v)
            excess, saturated = problem.hard_status(v)
            if not (
                out.v.tobytes() == v.tobytes()
                and out.active == status.active
                and list(out.residuals.items()) == list(status.residuals.items())
                and out.saturated is saturated is saturates
                and excess <= 1e-6
            ):
                log.info("fused DAQP merge differs from the Python path on the probe, not used")
                return False
        return True
