"""Compiled (numba) parts of the sequential solver (:mod:`hqp_caging.control.hqp.lexicographic`).

Imported on first need (the solver keeps its Python path when numba is not
installed); compiled once and cached next to this file (``cache=True``).

* :func:`tightest_of_groups`: the duplicate-row grouping of the Python path's
  fixed-row reduction.
* :func:`lex_step`: the whole level loop of the sequential solve except the
  level QPs themselves. Each call advances the loop until the next level QP
  is needed (written into the workspace for the caller's solver) or the
  solve is done; the caller solves that QP and passes the solution to the
  next call. The algorithm is the Python path's (module doc of
  :mod:`~hqp_caging.control.hqp.lexicographic`), on plain loops instead of
  numpy's products and SVD: the null space of a level's reduced rows comes
  from the rank test of :func:`~hqp_caging.control.linalg.extend_basis`
  (Gram-Schmidt, relative tolerance ``RANK_TOL`` per row) and a Householder
  LQ factorisation of the independent rows (:func:`_restrict`). The answers
  agree with the Python path to round-off, not bit for bit.
* :func:`lex_begin` / :func:`lex_begin_packed` start a solve from a
  problem's stack or from the packed tasks of the one-pass merge
  (:mod:`~hqp_caging.control.hqp.lex_fused`), which also gets the answer's
  evaluation (:func:`_status`).

Workspace ``ws`` (float64): ``[0:4]`` the regularisation, the fixed rows'
relaxation, the slack added to a solved inequality level, the latest
constraint violation found by the check [m/s]; ``[4:8]`` the base point
``v0``, ``[8:12]`` the current velocity, ``[12:28]`` the free-space basis
``Z`` (4 x 4, row-major, ``nz`` columns used, the others zero), ``[28:64]``
the null-space scratch; the areas below at the offsets stored in ``iws``.
``iws`` (int64): the loop's state (:data:`I_LEVEL` ...), the areas' offsets,
then integer scratch from :data:`I_HEAD` on, then the level table.

Problem (copied into the workspace by :func:`lex_begin`, written there by
:func:`lex_begin_packed`): the stack ``[M (K x 4) | ub (K) | lb (K)]`` flat
(:attr:`~hqp_caging.control.hqp.problem.HierarchicalProblem.packed`), and
the level table (int64) ``[n_hard, n_levels, K]`` then per level its kind
(:data:`EQUALITY`, :data:`UPPER`, :data:`LOWER`) and its first and last + 1
row of ``M``.

Level QP output ``min 1/2 x'Px + q'x  s.t.  G x <= h``: ``P`` (n x n), ``q``,
``G`` (k x n) and ``h``, each contiguous at its offset; with
``iws[I_LAYOUT] == 1`` also quadprog's form ``C = -G^T`` (n x k), ``b = -h``,
``a = -q``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hqp_caging._jit import light_cache_load
from hqp_caging.control.hqp._rows import polygon_rows as _polygon_rows
from hqp_caging.control.linalg import RANK_TOL as _RANK_TOL

__all__ = ["lex_begin", "lex_begin_packed", "lex_step", "tightest_of_groups"]

EQUALITY = 0
UPPER = 1
LOWER = 2

#: Return codes of :func:`lex_step` (a level QP is ready: ``1 + n + 65536 k``).
DONE = 0
ERR_NONFINITE = -1
ERR_INFEASIBLE = -2
ERR_INPUT = -5
ERR_SIZE = -6

# Float header of ``ws``.
F_MU = 0
F_RELAX = 1
F_FIX = 2
F_WORST = 3
F_V0 = 4
F_VCUR = 8
F_Z = 12
F_B = 28  # orthonormal rows of a level's reduced block (4 x 4)
F_N = 44  # the block's null-space basis, as columns (4 x 4)
F_TAU = 60  # the block's Householder factors
F_HEAD = 64

# Integer header of ``iws``.
I_LEVEL = 0  # next level to look at; -1 before the first call of a solve
I_PENDING = 1  # the QP handed out: 0 none, 1 equality, 2 inequality, 3 minimum norm
I_NZ = 2
I_NFIX = 3
I_N = 4
I_K = 5
I_M = 6  # rows of the pending inequality level
I_LAYOUT = 7
I_CALLS = 8
I_QPLEVEL = 9  # level of the QP handed out (n_levels for the minimum-norm QP)
I_CAP_FIX = 10
I_CAP_M = 11
I_GFIX = 12  # offsets into ws from here on
I_HFIX = 13
I_GZ = 14
I_HZ = 15
I_KEY = 16
I_LA = 17  # the level's rows, one-sided (m x 4)
I_LB = 18
I_LM = 19  # the level's rows in the free space (m x 4)
I_P = 20
I_Q = 21
I_G = 22
I_H = 23
I_C = 24
I_BQ = 25
I_AQ = 26
I_PROB = 27  # the stack [M | ub | lb] in ws
I_PROB_END = 28
I_OUT = 29  # the answer's evaluation in ws (see _status)
I_META = 30  # the level table in iws (see lex_begin)
I_SIDES = 31  # polygon sides of a packed start; -1: no evaluation
I_HEAD = 32  # integer scratch (2 x fixed-row capacity) from here on

_NULL_ROW = 1e-12  # a reduced fixed row below this norm constrains nothing
_IMPLICIT_EQ = 1e-6  # the sequential solver's IMPLICIT_EQUALITY_TOLERANCE
_FEASIBILITY = 1e-7  # its FEASIBILITY_TOLERANCE
_NO_ASK = 1e-24  # a level whose rows vanish in the free space asks nothing
_ACTIVE_TOL = 1e-7  # task_status's tolerance


@numba.njit(cache=True, nogil=True)
def tightest_of_groups(keys: np.ndarray, hs: np.ndarray) -> np.ndarray:  # pragma: no cover
    """Row indices, ascending, of the tightest row of each group of equal keys.

    ``keys`` (n x w, int64): each row's key (the bytes of its rounded
    entries); ``hs`` (n,): right-hand sides. Within a group the row with the
    smallest right-hand side is kept, the earliest on a tie: the result of a
    dictionary from key bytes to the best row so far, filled in row order.
    """
    n, w = keys.shape
    first = np.empty(n, np.int64)  # each group's first row (its key)
    best = np.empty(n, np.int64)  # each group's tightest row so far
    groups = 0
    for i in range(n):
        g = -1
        for j in range(groups):
            f = first[j]
            same = True
            for c in range(w):
                if keys[i, c] != keys[f, c]:
                    same = False
                    break
            if same:
                g = j
                break
        if g < 0:
            first[groups] = i
            best[groups] = i
            groups += 1
        elif hs[i] < hs[best[g]]:
            best[g] = i
    return np.sort(best[:groups])


@numba.njit(cache=True, nogil=True)
def _reduce(ws: np.ndarray, iws: np.ndarray) -> int:  # pragma: no cover - compiled
    """The fixed rows in the free coordinates, normalised, without null and duplicate rows.

    Writes ``Gz`` (rows of stride 4, zero past ``nz``) and ``hz``; returns
    their number. The Python path's ``_reduce_rows`` of
    ``G_fix Z, h_fix - G_fix v0``.
    """
    nfix = iws[I_NFIX]
    og = iws[I_GFIX]
    oh = iws[I_HFIX]
    oz = iws[I_GZ]
    ohz = iws[I_HZ]
    ok = iws[I_KEY]
    relax = ws[F_RELAX]
    v0a = ws[F_V0]
    v0b = ws[F_V0 + 1]
    v0c = ws[F_V0 + 2]
    v0d = ws[F_V0 + 3]
    # Z's columns past nz are zero: every row gets four entries.
    z00 = ws[F_Z]
    z01 = ws[F_Z + 1]
    z02 = ws[F_Z + 2]
    z03 = ws[F_Z + 3]
    z10 = ws[F_Z + 4]
    z11 = ws[F_Z + 5]
    z12 = ws[F_Z + 6]
    z13 = ws[F_Z + 7]
    z20 = ws[F_Z + 8]
    z21 = ws[F_Z + 9]
    z22 = ws[F_Z + 10]
    z23 = ws[F_Z + 11]
    z30 = ws[F_Z + 12]
    z31 = ws[F_Z + 13]
    z32 = ws[F_Z + 14]
    z33 = ws[F_Z + 15]
    kz = 0
    for i in range(nfix):
        g = og + 4 * i
        g0 = ws[g]
        g1 = ws[g + 1]
        g2 = ws[g + 2]
        g3 = ws[g + 3]
        s0 = g0 * z00 + g1 * z10 + g2 * z20 + g3 * z30
        s1 = g0 * z01 + g1 * z11 + g2 * z21 + g3 * z31
        s2 = g0 * z02 + g1 * z12 + g2 * z22 + g3 * z32
        s3 = g0 * z03 + g1 * z13 + g2 * z23 + g3 * z33
        nrm = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3)
        if not nrm > _NULL_ROW:
            continue
        y0 = s0 / nrm
        y1 = s1 / nrm
        y2 = s2 / nrm
        y3 = s3 / nrm
        dst = oz + 4 * kz
        ws[dst] = y0
        ws[dst + 1] = y1
        ws[dst + 2] = y2
        ws[dst + 3] = y3
        dst = ok + 4 * kz
        ws[dst] = np.rint(y0 * 1e10)
        ws[dst + 1] = np.rint(y1 * 1e10)
        ws[dst + 2] = np.rint(y2 * 1e10)
        ws[dst + 3] = np.rint(y3 * 1e10)
        hv = (ws[oh + i] - (g0 * v0a + g1 * v0b + g2 * v0c + g3 * v0d)) / nrm
        ws[ohz + kz] = (hv if hv > 0.0 else 0.0) + relax
        kz += 1
    if kz < 2:
        return kz
    # Group the rows with equal rounded entries; keep each group's tightest
    # (the earliest on a tie), in row order.
    first = I_HEAD
    best = I_HEAD + iws[I_CAP_FIX]
    groups = 0
    for i in range(kz):
        ki = ok + 4 * i
        k0 = ws[ki]
        k1 = ws[ki + 1]
        k2 = ws[ki + 2]
        k3 = ws[ki + 3]
        g = -1
        for j in range(groups):
            kf = ok + 4 * iws[first + j]
            if ws[kf] == k0 and ws[kf + 1] == k1 and ws[kf + 2] == k2 and ws[kf + 3] == k3:
                g = j
                break
        if g < 0:
            iws[first + groups] = i
            iws[best + groups] = i
            groups += 1
        elif ws[ohz + i] < ws[ohz + iws[best + g]]:
            iws[best + g] = i
    if groups == kz:
        return kz
    # The kept rows in ascending order (insertion sort), compacted in place.
    for j in range(1, groups):
        x = iws[best + j]
        t = j - 1
        while t >= 0 and iws[best + t] > x:
            iws[best + t + 1] = iws[best + t]
            t -= 1
        iws[best + t + 1] = x
    for j in range(groups):
        src = iws[best + j]
        if src != j:
            for c in range(4):
                ws[oz + 4 * j + c] = ws[oz + 4 * src + c]
            ws[ohz + j] = ws[ohz + src]
    return groups


@numba.njit(cache=True, nogil=True)
def _restrict(ws: np.ndarray, iws: np.ndarray, rows: int, m: int) -> None:  # pragma: no cover
    """``Z <- Z N`` with N an orthonormal basis of the null space of ``m`` reduced rows.

    The rows (length ``nz``, stride 4, zero past ``nz``) are at ``ws[rows:]``.
    The independent ones are picked with the rank test of
    :func:`~hqp_caging.control.linalg.extend_basis` (Gram-Schmidt, a row
    adding less than ``RANK_TOL`` times its norm, or 1, is dependent); N is
    the trailing part of the orthogonal factor of their Householder LQ
    factorisation (LAPACK's ``dgelqf`` reflectors), which is the null-space
    basis numpy's SVD returns (LAPACK's ``dgesdd`` takes it from the same LQ
    factorisation), to round-off.
    """
    nz = iws[I_NZ]
    w = np.empty(4)
    # Independent rows: their copies at F_B (rows of 4), an orthonormal
    # basis of their span at F_N.
    r = 0
    for i in range(m):
        if r >= nz:
            break
        src = rows + 4 * i
        scale2 = 0.0
        for c in range(4):
            x = ws[src + c]
            w[c] = x
            scale2 += x * x
        if scale2 == 0.0:
            continue
        nrm2 = 0.0
        for _ in range(2):
            for b in range(r):
                qb = F_N + 4 * b
                d = ws[qb] * w[0] + ws[qb + 1] * w[1] + ws[qb + 2] * w[2] + ws[qb + 3] * w[3]
                for c in range(4):
                    w[c] -= d * ws[qb + c]
            nrm2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3]
            if not nrm2 < 0.5 * scale2:  # cancellation: project again
                break
        nrm = math.sqrt(nrm2)
        sc = math.sqrt(scale2)
        if nrm > _RANK_TOL * (sc if sc > 1.0 else 1.0):
            for c in range(4):
                ws[F_N + 4 * r + c] = w[c] / nrm
                ws[F_B + 4 * r + c] = ws[src + c]
            r += 1
    if r == 0:
        return
    # Householder LQ of the r x nz block at F_B, in place (dgelq2): row i's
    # reflector v = (1, A[i, i+1:]) with its tau at F_TAU + i.
    for i in range(r):
        ri = F_B + 4 * i
        alpha = ws[ri + i]
        xn2 = 0.0
        for c in range(i + 1, nz):
            xn2 += ws[ri + c] * ws[ri + c]
        tau = 0.0
        if xn2 != 0.0:
            beta = -math.copysign(math.hypot(alpha, math.sqrt(xn2)), alpha)
            tau = (beta - alpha) / beta
            sc = 1.0 / (alpha - beta)
            for c in range(i + 1, nz):
                ws[ri + c] *= sc
            ws[ri + i] = beta
        ws[F_TAU + i] = tau
        for t in range(i + 1, r):
            rt = F_B + 4 * t
            d = ws[rt + i]
            for c in range(i + 1, nz):
                d += ws[rt + c] * ws[ri + c]
            d *= tau
            ws[rt + i] -= d
            for c in range(i + 1, nz):
                ws[rt + c] -= d * ws[ri + c]
    # N's columns: H_1 ... H_r e_j for j = r .. nz - 1, at F_N (N[c, j - r]).
    nn = nz - r
    for jj in range(nn):
        for c in range(4):
            w[c] = 0.0
        w[r + jj] = 1.0
        for i in range(r - 1, -1, -1):
            ri = F_B + 4 * i
            d = w[i]
            for c in range(i + 1, nz):
                d += ws[ri + c] * w[c]
            d *= ws[F_TAU + i]
            w[i] -= d
            for c in range(i + 1, nz):
                w[c] -= d * ws[ri + c]
        for c in range(4):
            ws[F_N + 4 * c + jj] = w[c]
    # Z (4 x nz) <- Z N (4 x nn), columns past nn zero.
    for row in range(4):
        zr = F_Z + 4 * row
        for c in range(nz):
            w[c] = ws[zr + c]
        for j in range(4):
            s = 0.0
            if j < nn:
                for c in range(nz):
                    s += w[c] * ws[F_N + 4 * c + j]
            ws[zr + j] = s
    iws[I_NZ] = nn


@numba.njit(cache=True, nogil=True)
def _emit(ws: np.ndarray, iws: np.ndarray, n: int, k: int) -> int:  # pragma: no cover
    """Hand out the level QP of ``n`` variables and ``k`` rows written at the QP offsets."""
    iws[I_N] = n
    iws[I_K] = k
    if iws[I_LAYOUT] == 1:  # quadprog: max -a'x + ... s.t. C'x >= b
        oq = iws[I_Q]
        og = iws[I_G]
        oh = iws[I_H]
        oc = iws[I_C]
        ob = iws[I_BQ]
        oa = iws[I_AQ]
        for j in range(n):
            ws[oa + j] = -ws[oq + j]
        for i in range(k):
            ws[ob + i] = -ws[oh + i]
            for j in range(n):
                ws[oc + k * j + i] = -ws[og + n * i + j]
    return 1 + n + 65536 * k


@numba.njit(cache=True, nogil=True)
def _qp_reduced(ws: np.ndarray, iws: np.ndarray, n: int, kz: int) -> None:  # pragma: no cover
    """Copy the ``kz`` reduced fixed rows into the QP's first rows (``n`` columns, zero-padded)."""
    nz = iws[I_NZ]
    og = iws[I_G]
    oh = iws[I_H]
    oz = iws[I_GZ]
    ohz = iws[I_HZ]
    for i in range(kz):
        for c in range(nz):
            ws[og + n * i + c] = ws[oz + 4 * i + c]
        for c in range(nz, n):
            ws[og + n * i + c] = 0.0
        ws[oh + i] = ws[ohz + i]


