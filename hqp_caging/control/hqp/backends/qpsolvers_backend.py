"""Every installed qpsolvers backend, as a level solver with accurate settings.

Settings are chosen for this problem family (n <= 7 variables, dense): OSQP's
default eps = 1e-3 breaks a hard speed bound, so it runs with tight
tolerances and polishing; ProxQP can return a wrong x while reporting success
at its default settings, so it runs at eps_abs = 1e-9 with the duality-gap
check; interior-point solvers get tight gap and feasibility tolerances.
Solvers without an entry here are registered with their defaults and flagged
as not verified.

quadprog and DAQP are called through their own entry points
(``quadprog.solve_qp``, ``daqp.solve``) with the same problem and settings
that qpsolvers would pass; the others through ``qpsolvers.solve_problem``.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from functools import partial
from typing import Any

import numpy as np
import qpsolvers
from scipy import sparse

from hqp_caging._types import FloatArray
from hqp_caging.control.hqp.backends.daqp_hier import DaqpLevelSolver
from hqp_caging.control.hqp.backends.registry import BackendSpec, register_backend
from hqp_caging.control.hqp.lexicographic import (
    LAYOUT_QUADPROG,
    LAYOUT_ROWS,
    BareCall,
    LexicographicSolver,
)
from hqp_caging.control.hqp.solver import HierarchySolver, LevelQP
from hqp_caging.errors import SolverError

__all__ = ["QPSOLVERS_SETTINGS", "QpsolversLevelSolver"]

#: Per-solver keyword arguments passed to ``qpsolvers.solve_problem``.
QPSOLVERS_SETTINGS: dict[str, dict[str, Any]] = {
    "daqp": {"primal_tol": 1e-9, "dual_tol": 1e-9},
    "quadprog": {},
    "osqp": {
        "eps_abs": 1e-7,
        "eps_rel": 1e-7,
        "polishing": True,
        "verbose": False,
        "raise_error": False,
        "polish_refine_iter": 10,
        "max_iter": 100000,
    },
    "proxqp": {
        "eps_abs": 1e-8,
        "eps_rel": 0.0,
        "check_duality_gap": True,
        "eps_duality_gap_abs": 1e-8,
        "eps_duality_gap_rel": 0.0,
        "backend": "dense",
    },
    "piqp": {
        "eps_abs": 1e-9,
        "eps_rel": 1e-9,
        "eps_duality_gap_abs": 1e-9,
        "eps_duality_gap_rel": 1e-9,
    },
    "clarabel": {
        "tol_gap_abs": 1e-9,
        "tol_gap_rel": 1e-9,
        "tol_feas": 1e-9,
        "tol_ktratio": 1e-8,
    },
}


#: Solvers that take sparse matrices (qpsolvers converts and warns otherwise).
_SPARSE_SOLVERS = frozenset({"osqp", "clarabel", "scs", "qpalm", "highs", "kvxopt", "sip"})


#: Solvers whose C library prints to stdout even with verbose off.
_CHATTY_SOLVERS = frozenset({"osqp"})


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence C-level writes to file descriptor 1 for the duration of the block."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class QpsolversLevelSolver:
    """Solve a level QP through ``qpsolvers.solve_problem`` with one named solver.

    Args:
        solver: qpsolvers solver name.
        settings: keyword arguments for the solver (defaults: :data:`QPSOLVERS_SETTINGS`).
    """

    supports_cone = False

    def __init__(self, solver: str, settings: dict[str, Any] | None = None) -> None:
        self.name = solver
        self.solver = solver
        self.settings = dict(QPSOLVERS_SETTINGS.get(solver, {}) if settings is None else settings)
        self._native: DaqpLevelSolver | None = None
        #: How the compiled level loop writes each QP for :meth:`bare_call`.
        self.native_layout = LAYOUT_QUADPROG if solver == "quadprog" else LAYOUT_ROWS

    def solve(self, qp: LevelQP) -> FloatArray:
        """Return the minimiser; raises SolverError when the solver finds none."""
        if qp.cones:
            raise SolverError(self.name, "second-order cones are not supported")
        if self.solver == "quadprog":
            return self._quadprog(qp)
        if self.solver == "daqp":
            return self._daqp(qp)
        P, G = qp.P, qp.G if qp.G.shape[0] else None
        if self.solver in _SPARSE_SOLVERS:
            P = sparse.csc_matrix(P)
            G = sparse.csc_matrix(G) if G is not None else None
        problem = qpsolvers.Problem(P, qp.q, G, qp.h if G is not None else None)
        if self.solver in _CHATTY_SOLVERS:
            with quiet_stdout():
                sol = qpsolvers.solve_problem(problem, solver=self.solver, **self.settings)
        else:
            sol = qpsolvers.solve_problem(problem, solver=self.solver, **self.settings)
        if not sol.found or sol.x is None:
            raise SolverError(self.name, "no solution found")
        return np.asarray(sol.x, dtype=np.float64)

    def _quadprog(self, qp: LevelQP) -> FloatArray:
        import quadprog

        if qp.G.shape[0]:
            out = quadprog.solve_qp(qp.P, -qp.q, -qp.G.T, -qp.h, 0, **self.settings)
        else:
            out = quadprog.solve_qp(qp.P, -qp.q, **self.settings)
        return np.asarray(out[0], dtype=np.float64)

    def _daqp(self, qp: LevelQP) -> FloatArray:
        if self._native is None:
            self._native = DaqpLevelSolver(self.settings)
        return self._native.solve(qp)

    def bare_call(self, P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray) -> BareCall:
        """The solver's call on one QP shape of the compiled level loop's workspace.

        quadprog gets its own form (``P, a = -q, C = -G^T, b = -h`` as the
        loop writes them with :data:`LAYOUT_QUADPROG`) and DAQP its
        ``daqp.solve`` (:meth:`DaqpLevelSolver.bare_call`): the same calls as
        :meth:`solve` makes, without the conversions. The other solvers get
        :meth:`solve` itself on the QP.
        """
        if self.solver == "quadprog":
            import quadprog

            args = (P, q, G, h, 0) if h.shape[0] else (P, q)
            return BareCall(quadprog.solve_qp, args, self.settings, _first)
        if self.solver == "daqp":
            if self._native is None:
                self._native = DaqpLevelSolver(self.settings)
            return self._native.bare_call(P, q, G, h)
        return BareCall(self.solve, (LevelQP(P, q, G, h),), {}, _as_float)


def _first(out: Any) -> FloatArray:
    """The minimiser in quadprog's output (its first entry)."""
    return np.ascontiguousarray(out[0], dtype=np.float64)


def _as_float(x: Any) -> FloatArray:
    return np.ascontiguousarray(x, dtype=np.float64)


def _make(solver: str) -> HierarchySolver:
    return LexicographicSolver(QpsolversLevelSolver(solver), name=solver)


def _installed(solver: str) -> bool:
    return solver in qpsolvers.available_solvers


def _register_all() -> None:
    for solver in qpsolvers.available_solvers:
        tuned = solver in QPSOLVERS_SETTINGS
        register_backend(
            BackendSpec(
                name=solver,
                factory=partial(_make, solver),
                installed=partial(_installed, solver),
                description=f"qpsolvers/{solver}, one QP per level"
                + ("" if tuned else " (default settings, not verified)"),
                accurate=tuned,
            )
        )


_register_all()
