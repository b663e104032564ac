"""The compiled (numba) NSB merge: activation, composition, saturation and residuals in one kernel.

Imported only by :mod:`hqp_caging.control.nsb` when numba is installed. The
kernel runs :meth:`~hqp_caging.control.nsb.NSBMerger.merge_evaluated`'s
arithmetic (``_decide``, ``_add``, ``extend_basis`` and the residuals) with the
same operations in the same order, compiled without ``fastmath`` (no fused
multiply-adds, no reassociation), so its results are the same bit for bit.
It declines (returns a non-zero code, and the caller takes the Python path
from the start) where the Python path would use an operation it does not
repeat exactly: a block of more than two rows (numpy's SVD) or a damped
pseudo-inverse (a row set whose smallest singular value is below
``DAMPING_EPS``: Python's ``**``). Cached next to this file (``cache=True``).

Input ``fin`` (float64), written by the caller:

* ``[0:4]``: number of tasks n, the speed bound [m/s], saturation on (1.0 /
  0.0), directional activation (1.0 / 0.0);
* then per task that can add a block (equality tasks and violated set-based
  tasks, in priority order): its kind (0 equality, 1 upper, 2 lower), its
  number of rows m (1 or 2), its rows (4 m floats), its targets (m floats),
  its violated flags (m floats, 1.0 / 0.0).

Output ``fws`` (float64): ``[0:4]`` the stacked velocity, ``[4]`` saturated
(1.0 / 0.0), ``[5:5+n]`` each task's block flag (1.0: active), then each
task's residual (0.0 when not active); past ``5 + 2 n`` the kernel's
workspace (the velocity and the directional probe's, the row bases, the
blocks' row masks, the tasks' offsets), ``WORK_WORDS + 4 n`` entries in all.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hqp_caging._jit import light_cache_load
from hqp_caging.control._gram_schmidt import extend_basis as _extend_basis
from hqp_caging.control._gram_schmidt import project_out as _project_out
from hqp_caging.control.linalg import DAMPING_EPS as _EPS

__all__ = ["OUT_HEAD", "WORK_WORDS", "nsb_merge"]

#: Output words before the per-task flags.
OUT_HEAD = 5
#: Output and workspace words besides the four per task (see module doc).
WORK_WORDS = OUT_HEAD + 40

_OK = 0
_DECLINE = 1  # a block the kernel does not repeat exactly: take the Python path
_BAD_INPUT = 2  # entries that do not add up to the input's size


@numba.njit(cache=True, nogil=True, inline="always")
def _pinv(
    fin: np.ndarray, rows_at: int, tg_at: int, mask: int
) -> tuple[int, float, float, float, float]:  # pragma: no cover - compiled
    """J^+ target of the selected rows (``mask``: bit i = row i), undamped.

    nsb._add's one-row formula, nsb._pinv's two-row formula (of which the
    barycenter's written-out form is the same operations); code 1 where
    either would damp.
    """
    if mask == 3:
        a0 = fin[rows_at]
        a1 = fin[rows_at + 1]
        a2 = fin[rows_at + 2]
        a3 = fin[rows_at + 3]
        b0 = fin[rows_at + 4]
        b1 = fin[rows_at + 5]
        b2 = fin[rows_at + 6]
        b3 = fin[rows_at + 7]
        g00 = a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3
        g01 = a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3
        g11 = b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3
        half_tr = 0.5 * (g00 + g11)
        disc = math.sqrt(max(half_tr * half_tr - (g00 * g11 - g01 * g01), 0.0))
        smin = math.sqrt(max(half_tr - disc, 0.0))
        if not smin >= _EPS:
            return _DECLINE, 0.0, 0.0, 0.0, 0.0
        a = g00 + 0.0
        b = g01
        d = g11 + 0.0
        det = a * d - b * b
        if det <= 0.0:  # J = 0 (not reached: smin >= eps)
            return _OK, 0.0, 0.0, 0.0, 0.0
        x0 = fin[tg_at]
        x1 = fin[tg_at + 1]
        y0 = (d * x0 - b * x1) / det
        y1 = (a * x1 - b * x0) / det
        return (
            _OK,
            y0 * a0 + y1 * b0,
            y0 * a1 + y1 * b1,
            y0 * a2 + y1 * b2,
            y0 * a3 + y1 * b3,
        )
    i = 0 if mask == 1 else 1
    src = rows_at + 4 * i
    r0 = fin[src]
    r1 = fin[src + 1]
    r2 = fin[src + 2]
    r3 = fin[src + 3]
    s2 = r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3
    if s2 > 0.0:
        smin = math.sqrt(s2)
        if not smin >= _EPS:
            return _DECLINE, 0.0, 0.0, 0.0, 0.0
        k = fin[tg_at + i] / (s2 + 0.0)
        return _OK, k * r0, k * r1, k * r2, k * r3
    return _OK, 0.0, 0.0, 0.0, 0.0


@numba.njit(cache=True, nogil=True, inline="always")
def _add(
    fin: np.ndarray,
    rows_at: int,
    tg_at: int,
    mask: int,
    fws: np.ndarray,
    v_at: int,
    b_at: int,
    nb: int,
    saturate: bool,
    v_max: float,
) -> tuple[int, bool]:  # pragma: no cover - compiled
    """nsb._add: ``v += alpha N c`` in place at ``fws[v_at:]``; (code, whether alpha < 1)."""
    code, c0, c1, c2, c3 = _pinv(fin, rows_at, tg_at, mask)
    if code != _OK:
        return code, False
    c0, c1, c2, c3 = _project_out(fws, b_at, nb, c0, c1, c2, c3)
    v0 = fws[v_at]
    v1 = fws[v_at + 1]
    v2 = fws[v_at + 2]
    v3 = fws[v_at + 3]
    if not saturate:
        fws[v_at] = v0 + c0
        fws[v_at + 1] = v1 + c1
        fws[v_at + 2] = v2 + c2
        fws[v_at + 3] = v3 + c3
        return _OK, False
    alpha = 1.0
    vv = v_max * v_max
    cc = c0 * c0 + c1 * c1
    if not cc <= 1e-30:
        uc = v0 * c0 + v1 * c1
        slack = vv - (v0 * v0 + v1 * v1)
        root = (-uc + math.sqrt(uc * uc + cc * (0.0 if slack < 0.0 else slack))) / cc
        if root < alpha:
            alpha = 0.0 if root < 0.0 else root
    cc = c2 * c2 + c3 * c3
    if not cc <= 1e-30:
        uc = v2 * c2 + v3 * c3
        slack = vv - (v2 * v2 + v3 * v3)
        root = (-uc + math.sqrt(uc * uc + cc * (0.0 if slack < 0.0 else slack))) / cc
        if root < alpha:
            alpha = 0.0 if root < 0.0 else root
    if alpha < 1.0 - 1e-12:
        fws[v_at] = v0 + alpha * c0
        fws[v_at + 1] = v1 + alpha * c1
        fws[v_at + 2] = v2 + alpha * c2
        fws[v_at + 3] = v3 + alpha * c3
        return _OK, True
    fws[v_at] = v0 + c0
    fws[v_at + 1] = v1 + c1
    fws[v_at + 2] = v2 + c2
    fws[v_at + 3] = v3 + c3
    return _OK, False


@numba.njit(cache=True, nogil=True, inline="always")
def _extend(
    fin: np.ndarray, rows_at: int, mask: int, fws: np.ndarray, b_at: int, nb: int
) -> int:  # pragma: no cover - compiled
    """linalg.extend_basis with the selected rows; returns the new rank."""
    for i in range(2):
        if not (mask >> i) & 1:
            continue
        src = rows_at + 4 * i
        r0 = fin[src]
        r1 = fin[src + 1]
        r2 = fin[src + 2]
        r3 = fin[src + 3]
        if nb < 4 and not _extend_basis(fws, b_at, nb, r0, r1, r2, r3):
            nb += 1
    return nb


@numba.njit(cache=True, nogil=True)
def nsb_merge(fin: np.ndarray, fws: np.ndarray, size: int) -> int:  # pragma: no cover - compiled
    """Merge the first ``size`` input entries (see module doc); 0 when ``fws`` holds the answer.

    Otherwise the caller takes the Python path: 1 (a block the kernel does
    not repeat exactly), 2 (the entries do not add up to ``size``), 3 (the
    output buffer is too small).
    """
    nt = int(fin[0])
    if size < 4 or nt < 0:
        return _BAD_INPUT
    v_max = fin[1]
    saturate = fin[2] != 0.0
    directional = fin[3] != 0.0
    if fws.size < WORK_WORDS + 4 * nt:
        return 3
    flags = OUT_HEAD
    resid = OUT_HEAD + nt
    v_at = OUT_HEAD + 2 * nt  # v, then the probe's pv
    pv_at = v_at + 4
    b_at = pv_at + 4  # the row basis (4 x 4), then the probe's copy
    pb_at = b_at + 16
    mask_at = pb_at + 16  # each task's block rows (bit i: row i), 0: no block
    at_at = mask_at + nt  # each task's offset in fin
    # Each task's offset and kind; the last task that can still add a block.
    p = 4
    last_set = -1
    last_any = -1
    for k in range(nt):
        if p + 2 > size:
            return _BAD_INPUT
        m = int(fin[p + 1])
        if m < 1 or m > 2:
            return _DECLINE
        if p + 2 + 6 * m > size:
            return _BAD_INPUT
        fws[at_at + k] = p
        fws[mask_at + k] = 0.0
        if fin[p] == 0.0:
            last_any = k
        else:
            bad = False
            for i in range(m):
                if fin[p + 2 + 5 * m + i] != 0.0:
                    bad = True
            if bad:
                last_set = k
                last_any = k
        p += 2 + 6 * m
    if p != size:
        return _BAD_INPUT
    for j in range(4):
        fws[v_at + j] = 0.0
    nb = 0
    saturated = False
    for k in range(nt):
        if k > last_any:
            break
        p = int(fws[at_at + k])
        kind = fin[p]
        m = int(fin[p + 1])
        rows_at = p + 2
        tg_at = rows_at + 4 * m
        bad_at = tg_at + m
        mask = 3 if m == 2 else 1
        if kind != 0.0:
            # the violated rows (the task is in the input only if one is)
            mask = 0
            for i in range(m):
                if fin[bad_at + i] != 0.0:
                    mask |= 1 << i
            if mask == 0:
                continue
            if directional:
                for j in range(4):
                    fws[pv_at + j] = fws[v_at + j]
                for j in range(4 * nb):
                    fws[pb_at + j] = fws[b_at + j]
                pnb = nb
                psat = saturated
                n_lower = 0
                for e in range(k + 1, nt):
                    if fin[int(fws[at_at + e])] == 0.0:
                        n_lower += 1
                j = 0
                for e in range(k + 1, nt):
                    pe = int(fws[at_at + e])
                    if fin[pe] != 0.0:
                        continue
                    me = int(fin[pe + 1])
                    emask = 3 if me == 2 else 1
                    code, cut = _add(
                        fin, pe + 2, pe + 2 + 4 * me, emask, fws, pv_at, pb_at, pnb, saturate, v_max
                    )
                    if code != _OK:
                        return code
                    psat = psat or cut
                    if j != n_lower - 1:
                        pnb = _extend(fin, pe + 2, emask, fws, pb_at, pnb)
                    j += 1
                p0 = fws[pv_at]
                p1 = fws[pv_at + 1]
                p2 = fws[pv_at + 2]
                p3 = fws[pv_at + 3]
                keep = 0
                for i in range(m):
                    if not (mask >> i) & 1:
                        continue
                    src = rows_at + 4 * i
                    rate = fin[src] * p0 + fin[src + 1] * p1 + fin[src + 2] * p2 + fin[src + 3] * p3
                    if kind == 1.0:
                        if rate > fin[tg_at + i]:
                            keep |= 1 << i
                    elif rate < fin[tg_at + i]:
                        keep |= 1 << i
                if keep == 0:
                    if k == last_set:  # nothing below can switch on: the probe is final
                        for e in range(k + 1, nt):
                            pe = int(fws[at_at + e])
                            if fin[pe] == 0.0:
                                fws[mask_at + e] = 3.0 if int(fin[pe + 1]) == 2 else 1.0
                        for j2 in range(4):
                            fws[v_at + j2] = fws[pv_at + j2]
                        saturated = psat
                        break
                    continue
                mask = keep
        fws[mask_at + k] = mask
        code, cut = _add(fin, rows_at, tg_at, mask, fws, v_at, b_at, nb, saturate, v_max)
        if code != _OK:
            return code
        saturated = saturated or cut
        if k != last_any:
            nb = _extend(fin, rows_at, mask, fws, b_at, nb)
    v0 = fws[v_at]
    v1 = fws[v_at + 1]
    v2 = fws[v_at + 2]
    v3 = fws[v_at + 3]
    fws[0] = v0
    fws[1] = v1
    fws[2] = v2
    fws[3] = v3
    fws[4] = 1.0 if saturated else 0.0
    # The residuals of the blocks (merge_evaluated: one row written out, else summed).
    for k in range(nt):
        mask = int(fws[mask_at + k])
        if mask == 0:
            fws[flags + k] = 0.0
            fws[resid + k] = 0.0
            continue
        p = int(fws[at_at + k])
        m = int(fin[p + 1])
        rows_at = p + 2
        tg_at = rows_at + 4 * m
        fws[flags + k] = 1.0
        if mask != 3:
            i = 0 if mask == 1 else 1
            src = rows_at + 4 * i
            err = (fin[src] * v0 + fin[src + 1] * v1 + fin[src + 2] * v2 + fin[src + 3] * v3) - fin[
                tg_at + i
            ]
            fws[resid + k] = math.sqrt(err * err)
            continue
        acc = 0.0
        for i in range(2):
            src = rows_at + 4 * i
            err = (fin[src] * v0 + fin[src + 1] * v1 + fin[src + 2] * v2 + fin[src + 3] * v3) - fin[
                tg_at + i
            ]
            acc += err * err
        fws[resid + k] = math.sqrt(acc)
    return _OK


light_cache_load(nsb_merge, _pinv, _add, _extend)
