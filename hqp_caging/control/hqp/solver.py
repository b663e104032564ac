"""Solver interfaces of the HQP layer.

Two kinds of backend live behind one registry:

* a :class:`LevelSolver` solves one convex QP
  ``min 1/2 x^T P x + q^T x  s.t.  G x <= h,  |F_j x + g_j| <= t_j``;
  the :class:`~hqp_caging.control.hqp.lexicographic.LexicographicSolver` chains such
  solves level by level (qpsolvers backends, CasADi, Clarabel's cone API);
* a :class:`HierarchySolver` solves a whole
  :class:`~hqp_caging.control.hqp.problem.HierarchicalProblem` (DAQP's hierarchical
  mode, or a LexicographicSolver wrapping a level solver).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

from hqp_caging._types import FloatArray
from hqp_caging.control.hqp.problem import HierarchicalProblem

__all__ = ["Cone", "HierarchySolution", "HierarchySolver", "LevelQP", "LevelSolver"]


@dataclass(frozen=True)
class Cone:
    """Second-order cone constraint |F x + g|_2 <= t.

    Attributes:
        F: (2 x n) matrix.
        g: (2,) offset.
        t: radius (> 0).
    """

    F: FloatArray
    g: FloatArray
    t: float


@dataclass(frozen=True)
class LevelQP:
    """One strictly convex QP with linear inequalities and optional cones.

    Attributes:
        P: Hessian (n x n), positive definite.
        q: linear term (n,).
        G: inequality rows (k x n).
        h: right-hand sides (k,).
        cones: second-order cone constraints.
    """

    P: FloatArray
    q: FloatArray
    G: FloatArray
    h: FloatArray
    cones: tuple[Cone, ...] = ()


class LevelSolver(Protocol):
    """Solves one :class:`LevelQP`; raises :class:`~hqp_caging.errors.SolverError`."""

    name: str
    supports_cone: bool

    def solve(self, qp: LevelQP) -> FloatArray:
        """Return the minimiser x (n,)."""
        ...


class HierarchySolution(NamedTuple):
    """What a hierarchy solver returns.

    Attributes:
        v: stacked velocity [m/s], shape (4,).
        backend: name of the solver.
        qp_calls: number of QPs solved (1 for a native hierarchical solve).
        solver_s: wall time spent inside the QP solver's calls [s] (the rest of
            the solve is problem building, reductions and checks).
    """

    v: FloatArray
    backend: str
    qp_calls: int
    solver_s: float = 0.0


class HierarchySolver(Protocol):
    """Solves a whole :class:`HierarchicalProblem`; raises SolverError on failure."""

    name: str
    supports_cone: bool

    def solve(self, problem: HierarchicalProblem) -> HierarchySolution:
        """Return the lexicographically optimal velocity."""
        ...
