"""Sequential lexicographic solve: one QP per level (Kanoun et al., 2011).

Let the levels be solved in priority order. After the equality levels solved
so far, the velocities that keep them optimal form an affine set
``v = v0 + Z z`` (Z orthonormal, 4 x nz): an equality level is optimal exactly
where ``A v = A v*`` (its least-squares residual is unique), so its rows leave
the parametrisation through the null space of ``A Z``. An inequality level
with optimal slack w* is optimal exactly where ``A v <= b + w*``, so its rows
join the fixed inequalities. This keeps every QP small and consistent: no
level is ever handed a redundant equality.

Level k (equality rows ``A v = b``, objective scaled by c = |A Z|_F^2):

    min_z 1/(2c) |A Z z - (b - A v0)|^2 + mu/2 |v0 + Z z|^2
    s.t.  G_fix (v0 + Z z) <= h_fix,  speed cones

Level k (inequality rows ``A v <= b``), skipped when the current solution
already satisfies them (then w* = 0):

    min_{z,w} 1/2 |w|^2 + mu/2 |v0 + Z z|^2
    s.t.  G_fix (v0 + Z z) <= h_fix,  A (v0 + Z z) - w <= b,  speed cones

Then the remaining freedom goes to ``min |v0 + Z z|^2``, the minimum-norm
velocity, which is what the pseudo-inverse picks in NSB.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.control.hqp.problem import HierarchicalProblem
from hqp_caging.control.hqp.solver import Cone, HierarchySolution, LevelQP, LevelSolver
from hqp_caging.control.linalg import null_space_basis
from hqp_caging.errors import SolverError

__all__ = ["LexicographicSolver"]

#: Slack added to a solved inequality level before it is fixed, so that the
#: levels below stay feasible despite round-off [same units as the row].
FIX_TOLERANCE = 1e-11
#: Fixed rows are relaxed by this much in each level QP so that a feasible
#: set reduced to a point keeps an interior (degenerate vertices make
#: active-set solvers report infeasibility); violations accumulate to at most
#: (number of levels) x this [m/s].
RELAX_TOLERANCE = 1e-11
#: An inequality row left violated by more than this after its level is
#: solved is an implicit equality of the optimal set and is eliminated; below
#: it (solver noise) it stays an inequality, which is exact either way.
IMPLICIT_EQUALITY_TOLERANCE = 1e-6
#: A solver's answer may break a constraint by at most this much [m/s].
FEASIBILITY_TOLERANCE = 1e-7

_SELECT = (np.eye(4)[0:2], np.eye(4)[2:4])
_EYES = tuple(np.eye(n) for n in range(9))
_EYE4 = _EYES[4]
for _e in _EYES:
    _e.setflags(write=False)


def _eye(n: int) -> FloatArray:
    """The n x n identity (shared, read-only)."""
    return _EYES[n] if n < len(_EYES) else np.eye(n)


def _reduce_rows(G: FloatArray, h: FloatArray, relax: float) -> tuple[FloatArray, FloatArray]:
    """Normalise fixed rows in the reduced space, drop null and duplicate rows.

    Rows of ``G z <= h`` are scaled to unit norm; rows that vanish in the
    reduced space carry no constraint (their right-hand side is >= 0 up to
    round-off, since z = 0 is feasible) and are dropped; parallel rows keep
    the tightest right-hand side. Right-hand sides are clamped at 0 (the base
    point v0 is the latest solution, so z = 0 is feasible up to round-off)
    and relaxed by ``relax``.
    This removes the degeneracy that makes active-set solvers report
    inconsistent constraints.
    """
    if G.shape[0] == 0:
        return G, h
    norms = np.sqrt(np.einsum("ij,ij->i", G, G))
    keep = norms > 1e-12
    if not keep.all():
        G, h, norms = G[keep], h[keep], norms[keep]
    Gn = G / norms[:, None]
    hn = np.maximum(h / norms, 0.0) + relax
    n = Gn.shape[0]
    if n > 1:
        # Group the rows that agree to 1e-10 (rounding may miss a pair:
        # harmless) and keep, in row order, the one with the tightest
        # right-hand side of each group (the earliest on a tie). Adding 0.0
        # turns -0.0 into 0.0, so that equal keys have equal bytes (compared
        # as int64 words by the compiled grouping, as bytes by the loop).
        keys = np.round(Gn, 10) + 0.0
        group = _grouping()
        if group is not None:
            idx: Any = group(keys.view(np.int64), hn)
            if idx.size < n:
                Gn, hn = Gn[idx], hn[idx]
            return Gn, hn
        key = keys.tobytes()
        width = len(key) // n
        hs = hn.tolist()
        best: dict[bytes, int] = {}
        for i in range(n):
            k = key[i * width : (i + 1) * width]
            j = best.get(k)
            if j is None or hs[i] < hs[j]:
                best[k] = i
        if len(best) < n:
            idx = sorted(best.values())
            Gn, hn = Gn[idx], hn[idx]
    return Gn, hn


_GROUPING: list[Any] = []


def _grouping() -> Any:
    """The compiled grouping of :func:`_reduce_rows` (loaded once), or None without numba."""
    if not _GROUPING:
        try:
            from hqp_caging.control.hqp._lex_kernel import tightest_of_groups
        except ImportError:
            _GROUPING.append(None)
        else:
            _GROUPING.append(tightest_of_groups)
    return _GROUPING[0]


class LexicographicSolver:
    """A :class:`~hqp_caging.control.hqp.solver.HierarchySolver` built on a level solver.

    Args:
        level_solver: solves each level QP.
        name: registry name (defaults to the level solver's).
        relax: relaxation of fixed rows per level QP [m/s] (:data:`RELAX_TOLERANCE`).
        fix: slack added to a solved inequality level [m/s] (:data:`FIX_TOLERANCE`).

    On thin feasible sets (a saturated speed bound plus rows that fix the
    relative motion) a relaxation of eps lets v move by up to eps times the
    set's aspect ratio (large on such sets), so the reference runs with 1e-12.
    """

    def __init__(
        self,
        level_solver: LevelSolver,
        name: str | None = None,
        relax: float = RELAX_TOLERANCE,
        fix: float = FIX_TOLERANCE,
    ) -> None:
        self.level_solver = level_solver
        self.relax = relax
        self.fix = fix
        self.name = name or level_solver.name
        self.supports_cone = level_solver.supports_cone

    def _check(self, qp: LevelQP, x: FloatArray, level: str) -> None:
        if x.shape != qp.q.shape or not all(map(math.isfinite, x.tolist())):
            raise SolverError(self.name, f"level {level}: non-finite or misshapen solution")
        if qp.G.shape[0]:
            worst = float((qp.G @ x - qp.h).max())
            if worst > FEASIBILITY_TOLERANCE:
                raise SolverError(self.name, f"level {level}: constraint violated by {worst:.2e}")
        for c in qp.cones:
            excess = float(np.linalg.norm(c.F @ x + c.g)) - c.t
            if excess > FEASIBILITY_TOLERANCE:
                raise SolverError(self.name, f"level {level}: speed cone violated by {excess:.2e}")

    def _solve(self, qp: LevelQP, level: str) -> tuple[FloatArray, float]:
        """The level's minimiser, checked, and the time spent in the level solver [s]."""
        t0 = time.perf_counter()
        try:
            x = self.level_solver.solve(qp)
        except SolverError:
            raise
        except Exception as exc:  # a third-party solver raising anything else
            raise SolverError(self.name, f"level {level}: {type(exc).__name__}: {exc}") from exc
        spent = time.perf_counter() - t0
        self._check(qp, x, level)
        return x, spent

    def solve(self, problem: HierarchicalProblem) -> HierarchySolution:
        """Solve ``problem`` level by level; raises SolverError on any failure."""
        if problem.cone and not self.supports_cone:
            raise SolverError(self.name, "this backend does not support the exact speed cone")
        mu = problem.regularization
        v0 = np.zeros(4)
        Z: FloatArray = _EYE4
        G_fix: FloatArray = problem.G
        h_fix: FloatArray = problem.h
        v_cur = v0  # always feasible: 0 is inside every hard constraint
        calls = 0
        spent = 0.0

        def cones(zdim: int, pad: int) -> tuple[Cone, ...]:
            if not problem.cone:
                return ()
            out = []
            for sel in _SELECT:
                F = np.zeros((2, zdim + pad))
                F[:, :zdim] = sel @ Z
                out.append(Cone(F, sel @ v0, problem.v_max))
            return tuple(out)

        def reduced() -> tuple[FloatArray, FloatArray]:
            # The fixed rows in the free coordinates z (v = v0 + Z z).
            return _reduce_rows(G_fix @ Z, h_fix - G_fix @ v0, self.relax)

        for lev in problem.levels:
            nz = Z.shape[1]
            if nz == 0:
                break
            A, b, is_eq = lev.one_sided()
            if is_eq:
                M = A @ Z
                rhs = b - A @ v0
                # Scale the level's objective to unit Frobenius norm: the
                # minimiser is unchanged, the regularisation stays relative
                # and near-singular Jacobians (|J_o| = 2/r) stay well scaled.
                scale = float(np.einsum("ij,ij->", M, M))
                if scale <= 1e-24:  # the level asks nothing in the free space
                    continue
                Gz, hz = reduced()
                P = (M.T @ M) / scale + mu * _eye(nz)
                q = -(M.T @ rhs) / scale + mu * (Z.T @ v0)
                z, dt = self._solve(LevelQP(P, q, Gz, hz, cones(nz, 0)), lev.name)
                calls += 1
                spent += dt
                v_cur = v0 + Z @ z
                Z = Z @ null_space_basis(M)
                v0 = v_cur
                continue
            if (A @ v_cur <= b + self.fix).all():
                G_fix = np.concatenate((G_fix, A))
                h_fix = np.concatenate((h_fix, b + self.fix))
                continue
            Gz, hz = reduced()
            m = A.shape[0]
            k = Gz.shape[0]
            P = np.zeros((nz + m, nz + m))
            P[:nz, :nz] = mu * _eye(nz)
            P[nz:, nz:] = _eye(m)
            q = np.zeros(nz + m)
            q[:nz] = mu * (Z.T @ v0)
            G = np.zeros((k + m, nz + m))
            G[:k, :nz] = Gz
            G[k:, :nz] = A @ Z
            G[k:, nz:] = -_eye(m)
            h = np.concatenate((hz, b - A @ v0))
            x, dt = self._solve(LevelQP(P, q, G, h, cones(nz, m)), lev.name)
            calls += 1
            spent += dt
            v_cur = v0 + Z @ x[:nz]
            v0 = v_cur
            slack = np.maximum(A @ v_cur - b, 0.0)
            # Rows left violated are implicit equalities of the optimal set
            # (the optimal slack is unique): eliminate them like equality rows.
            tight = slack > IMPLICIT_EQUALITY_TOLERANCE
            if tight.any():
                Z = Z @ null_space_basis(A[tight] @ Z)
            if not tight.all():
                loose = ~tight
                G_fix = np.concatenate((G_fix, A[loose]))
                h_fix = np.concatenate((h_fix, b[loose] + slack[loose] + self.fix))

        nz = Z.shape[1]
        if nz > 0:
            Gz, hz = reduced()
            qp = LevelQP(np.eye(nz), Z.T @ v0, Gz, hz, cones(nz, 0))
            z, dt = self._solve(qp, "min-norm")
            calls += 1
            spent += dt
            v_cur = v0 + Z @ z
        return HierarchySolution(v=v_cur, backend=self.name, qp_calls=calls, solver_s=spent)
