"""DAQP's native hierarchical mode: the whole stack in one call.

DAQP (Arnström, Bemporad, Axehill, 2022) solves prioritised least-squares
problems with its dual active-set method when given ``break_points``: level 0
(hard constraints) is kept exactly, each later level is softened and its
optimal slack frozen before the next level is treated, and with ``H = None``
the remaining freedom goes to the least-norm solution: exactly the
lexicographic problem of :mod:`hqp_caging.control.hqp.problem`.

Pitfalls handled here:

* ``f`` must be ``None`` (not zeros) with ``H = None``, otherwise the problem
  is read as an LP;
* ``rho_soft`` (the proximal weight of the soft levels) below 1e-7 makes DAQP
  return wrong answers on saturated problems; 1e-5 keeps the solution within
  about 1e-6 m/s of the reference;
* when the rows that are active at the answer are linearly dependent across
  levels (e.g. collision, cross and orientation all lie in the 2-D space of
  relative motion, or more than four rows are active), DAQP's hierarchical
  bookkeeping can stop before the last level and return a velocity that is
  feasible but not lexicographically optimal. The solver checks the active
  rows at its answer; when they are dependent it solves the same stack again
  level by level (:class:`~hqp_caging.control.hqp.lexicographic.LexicographicSolver`
  with DAQP on each level QP), where every level's rows are reduced to the
  free space left by the levels above (an orthonormal null-space basis, rank
  revealing), so that no level QP sees a dependent row. Both paths run DAQP:
  the answer never depends on another package.
"""

from __future__ import annotations

import functools
import importlib.util
import math
import time
from typing import Any

import numpy as np

from hqp_caging._types import FloatArray, IntArray
from hqp_caging.control.hqp.backends.daqp_c import DaqpDirect
from hqp_caging.control.hqp.backends.daqp_fused import FusedDaqpMerge
from hqp_caging.control.hqp.backends.registry import BackendSpec, register_backend
from hqp_caging.control.hqp.lexicographic import LAYOUT_ROWS, BareCall, LexicographicSolver
from hqp_caging.control.hqp.problem import HierarchicalProblem
from hqp_caging.control.hqp.solver import HierarchySolution, LevelQP
from hqp_caging.control.linalg import Vec, extend_basis
from hqp_caging.errors import SolverError

__all__ = [
    "DaqpHierarchicalSolver",
    "DaqpLevelSolver",
    "dependent_active_rows",
    "sense_and_breaks",
    "without_zero_rows",
]

_SOFT = 8  # DAQP sense flag: soft constraint
_HARD = 0
_ACTIVE_TOL = 1e-7
_ZERO_ROW = (0.0, 0.0, 0.0, 0.0)


@functools.lru_cache(maxsize=256)
def _sense(n_hard: int, sizes: tuple[int, ...]) -> tuple[IntArray, IntArray]:
    sense = np.full(n_hard + sum(sizes), _SOFT, dtype=np.int32)
    sense[:n_hard] = _HARD
    breaks = np.cumsum((n_hard, *sizes), dtype=np.int64).astype(np.int32)
    return sense, breaks


def sense_and_breaks(problem: HierarchicalProblem) -> tuple[IntArray, IntArray]:
    """DAQP's constraint senses and level break points for ``problem`` (shared, cached)."""
    return _sense(problem.n_hard, problem.level_sizes)


def without_zero_rows(
    problem: HierarchicalProblem,
) -> tuple[FloatArray, FloatArray, FloatArray, IntArray, IntArray]:
    """``(M, ub, lb, sense, breaks)`` for DAQP with the all-zero task rows left out.

    A zero row constrains nothing: leaving it out does not change the
    lexicographic problem, and keeps DAQP from seeing a degenerate row. A
    level left with no row is dropped from the break points.
    """
    keep = [True] * problem.n_hard
    sizes: list[int] = []
    for _, _, start, stop in problem.spans:
        size = 0
        for row, _, _ in problem.bounds[start:stop]:
            nonzero = row != _ZERO_ROW
            keep.append(nonzero)
            size += nonzero
        if size:
            sizes.append(size)
    mask = np.array(keep, dtype=bool)
    sense, breaks = _sense(problem.n_hard, tuple(sizes))
    return problem.M[mask], problem.ub[mask], problem.lb[mask], sense, breaks


def dependent_active_rows(problem: HierarchicalProblem, v: FloatArray) -> bool:
    """True when the task rows active at ``v`` are linearly dependent.

    Active rows: every equality row, and every set-based row at or past its
    bound. This is the configuration in which DAQP's hierarchical mode can
    skip a level. A zero row (a task that asks nothing) constrains nothing and
    is not counted; the solver does not pass it to DAQP
    (:func:`without_zero_rows`).
    """
    active = problem.task_status(v, _ACTIVE_TOL).rows
    if problem.has_zero_row:
        active = [r for r in active if r != _ZERO_ROW]
    if len(active) > 4:
        return True
    if len(active) < 2:
        return False
    basis: list[Vec] = []
    extend_basis(basis, active)
    return len(basis) < len(active)


