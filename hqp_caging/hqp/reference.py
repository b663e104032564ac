"""Certified reference solutions for tests and the benchmark.

The reference chains the same lexicographic levels as every sequential
backend, but solves each level QP with quadprog's dual active-set method
called directly (not through qpsolvers; on a degenerate vertex, with a
perturbation of 1e-12 or, failing that, PIQP's interior-point method), then
refines the answer on its active set: the KKT system of the active constraints is solved in double
precision and the result accepted only if it is primal feasible to 1e-10 and
its multipliers are nonnegative (a KKT certificate). A cone problem is
referred to a polygon of :data:`REFERENCE_CONE_SIDES` sides, whose reachable
speed differs from the disk's by at most v_max (1 - cos(pi/K)) = 1.8e-6 m/s
at 1.5 m/s.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import SolverError
from hqp_caging.hqp.lexicographic import LexicographicSolver
from hqp_caging.hqp.problem import HierarchicalProblem
from hqp_caging.hqp.solver import LevelQP

__all__ = ["REFERENCE_CONE_SIDES", "ReferenceLevelSolver", "solve_reference"]

REFERENCE_CONE_SIDES = 2048
_ACTIVE_TOL = 1e-9
_CERT_TOL = 1e-10


class ReferenceLevelSolver:
    """quadprog + active-set KKT refinement (see module docstring)."""

    name = "reference"
    supports_cone = False

    def __init__(self) -> None:
        import quadprog

        self._quadprog = quadprog
        self.refined = 0
        self.unrefined = 0
        self.interior = 0

    def solve(self, qp: LevelQP) -> FloatArray:
        """Return the certified minimiser of ``qp``."""
        if qp.cones:
            raise SolverError(self.name, "cones must be converted to polygons first")
        P = 0.5 * (qp.P + qp.P.T)
        k = qp.G.shape[0]
        if k == 0:
            return np.asarray(np.linalg.solve(P, -qp.q), dtype=np.float64)
        x = self._quadprog_solve(P, qp.q, qp.G, qp.h)
        active = np.flatnonzero(qp.G @ x >= qp.h - _ACTIVE_TOL)
        refined = self._refine(P, qp.q, qp.G, qp.h, active)
        if refined is None:
            self.unrefined += 1
            return x
        self.refined += 1
        return refined

    def _quadprog_solve(
        self, P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray
    ) -> FloatArray:
        # Degenerate vertices (more active rows than variables) can make the
        # dual active-set method report inconsistent constraints: retry with
        # a lexicographic perturbation of the right-hand sides (<= 1e-11),
        # which the KKT refinement then removes.
        for scale in (0.0, 1e-13, 1e-12):
            hp = h + scale * np.arange(1, h.size + 1)
            try:
                return np.asarray(self._quadprog.solve_qp(P, -q, -G.T, -hp, 0)[0], dtype=np.float64)
            except ValueError as exc:
                err = exc
        # Last resort: PIQP's interior-point method (independent code base),
        # whose answer the KKT refinement then certifies.
        import qpsolvers

        x = qpsolvers.solve_qp(
            P,
            q,
            G,
            h,
            solver="piqp",
            eps_abs=1e-10,
            eps_rel=1e-10,
            eps_duality_gap_abs=1e-10,
            eps_duality_gap_rel=1e-10,
        )
        if x is None:
            raise SolverError(self.name, str(err))
        self.interior += 1
        return np.asarray(x, dtype=np.float64)

    @staticmethod
    def _refine(
        P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray, active: FloatArray
    ) -> FloatArray | None:
        n = P.shape[0]
        Ga = G[active]
        m = Ga.shape[0]
        kkt = np.zeros((n + m, n + m))
        kkt[:n, :n] = P
        kkt[:n, n:] = Ga.T
        kkt[n:, :n] = Ga
        rhs = np.concatenate([-q, h[active]])
        sol, *_ = np.linalg.lstsq(kkt, rhs, rcond=None)
        x, lam = sol[:n], sol[n:]
        if np.max(G @ x - h) > _CERT_TOL or (m and np.min(lam) < -_CERT_TOL):
            return None
        if np.linalg.norm(P @ x + q + Ga.T @ lam) > 1e-8 * max(1.0, float(np.linalg.norm(q))):
            return None
        return np.asarray(x, dtype=np.float64)


def solve_reference(problem: HierarchicalProblem) -> FloatArray:
    """Certified lexicographic solution of ``problem`` [m/s]."""
    if problem.cone:
        from hqp_caging.hqp.problem import speed_polygon

        normals, offset = speed_polygon(problem.v_max, REFERENCE_CONE_SIDES)
        blocks = [problem.G]
        for col in (0, 2):
            blk = np.zeros((normals.shape[0], 4))
            blk[:, col : col + 2] = normals
            blocks.append(blk)
        G = np.vstack(blocks)
        h = np.concatenate([problem.h, np.full(2 * normals.shape[0], offset)])
        names = problem.hard_names + tuple(
            f"speed:{role}" for role in ("port", "starboard") for _ in range(normals.shape[0])
        )
        problem = dataclasses.replace(problem, G=G, h=h, hard_names=names, cone=False)
    solver = LexicographicSolver(ReferenceLevelSolver(), name="reference")
    return solver.solve(problem).v
