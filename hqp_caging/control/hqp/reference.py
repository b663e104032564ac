"""Certified reference solutions for tests and the benchmark.

The reference chains the same lexicographic levels as every sequential
backend, on the Python level loop (numpy's products and SVD: independent of
the compiled loop the backends run with numba), but solves each level QP
with quadprog's dual active-set method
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

from typing import Any

import numpy as np
import numpy.typing as npt

from hqp_caging._types import FloatArray
from hqp_caging.control.hqp.lexicographic import LexicographicSolver
from hqp_caging.control.hqp.problem import HierarchicalProblem
from hqp_caging.control.hqp.solver import LevelQP
from hqp_caging.errors import SolverError

__all__ = [
    "REFERENCE_CONE_SIDES",
    "IpoptConeLevelSolver",
    "ReferenceLevelSolver",
    "solve_polygon_reference",
    "solve_reference",
]

REFERENCE_CONE_SIDES = 2048
#: Relaxation of fixed rows in the reference [m/s] (see LexicographicSolver).
REFERENCE_TOLERANCE = 1e-12
_ACTIVE_TOL = 1e-9
_CERT_TOL = 1e-10
_FEAS_TOL = 1e-9
_INTERIOR: tuple[tuple[str, dict[str, Any]], ...] = (
    (
        "piqp",
        {
            "eps_abs": 1e-9,
            "eps_rel": 1e-9,
            "eps_duality_gap_abs": 1e-9,
            "eps_duality_gap_rel": 1e-9,
        },
    ),
    ("clarabel", {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9}),
)


class ReferenceLevelSolver:
    """quadprog + active-set KKT refinement (see module docstring)."""

    name = "reference"
    supports_cone = False

    def __init__(self, interior_first: bool = False) -> None:
        import quadprog

        self._quadprog = quadprog
        self.interior_first = interior_first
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
        active = qp.G @ x >= qp.h - _ACTIVE_TOL
        refined = self._refine(P, qp.q, qp.G, qp.h, active)
        if refined is None:
            self.unrefined += 1
            return x
        self.refined += 1
        return refined

    def _quadprog_solve(
        self, P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray
    ) -> FloatArray:
        """quadprog, then (perturbed) quadprog, then interior-point methods.

        Degenerate vertices (more active rows than variables) can make the
        dual active-set method report inconsistent constraints, and a nearly
        singular P can make it return an infeasible point: each candidate is
        checked for feasibility and the next method is tried when it fails.
        """
        if self.interior_first:
            x = self._interior(P, q, G, h)
            if x is not None:
                return x
        for scale in (0.0, 1e-13, 1e-12):
            hp = h + scale * np.arange(1, h.size + 1)
            try:
                x = np.asarray(self._quadprog.solve_qp(P, -q, -G.T, -hp, 0)[0], dtype=np.float64)
            except ValueError:
                continue
            if float(np.max(G @ x - h)) <= _FEAS_TOL:
                return x
        x = self._interior(P, q, G, h)
        if x is None:
            raise SolverError(self.name, "no method found a feasible minimiser")
        return x

    def _interior(
        self, P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray
    ) -> FloatArray | None:
        import qpsolvers

        for solver, opts in _INTERIOR:
            if solver not in qpsolvers.available_solvers:
                continue
            x = qpsolvers.solve_qp(P, q, G, h, solver=solver, **opts)
            if x is not None and float(np.max(G @ x - h)) <= _FEAS_TOL:
                self.interior += 1
                return np.asarray(x, dtype=np.float64)
        return None

    @staticmethod
    def _refine(
        P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray, active: npt.NDArray[np.bool_]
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


class IpoptConeLevelSolver:
    """Exact speed-cone reference: each level as a smooth convex NLP in CasADi/IPOPT.

    The cone |F x + g| <= t is imposed as |F x + g|^2 <= t^2, a convex
    quadratic constraint, so no polygon approximates the disk (a polygon's
    optimum can sit half an edge away from the disk's, an error of first
    order in 1/K). Independent of every QP backend; slow (milliseconds per
    level), used for the cone benchmark subset and the tests.
    """

    name = "reference-cone"
    supports_cone = True

    def __init__(self, tol: float = 1e-11) -> None:
        import casadi

        self._ca = casadi
        self.tol = tol

    def solve(self, qp: LevelQP) -> FloatArray:
        """Return the minimiser; raises SolverError unless IPOPT converges feasibly."""
        ca = self._ca
        n = qp.P.shape[0]
        x = ca.SX.sym("x", n)
        f = 0.5 * ca.mtimes([x.T, ca.DM(qp.P), x]) + ca.dot(ca.DM(qp.q), x)
        cons = []
        ubg: list[float] = []
        if qp.G.shape[0]:
            cons.append(ca.mtimes(ca.DM(qp.G), x))
            ubg.extend((qp.h).tolist())
        for c in qp.cones:
            u = ca.mtimes(ca.DM(c.F), x) + ca.DM(c.g)
            cons.append(ca.dot(u, u))
            ubg.append(c.t * c.t)
        g = ca.vertcat(*cons) if cons else ca.SX.zeros(0)
        opts = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.tol": self.tol,
            "ipopt.constr_viol_tol": 1e-10,
            "ipopt.max_iter": 500,
        }
        solver = ca.nlpsol("ref", "ipopt", {"x": x, "f": f, "g": g}, opts)
        out = solver(x0=np.zeros(n), lbg=-np.inf, ubg=np.asarray(ubg))
        if not solver.stats().get("success", False):
            raise SolverError(self.name, str(solver.stats().get("return_status")))
        xs = np.asarray(out["x"], dtype=np.float64).reshape(-1)
        for c in qp.cones:
            excess = float(np.linalg.norm(c.F @ xs + c.g)) - c.t
            if excess > 0.0:  # pull back inside by the (tiny) excess
                xs = xs * (1.0 - excess / max(c.t, 1e-12))
        return xs


def solve_reference(problem: HierarchicalProblem) -> FloatArray:
    """Certified lexicographic solution of ``problem`` [m/s].

    Polygon problems use quadprog with KKT refinement; exact-cone problems
    use :class:`IpoptConeLevelSolver`.
    """
    if problem.cone:
        return LexicographicSolver(IpoptConeLevelSolver(), name="reference").solve(problem).v
    return (
        LexicographicSolver(
            ReferenceLevelSolver(),
            name="reference",
            relax=REFERENCE_TOLERANCE,
            fix=REFERENCE_TOLERANCE,
            compiled=False,
        )
        .solve(problem)
        .v
    )


def solve_polygon_reference(
    problem: HierarchicalProblem, sides: int = REFERENCE_CONE_SIDES
) -> FloatArray:
    """Reference of a cone problem on a fine inscribed polygon (cross-check of the cone)."""
    if problem.cone:
        from hqp_caging.control.hqp.problem import speed_polygon

        normals, offset = speed_polygon(problem.v_max, sides)
        blocks = []
        for col in (0, 2):
            blk = np.zeros((normals.shape[0], 4))
            blk[:, col : col + 2] = normals
            blocks.append(blk)
        G = np.vstack([*blocks, problem.G])  # speed rows first, as build_problem does
        h = np.concatenate([np.full(2 * normals.shape[0], offset), problem.h])
        names = (
            tuple(
                f"speed:{role}" for role in ("port", "starboard") for _ in range(normals.shape[0])
            )
            + problem.hard_names
        )
        problem = problem.with_hard(G, h, names)
    level = ReferenceLevelSolver(interior_first=True)
    return LexicographicSolver(level, name="reference", compiled=False).solve(problem).v