@numba.njit(cache=True, nogil=True)
def _advance(ws: np.ndarray, iws: np.ndarray, x: np.ndarray) -> int:  # pragma: no cover
    """Advance the sequential solve to its next level QP (see :func:`lex_step`)."""
    om = iws[I_META]
    n_hard = iws[om]
    n_lev = iws[om + 1]
    kk = iws[om + 2]
    op = iws[I_PROB]
    o_ub = op + 4 * kk
    o_lb = op + 5 * kk
    mu = ws[F_MU]
    fix = ws[F_FIX]
    og = iws[I_GFIX]
    oh = iws[I_HFIX]
    if iws[I_LEVEL] < 0:
        for i in range(4 * n_hard):
            ws[og + i] = ws[op + i]
        for i in range(n_hard):
            ws[oh + i] = ws[o_ub + i]
        iws[I_NFIX] = n_hard
        iws[I_NZ] = 4
        for i in range(16):
            ws[F_Z + i] = 0.0
        for i in range(4):
            ws[F_Z + 5 * i] = 1.0
            ws[F_V0 + i] = 0.0
            ws[F_VCUR + i] = 0.0
        iws[I_LEVEL] = 0
        iws[I_PENDING] = 0
        iws[I_CALLS] = 0
    pending = iws[I_PENDING]
    if pending:
        n = iws[I_N]
        if x.size != n:
            return ERR_NONFINITE
        for j in range(n):
            if not math.isfinite(x[j]):
                return ERR_NONFINITE
        k = iws[I_K]
        oq_g = iws[I_G]
        oq_h = iws[I_H]
        worst = -np.inf
        for i in range(k):
            s = 0.0
            for j in range(n):
                s += ws[oq_g + n * i + j] * x[j]
            s -= ws[oq_h + i]
            if s > worst:
                worst = s
        if worst > _FEASIBILITY:
            ws[F_WORST] = worst
            return ERR_INFEASIBLE
        iws[I_PENDING] = 0
        iws[I_CALLS] += 1
        nz = iws[I_NZ]
        # v = v0 + Z z (z the first nz entries of x)
        for r in range(4):
            s = ws[F_V0 + r]
            for c in range(nz):
                s += ws[F_Z + 4 * r + c] * x[c]
            ws[F_VCUR + r] = s
        if pending == 3:
            return DONE
        if pending == 1:
            _restrict(ws, iws, iws[I_LM], iws[I_M])
        else:
            m = iws[I_M]
            ola = iws[I_LA]
            olb = iws[I_LB]
            olm = iws[I_LM]
            nfix = iws[I_NFIX]
            tight = 0
            for i in range(m):
                a = ola + 4 * i
                s = (
                    ws[a] * ws[F_VCUR]
                    + ws[a + 1] * ws[F_VCUR + 1]
                    + ws[a + 2] * ws[F_VCUR + 2]
                    + ws[a + 3] * ws[F_VCUR + 3]
                ) - ws[olb + i]
                sl = s if s > 0.0 else 0.0
                if sl > _IMPLICIT_EQ:
                    # an implicit equality: its reduced row leaves the free space
                    if tight != i:
                        for c in range(4):
                            ws[olm + 4 * tight + c] = ws[olm + 4 * i + c]
                    tight += 1
                else:
                    for c in range(4):
                        ws[og + 4 * nfix + c] = ws[a + c]
                    ws[oh + nfix] = ws[olb + i] + sl + fix
                    nfix += 1
            iws[I_NFIX] = nfix
            if tight:
                _restrict(ws, iws, olm, tight)
        for r in range(4):
            ws[F_V0 + r] = ws[F_VCUR + r]
    li = iws[I_LEVEL]
    while li < n_lev:
        nz = iws[I_NZ]
        if nz == 0:
            return DONE
        kind = iws[om + 3 + 3 * li]
        start = iws[om + 4 + 3 * li]
        stop = iws[om + 5 + 3 * li]
        m = stop - start
        li += 1
        iws[I_LEVEL] = li
        ola = iws[I_LA]
        olb = iws[I_LB]
        olm = iws[I_LM]
        sign = -1.0 if kind == LOWER else 1.0
        o_b = o_lb if kind == LOWER else o_ub
        for i in range(m):
            src = op + 4 * (start + i)
            for c in range(4):
                ws[ola + 4 * i + c] = sign * ws[src + c]
            ws[olb + i] = sign * ws[o_b + start + i]
        v0a = ws[F_V0]
        v0b = ws[F_V0 + 1]
        v0c = ws[F_V0 + 2]
        v0d = ws[F_V0 + 3]
        if kind != EQUALITY:
            ok = True
            for i in range(m):
                a = ola + 4 * i
                s = (
                    ws[a] * ws[F_VCUR]
                    + ws[a + 1] * ws[F_VCUR + 1]
                    + ws[a + 2] * ws[F_VCUR + 2]
                    + ws[a + 3] * ws[F_VCUR + 3]
                )
                if not s <= ws[olb + i] + fix:
                    ok = False
                    break
            if ok:  # already met: the rows join the fixed ones
                nfix = iws[I_NFIX]
                for i in range(m):
                    for c in range(4):
                        ws[og + 4 * (nfix + i) + c] = ws[ola + 4 * i + c]
                    ws[oh + nfix + i] = ws[olb + i] + fix
                iws[I_NFIX] = nfix + m
                continue
        # The level's rows in the free space, A Z (stride 4).
        scale = 0.0
        for i in range(m):
            a = ola + 4 * i
            for c in range(nz):
                s = (
                    ws[a] * ws[F_Z + c]
                    + ws[a + 1] * ws[F_Z + 4 + c]
                    + ws[a + 2] * ws[F_Z + 8 + c]
                    + ws[a + 3] * ws[F_Z + 12 + c]
                )
                ws[olm + 4 * i + c] = s
                scale += s * s
        oqp = iws[I_P]
        oqq = iws[I_Q]
        oqg = iws[I_G]
        oqh = iws[I_H]
        iws[I_QPLEVEL] = li - 1
        iws[I_M] = m
        if kind == EQUALITY:
            if scale <= _NO_ASK:
                continue
            kz = _reduce(ws, iws)
            for p in range(nz):
                for t in range(nz):
                    s = 0.0
                    for i in range(m):
                        s += ws[olm + 4 * i + p] * ws[olm + 4 * i + t]
                    ws[oqp + nz * p + t] = s / scale + (mu if p == t else 0.0)
                s = 0.0
                for i in range(m):
                    a = ola + 4 * i
                    rhs = ws[olb + i] - (
                        ws[a] * v0a + ws[a + 1] * v0b + ws[a + 2] * v0c + ws[a + 3] * v0d
                    )
                    s += ws[olm + 4 * i + p] * rhs
                zv = (
                    ws[F_Z + p] * v0a
                    + ws[F_Z + 4 + p] * v0b
                    + ws[F_Z + 8 + p] * v0c
                    + ws[F_Z + 12 + p] * v0d
                )
                ws[oqq + p] = -s / scale + mu * zv
            _qp_reduced(ws, iws, nz, kz)
            iws[I_PENDING] = 1
            return _emit(ws, iws, nz, kz)
        # A violated inequality level: min 1/2 |w|^2 + mu/2 |v0 + Z z|^2
        # s.t. the fixed rows, A (v0 + Z z) - w <= b.
        kz = _reduce(ws, iws)
        n = nz + m
        for p in range(n):
            for t in range(n):
                ws[oqp + n * p + t] = 0.0
            ws[oqp + n * p + p] = mu if p < nz else 1.0
        for p in range(nz):
            zv = (
                ws[F_Z + p] * v0a
                + ws[F_Z + 4 + p] * v0b
                + ws[F_Z + 8 + p] * v0c
                + ws[F_Z + 12 + p] * v0d
            )
            ws[oqq + p] = mu * zv
        for p in range(nz, n):
            ws[oqq + p] = 0.0
        _qp_reduced(ws, iws, n, kz)
        for i in range(m):
            row = oqg + n * (kz + i)
            for c in range(nz):
                ws[row + c] = ws[olm + 4 * i + c]
            for c in range(m):
                ws[row + nz + c] = -1.0 if c == i else 0.0
            a = ola + 4 * i
            ws[oqh + kz + i] = ws[olb + i] - (
                ws[a] * v0a + ws[a + 1] * v0b + ws[a + 2] * v0c + ws[a + 3] * v0d
            )
        iws[I_PENDING] = 2
        return _emit(ws, iws, n, kz + m)
    if li == n_lev:
        iws[I_LEVEL] = n_lev + 1
        nz = iws[I_NZ]
        if nz > 0:
            # The remaining freedom: the minimum-norm velocity.
            kz = _reduce(ws, iws)
            oqp = iws[I_P]
            oqq = iws[I_Q]
            for p in range(nz):
                for t in range(nz):
                    ws[oqp + nz * p + t] = 1.0 if p == t else 0.0
                ws[oqq + p] = (
                    ws[F_Z + p] * ws[F_V0]
                    + ws[F_Z + 4 + p] * ws[F_V0 + 1]
                    + ws[F_Z + 8 + p] * ws[F_V0 + 2]
                    + ws[F_Z + 12 + p] * ws[F_V0 + 3]
                )
            _qp_reduced(ws, iws, nz, kz)
            iws[I_QPLEVEL] = n_lev
            iws[I_PENDING] = 3
            return _emit(ws, iws, nz, kz)
    return DONE