class DaqpLevelSolver:
    """One level QP ``min 1/2 x'Px + q'x  s.t.  G x <= h`` with ``daqp.solve``.

    Args:
        settings: keyword settings of ``daqp.solve`` (default: primal and dual
            tolerances 1e-9).
    """

    name = "daqp"
    supports_cone = False
    #: The compiled level loop writes each QP as ``P, q, G, h`` (see :meth:`bare_call`).
    native_layout = LAYOUT_ROWS

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        import daqp

        self._daqp: Any = daqp
        self.settings: dict[str, Any] = dict(
            {"primal_tol": 1e-9, "dual_tol": 1e-9} if settings is None else settings
        )

    def bare_call(self, P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray) -> BareCall:
        """``daqp.solve`` on one QP shape of the compiled level loop's workspace.

        The arguments :meth:`solve` passes (rows one-sided: lower bounds
        -1e30, senses 0), built once per shape.
        """
        m = h.shape[0]
        lower = np.full(m, -1e30)
        sense = np.zeros(m, dtype=np.intc)
        return BareCall(self._daqp.solve, (P, q, G, h, lower, sense), self.settings, self._result)

    def _result(self, out: Any) -> FloatArray:
        x, _, exitflag, _ = out
        if exitflag <= 0:
            raise SolverError(self.name, f"exit flag {exitflag}")
        return np.ascontiguousarray(x, dtype=np.float64)

    def solve(self, qp: LevelQP) -> FloatArray:
        """Return the minimiser; raises SolverError on a bad exit flag."""
        if qp.cones:
            raise SolverError(self.name, "second-order cones are not supported")
        m = qp.G.shape[0]
        A = qp.G if m else np.zeros((0, qp.q.size))
        h = qp.h if m else np.zeros(0)
        lower = np.full(m, -1e30)
        sense = np.zeros(m, dtype=np.intc)
        x, _, exitflag, _ = self._daqp.solve(qp.P, qp.q, A, h, lower, sense, **self.settings)
        if exitflag <= 0:
            raise SolverError(self.name, f"exit flag {exitflag}")
        return np.asarray(x, dtype=np.float64)


class DaqpHierarchicalSolver:
    """Solve a :class:`HierarchicalProblem` with one call to ``daqp.solve`` (see module doc).

    Args:
        primal_tol: DAQP primal feasibility tolerance.
        rho_soft: DAQP's proximal weight of soft constraints (see module doc).
        guard: check the active rows at the answer and solve level by level
            when they are dependent (see module doc); without it the
            one-call answer is returned as it is.
        fused: let the merger run its whole merge in one compiled call
            (:mod:`~hqp_caging.control.hqp.backends.daqp_fused`; same answers)
            when numba and DAQP's direct call are available.
    """

    name = "daqp-hier"
    supports_cone = False

    def __init__(
        self,
        primal_tol: float = 1e-8,
        rho_soft: float = 1e-5,
        guard: bool = True,
        fused: bool = True,
    ) -> None:
        import daqp

        self._daqp: Any = daqp
        self.primal_tol = primal_tol
        self.rho_soft = rho_soft
        self.guard = guard
        direct = DaqpDirect(primal_tol, rho_soft)
        #: The same C call as ``daqp.solve`` without its Python wrapper (None
        #: when the installed daqp's layout is not verified).
        self.direct: DaqpDirect | None = direct if direct.available else None
        # The Python level loop: the guard's answers stay those of numpy's
        # products and SVD (the compiled loop agrees to round-off only).
        self._sequential = LexicographicSolver(DaqpLevelSolver(), name=self.name, compiled=False)
        self._fuse = fused and guard and self.direct is not None
        self._fused: FusedDaqpMerge | None = None

    @property
    def fused(self) -> FusedDaqpMerge | None:
        """The one-call merge of this backend (None when unavailable or not wanted).

        Built on first use: it imports numba and loads (or, on a fresh
        install, compiles) its kernel.
        """
        if self._fuse and self._fused is None:
            assert self.direct is not None
            fused = FusedDaqpMerge(self.direct, backend=self.name)
            if fused.available:
                self._fused = fused
            else:
                self._fuse = False
        return self._fused

    def solve(self, problem: HierarchicalProblem) -> HierarchySolution:
        """Solve the stack; raises SolverError on a bad exit flag or a suspect answer."""
        if problem.cone:
            raise SolverError(self.name, "the exact speed cone is not supported")
        packed = None
        if problem.has_zero_row:
            M, ub, lb, sense, breaks = without_zero_rows(problem)
        else:
            M, ub, lb = problem.M, problem.ub, problem.lb
            sense, breaks = sense_and_breaks(problem)
            packed = problem.packed
        # DAQP reads its arrays without writing them (a test checks it), so
        # the cached sense and break-point arrays are passed as they are.
        t0 = time.perf_counter()
        try:
            direct = self.direct
            if direct is None:
                out = None
            elif packed is not None:
                out = direct.solve_packed(packed, M.shape[0], 4, sense, breaks)
            else:
                out = direct.solve(M, ub, lb, sense, breaks)
            if out is not None:
                v, exitflag = out
            else:
                x, _, exitflag, _ = self._daqp.solve(
                    None,
                    None,
                    M,
                    ub,
                    lb,
                    sense,
                    breaks,
                    primal_tol=self.primal_tol,
                    rho_soft=self.rho_soft,
                )
                v = np.asarray(x, dtype=np.float64)
        except Exception as exc:
            raise SolverError(self.name, f"{type(exc).__name__}: {exc}") from exc
        spent = time.perf_counter() - t0
        if exitflag < 1:
            raise SolverError(self.name, f"exit flag {exitflag}")
        if v.shape != (4,) or not all(map(math.isfinite, v.tolist())):
            raise SolverError(self.name, "non-finite solution")
        # Hard bounds are checked by the merger for every backend.
        if self.guard and dependent_active_rows(problem, v):
            seq = self._sequential.solve(problem)
            return HierarchySolution(
                v=seq.v,
                backend=self.name,
                qp_calls=1 + seq.qp_calls,
                solver_s=spent + seq.solver_s,
            )
        return HierarchySolution(v, self.name, 1, spent)


def _installed() -> bool:
    return importlib.util.find_spec("daqp") is not None


register_backend(
    BackendSpec(
        name="daqp-hier",
        factory=DaqpHierarchicalSolver,
        installed=_installed,
        description="DAQP native hierarchical mode, whole stack in one call, guarded",
    )
)
