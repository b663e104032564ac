"""DAQP's native hierarchical mode: the whole stack in one call.

DAQP (Arnström, Bemporad, Axehill, 2022) solves prioritised least-squares
problems with its dual active-set method when given ``break_points``: level 0
(hard constraints) is kept exactly, each later level is softened and its
optimal slack frozen before the next level is treated, and with ``H = None``
the remaining freedom goes to the least-norm solution, exactly the
lexicographic problem of :mod:`hqp_caging.hqp.problem`.

Pitfalls handled here (DESIGN.md): ``f`` must be ``None`` (not zeros) with
``H = None``, otherwise the problem is read as an LP; rows of a level that
repeat a row of a higher level have been seen to make DAQP skip lower levels,
so the answer is always checked for feasibility and, in the tests and the
benchmark, against the reference.
"""

from __future__ import annotations

import importlib.util

import numpy as np

from hqp_caging.errors import SolverError
from hqp_caging.hqp.backends.registry import BackendSpec, register_backend
from hqp_caging.hqp.problem import HierarchicalProblem
from hqp_caging.hqp.solver import HierarchySolution

__all__ = ["DaqpHierarchicalSolver"]

_SOFT = 8  # DAQP sense flag: soft constraint
_HARD = 0
_FEAS_TOL = 1e-7
_BIG = 1e30  # DAQP's infinity for one-sided rows


class DaqpHierarchicalSolver:
    """Solve a :class:`HierarchicalProblem` with one call to ``daqp.solve``.

    Args:
        primal_tol: DAQP primal feasibility tolerance.
        rho_soft: DAQP's weight of the slack perturbation between levels.

    """

    name = "daqp-hier"
    supports_cone = False

    def __init__(self, primal_tol: float = 1e-10, rho_soft: float = 1e-9) -> None:
        import daqp

        self._daqp = daqp
        self.primal_tol = primal_tol
        self.rho_soft = rho_soft

    def solve(self, problem: HierarchicalProblem) -> HierarchySolution:
        """Solve the stack; raises SolverError on a bad exit flag or an infeasible answer."""
        if problem.cone:
            raise SolverError(self.name, "the exact speed cone is not supported")
        blocks = [problem.G]
        upper = [problem.h]
        lower = [np.full(problem.h.shape, -_BIG)]
        sense = [np.full(problem.h.shape, _HARD, dtype=np.int32)]
        breaks = [problem.G.shape[0]]
        for lev in problem.levels:
            blocks.append(lev.A)
            up = np.where(np.isfinite(lev.upper), lev.upper, _BIG)
            lo = np.where(np.isfinite(lev.lower), lev.lower, -_BIG)
            upper.append(up)
            lower.append(lo)
            sense.append(np.full(lev.A.shape[0], _SOFT, dtype=np.int32))
            breaks.append(breaks[-1] + lev.A.shape[0])
        A = np.ascontiguousarray(np.vstack(blocks))
        bu = np.ascontiguousarray(np.concatenate(upper))
        bl = np.ascontiguousarray(np.concatenate(lower))
        sn = np.ascontiguousarray(np.concatenate(sense))
        bp = np.asarray(breaks, dtype=np.int32)
        try:
            x, _, exitflag, _ = self._daqp.solve(
                None,
                None,
                A,
                bu,
                bl,
                sn,
                bp,
                primal_tol=self.primal_tol,
                rho_soft=self.rho_soft,
            )
        except Exception as exc:
            raise SolverError(self.name, f"{type(exc).__name__}: {exc}") from exc
        if exitflag < 1:
            raise SolverError(self.name, f"exit flag {exitflag}")
        v = np.asarray(x, dtype=np.float64)
        if v.shape != (4,) or not np.all(np.isfinite(v)):
            raise SolverError(self.name, "non-finite solution")
        worst = problem.hard_violation(v)
        if worst > _FEAS_TOL:
            raise SolverError(self.name, f"hard constraint violated by {worst:.2e}")
        return HierarchySolution(v=v, backend=self.name, qp_calls=1)


def _installed() -> bool:
    return importlib.util.find_spec("daqp") is not None


register_backend(
    BackendSpec(
        name="daqp-hier",
        factory=DaqpHierarchicalSolver,
        installed=_installed,
        description="DAQP native hierarchical mode, the whole stack in one call",
    )
)
