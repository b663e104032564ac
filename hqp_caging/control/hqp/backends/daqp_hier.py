"""DAQP's native hierarchical mode: the whole stack in one call.

DAQP (Arnström, Bemporad, Axehill, 2022) solves prioritised least-squares
problems with its dual active-set method when given ``break_points``: level 0
(hard constraints) is kept exactly, each later level is softened and its
optimal slack frozen before the next level is treated, and with ``H = None``
the remaining freedom goes to the least-norm solution: exactly the
lexicographic problem of :mod:`hqp_caging.control.hqp.problem`.

Pitfalls handled here (DESIGN.md, and measured on the benchmark set):

* ``f`` must be ``None`` (not zeros) with ``H = None``, otherwise the problem
  is read as an LP;
* ``rho_soft`` (the proximal weight of the soft levels) below 1e-7 makes DAQP
  return wrong answers on saturated problems; 1e-5 keeps the solution within
  about 1e-6 m/s of the reference;
* when the rows that are active at the answer are linearly dependent across
  levels (e.g. collision, cross and orientation all lie in the 2-D space of
  relative motion), DAQP's hierarchical bookkeeping can stop before the last
  level and return a velocity that is feasible but not lexicographically
  optimal (up to 0.4 m/s off on the benchmark set). The solver therefore
  checks the active rows at its answer and raises :class:`SolverError` when
  they are dependent, so the merger falls back to a sequential backend.
"""

from __future__ import annotations

import functools
import importlib.util
import math
from typing import Any

import numpy as np

from hqp_caging._types import FloatArray, IntArray
from hqp_caging.control.hqp.backends.registry import BackendSpec, register_backend
from hqp_caging.control.hqp.problem import HierarchicalProblem
from hqp_caging.control.hqp.solver import HierarchySolution
from hqp_caging.control.linalg import RowBasis
from hqp_caging.errors import SolverError

__all__ = ["DaqpHierarchicalSolver"]

_SOFT = 8  # DAQP sense flag: soft constraint
_HARD = 0
_ACTIVE_TOL = 1e-7


@functools.lru_cache(maxsize=256)
def _sense(n_hard: int, sizes: tuple[int, ...]) -> tuple[IntArray, IntArray]:
    sense = np.full(n_hard + sum(sizes), _SOFT, dtype=np.int32)
    sense[:n_hard] = _HARD
    breaks = np.cumsum((n_hard, *sizes), dtype=np.int64).astype(np.int32)
    return sense, breaks


def dependent_active_rows(problem: HierarchicalProblem, v: FloatArray) -> bool:
    """True when the task rows active at ``v`` are linearly dependent.

    Active rows: every equality row, and every set-based row at or past its
    bound. This is the configuration in which DAQP's hierarchical mode has
    been seen to skip a level.
    """
    active = problem.task_status(v, _ACTIVE_TOL).rows
    if len(active) > 4:
        return True
    if len(active) < 2:
        return False
    basis = RowBasis()
    basis.add(active)
    return basis.rank < len(active)


class DaqpHierarchicalSolver:
    """Solve a :class:`HierarchicalProblem` with one call to ``daqp.solve``.

    Args:
        primal_tol: DAQP primal feasibility tolerance.
        rho_soft: DAQP's proximal weight of soft constraints (see module doc).
        guard: raise SolverError when the active rows are dependent (see module doc).
    """

    name = "daqp-hier"
    supports_cone = False

    def __init__(
        self, primal_tol: float = 1e-8, rho_soft: float = 1e-5, guard: bool = True
    ) -> None:
        import daqp

        self._daqp: Any = daqp
        self.primal_tol = primal_tol
        self.rho_soft = rho_soft
        self.guard = guard

    def solve(self, problem: HierarchicalProblem) -> HierarchySolution:
        """Solve the stack; raises SolverError on a bad exit flag or a suspect answer."""
        if problem.cone:
            raise SolverError(self.name, "the exact speed cone is not supported")
        sense, breaks = _sense(problem.n_hard, tuple(e - s for _, _, s, e in problem.spans))
        try:
            x, _, exitflag, _ = self._daqp.solve(
                None,
                None,
                problem.M,
                problem.ub.copy(),
                problem.lb.copy(),
                sense.copy(),
                breaks.copy(),
                primal_tol=self.primal_tol,
                rho_soft=self.rho_soft,
            )
        except Exception as exc:
            raise SolverError(self.name, f"{type(exc).__name__}: {exc}") from exc
        if exitflag < 1:
            raise SolverError(self.name, f"exit flag {exitflag}")
        v = np.asarray(x, dtype=np.float64)
        if v.shape != (4,) or not all(map(math.isfinite, v.tolist())):
            raise SolverError(self.name, "non-finite solution")
        # Hard bounds are checked by the merger for every backend.
        if self.guard and dependent_active_rows(problem, v):
            raise SolverError(
                self.name, "active rows dependent across levels (level may be skipped)"
            )
        return HierarchySolution(v=v, backend=self.name, qp_calls=1)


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