@numba.njit(cache=True, nogil=True)
def _status(ws: np.ndarray, iws: np.ndarray) -> None:  # pragma: no cover - compiled
    """Each task's residual and activity at the answer, the polygon's support, the backward excess.

    The operations of
    :meth:`~hqp_caging.control.hqp.problem.HierarchicalProblem.task_status`
    (tolerance 1e-7) and of the polygon and backward parts of ``hard_status``,
    in their order, on the stack's rows: written at ``ws[iws[I_OUT]:]`` as
    the largest support of the speed polygon over both vessels, the largest
    backward row's excess (``-inf`` without one), then each level's residual,
    then each level's active flag (1.0 / 0.0).
    """
    om = iws[I_META]
    n_hard = iws[om]
    n_lev = iws[om + 1]
    kk = iws[om + 2]
    op = iws[I_PROB]
    o_ub = op + 4 * kk
    o_lb = op + 5 * kk
    out = iws[I_OUT]
    sides = iws[I_SIDES]
    v0 = ws[F_VCUR]
    v1 = ws[F_VCUR + 1]
    v2 = ws[F_VCUR + 2]
    v3 = ws[F_VCUR + 3]
    tol = _ACTIVE_TOL
    for li in range(n_lev):
        start = iws[om + 4 + 3 * li]
        stop = iws[om + 5 + 3 * li]
        acc = 0.0
        on = False
        for i in range(start, stop):
            src = op + 4 * i
            lo = ws[o_lb + i]
            up = ws[o_ub + i]
            a = ws[src] * v0 + ws[src + 1] * v1 + ws[src + 2] * v2 + ws[src + 3] * v3
            if lo == up or a >= up - tol or a <= lo + tol:
                on = True
            err = lo - a if a < lo else (a - up if a > up else 0.0)
            acc += err * err
        ws[out + 2 + li] = math.sqrt(acc)
        ws[out + 2 + n_lev + li] = 1.0 if on else 0.0
    best = -np.inf
    for j in range(sides):
        src = op + 4 * j
        nx = ws[src]
        ny = ws[src + 1]
        a = nx * v0 + ny * v1
        if a > best:
            best = a
        a = nx * v2 + ny * v3
        if a > best:
            best = a
    ws[out] = best
    worst = -np.inf
    for i in range(2 * sides, n_hard):
        src = op + 4 * i
        a = ws[src] * v0 + ws[src + 1] * v1 + ws[src + 2] * v2 + ws[src + 3] * v3 - ws[o_ub + i]
        if a > worst:
            worst = a
    ws[out + 1] = worst


