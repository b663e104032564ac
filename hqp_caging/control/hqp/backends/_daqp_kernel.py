"""The compiled (numba) part of the fused DAQP merge: stack, DAQP call and checks in one kernel.

Imported only by :mod:`hqp_caging.control.hqp.backends.daqp_fused`, after it
has made DAQP's symbols visible to numba's linker
(``llvmlite.binding.load_library_permanently``): the kernel calls
``daqp_quadprog`` by name, so its machine code can be cached (``cache=True``,
next to this file) and loaded by a later process without compiling.

Every float is computed with the same operations in the same order as the
Python path it replaces (:func:`~hqp_caging.control.hqp.problem.build_problem`,
:meth:`~hqp_caging.control.hqp.problem.HierarchicalProblem.task_status`,
:func:`~hqp_caging.control.hqp.backends.daqp_hier.dependent_active_rows`, the
polygon part of
:meth:`~hqp_caging.control.hqp.problem.HierarchicalProblem.hard_status`),
compiled without ``fastmath``, so the results are the same bit for bit.

Input ``fin`` (float64), written by the caller:

* ``[0:8]``: number of tasks, backward rows (1.0 or 0.0), the backward rows'
  entries ``-cos(axis), -sin(axis)``, their bound, the hard tolerance [m/s], the
  polygon's offset, its number of sides K;
* then per task: its kind (0 equality, 1 upper, 2 lower), its number of rows
  m, its rows (4 m floats), its targets (m floats);
* the last 2 K entries: the polygon's outward normals ``(x, y)``.

Workspace ``fws`` (float64), written by the kernel: ``[0:4]`` the solution
(DAQP writes it), ``[4]`` DAQP's exit flag, ``[5]`` the largest polygon
support over both vessels, ``[6]`` the largest backward row's excess, ``[7]``
DAQP's setup + solve time [s]; ``[8:8+n]`` each task's residual, then each
task's active flag (1.0/0.0); then the stack ``M``, ``ub``, ``lb``, DAQP's
multipliers and the rank test's basis. ``mem`` (int64): DAQP's problem and
result structs, at :data:`SETTINGS_WORD` the settings' address, from
:data:`INT_WORD` on the int32 senses and break points.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from numba import types

from hqp_caging._jit import light_cache_load
from hqp_caging.control._gram_schmidt import extend_basis as _extend_basis
from hqp_caging.control.hqp._rows import polygon_rows as _polygon_rows

__all__ = ["INT_WORD", "OUT_HEAD", "SETTINGS_WORD", "STRUCT_WORDS", "fused_merge"]

#: The output words before the per-task residuals (see module doc).
OUT_HEAD = 8
#: int64 words of ``mem`` per struct (DAQPProblem / DAQPResult and padding).
STRUCT_WORDS = 48
#: ``mem`` word that holds the settings' address.
SETTINGS_WORD = 2 * STRUCT_WORDS
#: ``mem`` word where the int32 senses, then the break points, start.
INT_WORD = SETTINGS_WORD + 8

_SOFT = 8
_ACTIVE_TOL = 1e-7
_LAM_PAD = 64  # spare multiplier words past m

#: ``void daqp_quadprog(DAQPResult*, DAQPProblem*, DAQPSettings*)``, the
#: pointers passed as integers (the same registers on x86-64 and arm64).
_daqp_quadprog: Any = types.ExternalFunction(
    "daqp_quadprog", types.void(types.intp, types.intp, types.intp)
)


@numba.njit(cache=True, nogil=True)
def fused_merge(
    fin: np.ndarray, fws: np.ndarray, mem: np.ndarray, size: int
) -> int:  # pragma: no cover - compiled
    """Stack, solve and check the first ``size`` input entries (see module doc).

    Returns 0 when the answer can be used as it is and no speed row is near
    its bound (not saturated, every hard bound kept); 7 when it can be used
    if the caller's check of the speed bound (with ``math.hypot``, as the
    Python path) passes. Otherwise the caller takes the Python path: 1
    (DAQP's exit flag < 1), 2 (a non-finite solution), 3 (the active task
    rows are linearly dependent), 5 (the rows and targets do not add up to
    ``size`` entries), 6 (the buffers are too small), 8 (a backward row
    broken by more than the hard tolerance).
    """
    nt = int(fin[0])
    back = fin[1] != 0.0
    sides = int(fin[7])
    offset = fin[6]
    nrm_at = fin.size - 2 * sides
    # First pass over the tasks: the number of task rows, and whether one
    # is all zeros (then, as in without_zero_rows, the zero rows are left
    # out of DAQP's stack and a level left with no row has no break point).
    n_in = size
    mt = 0
    zeros = 0
    p = 8
    for _ in range(nt):
        if p + 2 > n_in:
            return 5
        size = int(fin[p + 1])
        mt += size
        for i in range(size):
            src = p + 2 + 4 * i
            if src + 4 > n_in:
                return 5
            r0 = fin[src]
            r1 = fin[src + 1]
            r2 = fin[src + 2]
            r3 = fin[src + 3]
            if r0 == 0.0 and r1 == 0.0 and r2 == 0.0 and r3 == 0.0:
                zeros += 1
        p += 2 + 5 * size
    if p != n_in:
        return 5
    n_speed = 2 * sides
    n_hard = n_speed + (2 if back else 0)
    m = n_hard + mt - zeros
    base = OUT_HEAD + 2 * nt
    a_at = base
    ub_at = a_at + 4 * m
    lb_at = ub_at + m
    lam_at = lb_at + m
    mi = mem.view(np.int32)
    sense_at = 2 * INT_WORD
    brk_at = sense_at + m
    if lam_at + m + _LAM_PAD + 16 > fws.size or brk_at + nt + 1 > mi.size:
        return 6
    inf = np.inf
    # Hard rows: the speed polygon of each vessel, then the backward rows.
    _polygon_rows(fws, a_at, ub_at, lb_at, fin, nrm_at, sides, offset)
    if back:
        ax = fin[2]
        ay = fin[3]
        tol = fin[4]
        p = a_at + 4 * n_speed
        fws[p] = ax
        fws[p + 1] = ay
        fws[p + 2] = 0.0
        fws[p + 3] = 0.0
        fws[p + 4] = 0.0
        fws[p + 5] = 0.0
        fws[p + 6] = ax
        fws[p + 7] = ay
        fws[ub_at + n_speed] = tol
        fws[ub_at + n_speed + 1] = tol
        fws[lb_at + n_speed] = -inf
        fws[lb_at + n_speed + 1] = -inf
    for i in range(n_hard):
        mi[sense_at + i] = 0
    # Task rows, their bounds and senses; the break points.
    mi[brk_at] = n_hard
    nh = 1
    k = n_hard
    p = 8
    for _ in range(nt):
        kind = int(fin[p])
        size = int(fin[p + 1])
        rows_at = p + 2
        tg_at = rows_at + 4 * size
        p = tg_at + size
        kept = 0
        for i in range(size):
            src = rows_at + 4 * i
            r0 = fin[src]
            r1 = fin[src + 1]
            r2 = fin[src + 2]
            r3 = fin[src + 3]
            if zeros and r0 == 0.0 and r1 == 0.0 and r2 == 0.0 and r3 == 0.0:
                continue
            dst = a_at + 4 * k
            fws[dst] = r0
            fws[dst + 1] = r1
            fws[dst + 2] = r2
            fws[dst + 3] = r3
            g = fin[tg_at + i]
            if kind == 0:
                fws[lb_at + k] = g
                fws[ub_at + k] = g
            elif kind == 1:
                fws[lb_at + k] = -inf
                fws[ub_at + k] = g
            else:
                fws[lb_at + k] = g
                fws[ub_at + k] = inf
            mi[sense_at + k] = _SOFT
            k += 1
            kept += 1
        if kept or not zeros:
            mi[brk_at + nh] = mi[brk_at + nh - 1] + kept
            nh += 1
    # DAQP's problem (mem[0:]) and result (mem[STRUCT_WORDS:]) structs.
    w = fws.ctypes.data
    wm = mem.ctypes.data
    mi[0] = 4  # n
    mi[1] = m
    mi[2] = 0  # ms
    mem[2] = 0  # H
    mem[3] = 0  # f
    mem[4] = w + 8 * a_at  # A
    mem[5] = w + 8 * ub_at  # bupper
    mem[6] = w + 8 * lb_at  # blower
    mem[7] = wm + 4 * sense_at  # sense
    mem[8] = wm + 4 * brk_at  # break_points
    mi[18] = nh  # nh
    mi[19] = 0  # problem_type
    res = STRUCT_WORDS
    mem[res] = w  # x
    mem[res + 1] = w + 8 * lam_at  # lam
    _daqp_quadprog(wm + 8 * res, wm, mem[SETTINGS_WORD])
    flag = mi[2 * res + 8]
    fws[4] = flag
    mf = mem.view(np.float64)
    fws[7] = mf[res + 7] + mf[res + 6]
    if flag < 1:
        return 1
    v0 = fws[0]
    v1 = fws[1]
    v2 = fws[2]
    v3 = fws[3]
    if not (math.isfinite(v0) and math.isfinite(v1) and math.isfinite(v2) and math.isfinite(v3)):
        return 2
    # Each task's active rows and residual (task_status, on every row as
    # the evaluations give them); the rank test on the active rows other
    # than zero rows (dependent_active_rows, Gram-Schmidt as extend_basis).
    tol = _ACTIVE_TOL
    n_active = 0
    q = lam_at + m + _LAM_PAD  # the orthonormal basis, 4 x 4
    rank_short = False
    p = 8
    for t in range(nt):
        kind = int(fin[p])
        size = int(fin[p + 1])
        rows_at = p + 2
        tg_at = rows_at + 4 * size
        p = tg_at + size
        acc = 0.0
        on = False
        for i in range(size):
            src = rows_at + 4 * i
            r0 = fin[src]
            r1 = fin[src + 1]
            r2 = fin[src + 2]
            r3 = fin[src + 3]
            g = fin[tg_at + i]
            if kind == 0:
                lo = g
                up = g
            elif kind == 1:
                lo = -inf
                up = g
            else:
                lo = g
                up = inf
            a = r0 * v0 + r1 * v1 + r2 * v2 + r3 * v3
            if lo == up or a >= up - tol or a <= lo + tol:
                on = True
                if not (r0 == 0.0 and r1 == 0.0 and r2 == 0.0 and r3 == 0.0):
                    n_active += 1
                    if n_active <= 4 and not rank_short:
                        rank_short = _extend_basis(fws, q, n_active - 1, r0, r1, r2, r3)
            err = lo - a if a < lo else (a - up if a > up else 0.0)
            acc += err * err
        fws[OUT_HEAD + t] = math.sqrt(acc)
        fws[OUT_HEAD + nt + t] = 1.0 if on else 0.0
    if n_active > 4 or (n_active >= 2 and rank_short):
        return 3
    # The polygon's support of each vessel's velocity (max over every side,
    # equal to the max over the three sides nearest its bearing) and the
    # backward rows' excess.
    best = -inf
    for j in range(sides):
        nx = fin[nrm_at + 2 * j]
        ny = fin[nrm_at + 2 * j + 1]
        a = nx * v0 + ny * v1
        if a > best:
            best = a
        a = nx * v2 + ny * v3
        if a > best:
            best = a
    fws[5] = best
    worst = -inf
    if back:
        p = a_at + 4 * n_speed
        b = fws[ub_at + n_speed]
        a = fws[p] * v0 + fws[p + 1] * v1 + fws[p + 2] * v2 + fws[p + 3] * v3 - b
        if a > worst:
            worst = a
        a = fws[p + 4] * v0 + fws[p + 5] * v1 + fws[p + 6] * v2 + fws[p + 7] * v3 - b
        if a > worst:
            worst = a
    fws[6] = worst
    # The Python path's hard check: with every speed clearly below the
    # polygon's apothem (the squared norms with a 1e-9 relative margin, far
    # more than math.hypot's and the squares' rounding), its largest speed
    # excess is 0.0 and no speed row is active.
    gate = offset - _ACTIVE_TOL
    s2 = max(v0 * v0 + v1 * v1, v2 * v2 + v3 * v3)
    if gate > 0.0 and s2 < gate * gate * (1.0 - 1e-9):
        if worst > fin[5]:
            return 8
        return 0
    return 7


light_cache_load(fused_merge)
