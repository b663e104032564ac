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

With numba installed the level loop runs compiled
(:func:`~hqp_caging.control.hqp._lex_kernel.lex_step`): the kernel writes
each level QP into a preallocated workspace, in the level solver's own form
where it has one (:class:`BareCall`: quadprog's ``C = -G^T``, DAQP's rows),
and Python makes only the solver's bare call on those arrays; the solver
time of a solve is the time of these calls alone. The kernel's null spaces
come from a Householder LQ factorisation (the basis numpy's SVD returns) and
its products from plain loops, so its answers agree with the Python path's
(kept for ``compiled=False``, the exact speed cone and a missing numba) to
round-off, not bit for bit. :attr:`LexicographicSolver.fused` is the
merger's one-pass merge on the compiled loop
(:mod:`~hqp_caging.control.hqp.lex_fused`).
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.control.hqp.problem import HierarchicalProblem
from hqp_caging.control.hqp.solver import Cone, HierarchySolution, LevelQP, LevelSolver
from hqp_caging.control.linalg import null_space_basis
from hqp_caging.control.tasks.task import TaskKind
from hqp_caging.errors import SolverError

log = logging.getLogger(__name__)

__all__ = ["BareCall", "LexicographicSolver", "compiled_step"]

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


class BareCall(NamedTuple):
    """A level solver's call as the compiled loop makes it: ``fn(*args, **kwargs)``.

    Attributes:
        fn: the solver package's entry point (e.g. ``quadprog.solve_qp``).
        args: its positional arguments: the workspace's arrays for one QP
            shape (rewritten by the kernel before every call) and constants.
        kwargs: its settings.
        result: turns ``fn``'s output into the minimiser; raises
            :class:`~hqp_caging.errors.SolverError` on a failure flag.
    """

    fn: Callable[..., Any]
    args: tuple[Any, ...]
    kwargs: dict[str, Any]
    result: Callable[[Any], FloatArray]


#: ``native_layout`` of a level solver: the QP as ``P, q, G, h`` (G x <= h).
LAYOUT_ROWS = 0
#: ``native_layout`` of a level solver: also quadprog's ``P, a = -q, C = -G^T, b = -h``.
LAYOUT_QUADPROG = 1

_KIND_CODE = {TaskKind.EQUALITY: 0, TaskKind.UPPER: 1, TaskKind.LOWER: 2}
_NO_X = np.zeros(0)
_STEP: list[Any] = []


def compiled_step() -> Any:
    """The compiled level loop's module (loaded once), or None without numba."""
    if not _STEP:
        try:
            from hqp_caging.control.hqp import _lex_kernel
        except ImportError:
            _STEP.append(None)
        else:
            _STEP.append(_lex_kernel)
    return _STEP[0]


@functools.lru_cache(maxsize=512)
def _meta(n_hard: int, spans: tuple[tuple[str, TaskKind, int, int], ...]) -> Any:
    """The kernel's level table: ``[n_hard, n_levels, K]``, then kind, first and last + 1 row."""
    out = [n_hard, len(spans), n_hard + (spans[-1][3] if spans else 0)]
    for _, kind, start, stop in spans:
        out += (_KIND_CODE[kind], n_hard + start, n_hard + stop)
    arr = np.array(out, dtype=np.int64)
    arr.setflags(write=False)
    return arr


def _default_bare(level_solver: LevelSolver, P: Any, q: Any, G: Any, h: Any) -> BareCall:
    """A level solver without a bare call of its own: its ``solve`` on the workspace's QP."""
    return BareCall(level_solver.solve, (LevelQP(P, q, G, h),), {}, _as_float)


def _as_float(x: Any) -> FloatArray:
    return np.ascontiguousarray(x, dtype=np.float64)


class LexicographicSolver:
    """A :class:`~hqp_caging.control.hqp.solver.HierarchySolver` built on a level solver.

    Args:
        level_solver: solves each level QP.
        name: registry name (defaults to the level solver's).
        relax: relaxation of fixed rows per level QP [m/s] (:data:`RELAX_TOLERANCE`).
        fix: slack added to a solved inequality level [m/s] (:data:`FIX_TOLERANCE`).
        compiled: run the level loop compiled when numba is installed (module
            doc); False keeps the Python loop.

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
        compiled: bool = True,
    ) -> None:
        self.level_solver = level_solver
        self.relax = relax
        self.fix = fix
        self.name = name or level_solver.name
        self.supports_cone = level_solver.supports_cone
        #: Run the level loop compiled when numba is installed (see module doc).
        self.compiled = compiled
        self._layout: int = getattr(level_solver, "native_layout", LAYOUT_ROWS)
        self._cap = (-1, -1, -1)
        self._ws: FloatArray = _NO_X
        self._iws: Any = None
        self._calls: dict[int, BareCall] = {}
        self._fused: Any = None
        #: The compiled level loop (None: not yet asked; False: unavailable).
        self._kernel: Any = None

    def kernel(self) -> Any:
        """The compiled level loop for this backend, or None (the Python loop runs).

        None with ``compiled=False``, without numba, or after the compiled loop
        raised anything but a :class:`SolverError` (a compile or load failure:
        logged once, the Python loop from then on).
        """
        if self._kernel is None:
            self._kernel = (compiled_step() if self.compiled else None) or False
        return self._kernel or None

    def _disable(self, exc: Exception) -> None:
        log.warning(
            "%s: compiled level loop failed (%s: %s); the Python loop runs from now on",
            self.name,
            type(exc).__name__,
            exc,
        )
        self._kernel = False
        self._fused = None

    @property
    def fused(self) -> Any:
        """The merger's one-pass merge on this backend, or None.

        A :class:`~hqp_caging.control.hqp.lex_fused.FusedLexMerge`; None when
        the level loop is not compiled (``compiled=False``, no numba) or the
        level solver takes cones (the fused merge writes the speed polygon).
        """
        if self._fused is None and self.compiled and not self.supports_cone:
            kernel = self.kernel()
            if kernel is not None:
                from hqp_caging.control.hqp.lex_fused import FusedLexMerge

                self._fused = FusedLexMerge(self, kernel)
        return self._fused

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

    def _allocate(self, rows: int, level_rows: int, levels: int) -> None:
        """Workspace for up to ``rows`` stack rows, ``levels`` levels, ``level_rows`` per level."""
        from hqp_caging.control.hqp import _lex_kernel as lk

        cap = self._cap
        rows = max(rows, cap[0], 64)
        level_rows = max(level_rows, cap[1], 8)
        levels = max(levels, cap[2], 16)
        if level_rows + 4 >= 65536:
            raise SolverError(self.name, f"a level of {level_rows} rows is too large")
        n_max = 4 + level_rows
        k_max = rows + level_rows
        sizes = (
            (lk.I_GFIX, 4 * rows),
            (lk.I_HFIX, rows),
            (lk.I_GZ, 4 * rows),
            (lk.I_HZ, rows),
            (lk.I_KEY, 4 * rows),
            (lk.I_LA, 4 * level_rows),
            (lk.I_LB, level_rows),
            (lk.I_LM, 4 * level_rows),
            (lk.I_P, n_max * n_max),
            (lk.I_Q, n_max),
            (lk.I_G, k_max * n_max),
            (lk.I_H, k_max),
            (lk.I_C, k_max * n_max),
            (lk.I_BQ, k_max),
            (lk.I_AQ, n_max),
            (lk.I_OUT, 2 + 2 * levels),
            (lk.I_PROB, 6 * rows),
        )
        iws = np.zeros(lk.I_HEAD + 2 * rows + 3 + 3 * levels, dtype=np.int64)
        at = lk.F_HEAD
        for slot, size in sizes:
            iws[slot] = at
            at += size
        iws[lk.I_PROB_END] = at
        iws[lk.I_META] = lk.I_HEAD + 2 * rows
        ws = np.zeros(at)
        ws[lk.F_RELAX] = self.relax
        ws[lk.F_FIX] = self.fix
        iws[lk.I_LAYOUT] = self._layout
        iws[lk.I_CAP_FIX] = rows
        iws[lk.I_CAP_M] = level_rows
        self._ws, self._iws = ws, iws
        self._cap = (rows, level_rows, levels)
        self._calls = {}

    def _bare(self, code: int) -> BareCall:
        """The level solver's call on the workspace's arrays for the QP shape ``code``."""
        from hqp_caging.control.hqp import _lex_kernel as lk

        n, k = (code - 1) % 65536, (code - 1) // 65536
        ws, iws = self._ws, self._iws
        at = iws.tolist()

        def view(slot: int, shape: tuple[int, ...]) -> FloatArray:
            size = math.prod(shape)
            return ws[at[slot] : at[slot] + size].reshape(shape)

        P, q = view(lk.I_P, (n, n)), view(lk.I_Q, (n,))
        G, h = view(lk.I_G, (k, n)), view(lk.I_H, (k,))
        solver: Any = self.level_solver
        make = getattr(solver, "bare_call", None)
        if make is None:
            return _default_bare(solver, P, q, G, h)
        if self._layout == LAYOUT_QUADPROG:
            return make(P, view(lk.I_AQ, (n,)), view(lk.I_C, (n, k)), view(lk.I_BQ, (k,)))  # type: ignore[no-any-return]
        return make(P, q, G, h)  # type: ignore[no-any-return]

    def _solve_compiled(self, problem: HierarchicalProblem, lk: Any) -> HierarchySolution:
        """The level loop compiled (see module doc); the same contract as :meth:`solve`."""
        meta = _meta(problem.n_hard, problem.spans)
        rows = int(meta[2])
        sizes = problem.level_sizes
        level_rows = max(sizes) if sizes else 0
        cap = self._cap
        if rows > cap[0] or level_rows > cap[1] or len(sizes) > cap[2]:
            self._allocate(rows, level_rows, len(sizes))
        prob = problem.packed
        if prob is None:
            prob = np.concatenate((problem.M.reshape(-1), problem.ub, problem.lb))
        ws = self._ws
        ws[lk.F_MU] = problem.regularization
        code = lk.lex_begin(ws, self._iws, prob, meta)
        if code == 0:
            code = lk.lex_step(ws, self._iws, _NO_X)
        v, spent, calls = self._run(code, lk, problem.spans)
        return HierarchySolution(v, self.name, calls, spent)

    def _run(self, code: int, lk: Any, spans: Any) -> tuple[FloatArray, float, int]:
        """The level QPs from the kernel's ``code`` on: (velocity, solver time [s], QPs solved).

        ``spans``: the levels' ``(name, ...)`` records, for error messages.
        """
        ws, iws = self._ws, self._iws
        step = lk.lex_step
        calls = self._calls
        clock = time.perf_counter
        spent = 0.0
        while code > 0:
            call = calls.get(code)
            if call is None:
                call = calls[code] = self._bare(code)
            t0 = clock()
            try:
                out = call.fn(*call.args, **call.kwargs)
                spent += clock() - t0
                x = call.result(out)
            except SolverError:
                raise
            except Exception as exc:  # a third-party solver raising anything else
                level = self._level_name(spans, int(iws[lk.I_QPLEVEL]))
                raise SolverError(self.name, f"level {level}: {type(exc).__name__}: {exc}") from exc
            if x.ndim != 1:
                code = lk.ERR_NONFINITE
                break
            code = step(ws, iws, x)
        if code < 0:
            level = self._level_name(spans, int(iws[lk.I_QPLEVEL]))
            if code == lk.ERR_NONFINITE:
                raise SolverError(self.name, f"level {level}: non-finite or misshapen solution")
            if code == lk.ERR_INFEASIBLE:
                worst = float(ws[lk.F_WORST])
                raise SolverError(self.name, f"level {level}: constraint violated by {worst:.2e}")
            raise SolverError(self.name, f"compiled level loop: code {code}")
        return ws[lk.F_VCUR : lk.F_VCUR + 4].copy(), spent, int(iws[lk.I_CALLS])

    @staticmethod
    def _level_name(spans: Any, index: int) -> str:
        return str(spans[index][0]) if index < len(spans) else "min-norm"

    def solve(self, problem: HierarchicalProblem) -> HierarchySolution:
        """Solve ``problem`` level by level; raises SolverError on any failure."""
        if problem.cone and not self.supports_cone:
            raise SolverError(self.name, "this backend does not support the exact speed cone")
        if self.compiled and not problem.cone:
            kernel = self.kernel()
            if kernel is not None:
                try:
                    return self._solve_compiled(problem, kernel)
                except SolverError:
                    raise
                except Exception as exc:  # numba's errors have no common root
                    self._disable(exc)
        return self._solve_python(problem)

    def _solve_python(self, problem: HierarchicalProblem) -> HierarchySolution:
        """:meth:`solve`'s level loop in Python (numpy)."""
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