@numba.njit(cache=True, nogil=True)
def lex_begin(
    ws: np.ndarray, iws: np.ndarray, prob: np.ndarray, meta: np.ndarray
) -> int:  # pragma: no cover - compiled
    """Start a solve of the stack ``prob`` with levels ``meta`` (see module doc).

    Copies both into the workspace; returns 0, or :data:`ERR_SIZE` when the
    workspace is too small. The first :func:`lex_step` then runs the loop.
    """
    op = iws[I_PROB]
    om = iws[I_META]
    if op + prob.size > iws[I_PROB_END] or om + meta.size > iws.size:
        return ERR_SIZE
    if meta[2] > iws[I_CAP_FIX]:
        return ERR_SIZE
    for li in range(meta[1]):
        if meta[5 + 3 * li] - meta[4 + 3 * li] > iws[I_CAP_M]:
            return ERR_SIZE
    for i in range(prob.size):
        ws[op + i] = prob[i]
    for i in range(meta.size):
        iws[om + i] = meta[i]
    iws[I_SIDES] = -1
    iws[I_LEVEL] = -1
    return 0


@numba.njit(cache=True, nogil=True)
def lex_begin_packed(
    fin: np.ndarray, ws: np.ndarray, iws: np.ndarray, size: int
) -> int:  # pragma: no cover - compiled
    """Start a solve of the tasks packed in ``fin``, and evaluate its answer at the end.

    ``fin``: the input of the fused DAQP merge
    (:mod:`~hqp_caging.control.hqp.backends._daqp_kernel`: a header of 8
    entries, per task its kind, its number of rows, its rows and targets,
    the polygon's normals last), of which the first ``size`` entries are
    the tasks. The stack is written as
    :func:`~hqp_caging.control.hqp.problem.build_problem` writes it (speed
    polygon, backward rows, task rows with their bounds, every row kept),
    and :func:`_status` runs when the solve is done. Returns 0 (the first
    :func:`lex_step` then runs the loop), :data:`ERR_INPUT` (the rows and
    targets do not add up to ``size`` entries) or :data:`ERR_SIZE` (the
    workspace is too small).
    """
    nt = int(fin[0])
    back = fin[1] != 0.0
    sides = int(fin[7])
    offset = fin[6]
    nrm_at = fin.size - 2 * sides
    p = 8
    mt = 0
    for _ in range(nt):
        if p + 2 > size:
            return ERR_INPUT
        m = int(fin[p + 1])
        mt += m
        p += 2 + 5 * m
    if p != size:
        return ERR_INPUT
    n_speed = 2 * sides
    n_hard = n_speed + (2 if back else 0)
    kk = n_hard + mt
    op = iws[I_PROB]
    om = iws[I_META]
    if op + 6 * kk > iws[I_PROB_END] or om + 3 + 3 * nt > iws.size or kk > iws[I_CAP_FIX]:
        return ERR_SIZE
    o_ub = op + 4 * kk
    o_lb = op + 5 * kk
    inf = np.inf
    _polygon_rows(ws, op, o_ub, o_lb, fin, nrm_at, sides, offset)
    if back:
        q = op + 4 * n_speed
        ws[q] = fin[2]
        ws[q + 1] = fin[3]
        ws[q + 2] = 0.0
        ws[q + 3] = 0.0
        ws[q + 4] = 0.0
        ws[q + 5] = 0.0
        ws[q + 6] = fin[2]
        ws[q + 7] = fin[3]
        ws[o_ub + n_speed] = fin[4]
        ws[o_ub + n_speed + 1] = fin[4]
        ws[o_lb + n_speed] = -inf
        ws[o_lb + n_speed + 1] = -inf
    iws[om] = n_hard
    iws[om + 1] = nt
    iws[om + 2] = kk
    k = n_hard
    p = 8
    widest = 0
    for t in range(nt):
        kind = int(fin[p])
        m = int(fin[p + 1])
        rows_at = p + 2
        tg_at = rows_at + 4 * m
        p = tg_at + m
        if m > widest:
            widest = m
        iws[om + 3 + 3 * t] = EQUALITY if kind == 0 else (UPPER if kind == 1 else LOWER)
        iws[om + 4 + 3 * t] = k
        for i in range(m):
            src = rows_at + 4 * i
            dst = op + 4 * k
            ws[dst] = fin[src]
            ws[dst + 1] = fin[src + 1]
            ws[dst + 2] = fin[src + 2]
            ws[dst + 3] = fin[src + 3]
            g = fin[tg_at + i]
            if kind == 0:
                ws[o_lb + k] = g
                ws[o_ub + k] = g
            elif kind == 1:
                ws[o_lb + k] = -inf
                ws[o_ub + k] = g
            else:
                ws[o_lb + k] = g
                ws[o_ub + k] = inf
            k += 1
        iws[om + 5 + 3 * t] = k
    if widest > iws[I_CAP_M]:
        return ERR_SIZE
    iws[I_SIDES] = sides
    iws[I_LEVEL] = -1
    return 0


@numba.njit(cache=True, nogil=True)
def lex_step(ws: np.ndarray, iws: np.ndarray, x: np.ndarray) -> int:  # pragma: no cover
    """Advance the sequential solve to its next level QP (see module doc).

    ``x``: the solution of the QP handed out by the previous call (ignored
    by the first call after :func:`lex_begin` or :func:`lex_begin_packed`). Returns
    ``1 + n + 65536 k`` when a QP of ``n`` variables and ``k`` rows is ready,
    :data:`DONE` when the velocity is at ``ws[F_VCUR:F_VCUR + 4]`` (after a
    packed start, with :func:`_status` written), :data:`ERR_NONFINITE` or
    :data:`ERR_INFEASIBLE` (violation in ``ws[F_WORST]``) when the solution
    of level ``iws[I_QPLEVEL]`` is unusable.
    """
    code = _advance(ws, iws, x)
    if code == DONE and iws[I_SIDES] >= 0:
        _status(ws, iws)
    return code


light_cache_load(
    tightest_of_groups,
    _reduce,
    _restrict,
    _emit,
    _qp_reduced,
    _advance,
    _status,
    lex_begin,
    lex_begin_packed,
    lex_step,
)
