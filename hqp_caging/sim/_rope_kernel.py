"""Compiled inner step of the lumped-mass rope (numba): :func:`rope_substep`.

This is the arithmetic of one linearised backward-Euler rope step with its
active-set iteration, exactly as :mod:`hqp_caging.sim.rope` documents it
(the physics, the scheme and its stability are described there, once). It
lives in its own module because it is written in the subset of Python that
numba compiles: scalar loops over the N + 1 nodes on complex numbers
(x + i y), no Python objects (the same algorithm as numpy array operations
is dominated by call overhead on arrays of about twenty nodes).

The linear system (M - h C - h^2 K) dv = h (F + h K v) of the interior nodes is
symmetric positive definite and block tridiagonal with 2 x 2 blocks; it is
factored by a banded Cholesky of half-bandwidth 3 (:func:`_band_cholesky`),
and the floating object's two velocity unknowns, coupled to a few rows by
active contacts, are eliminated with a Schur complement (bordered system).

Compiled on first use and cached on disk (``cache=True``: numba writes the
machine code next to this file, in ``__pycache__``); :func:`warm_up` makes that
first call when a rope is built (:mod:`hqp_caging.sim.jit`).

Units as in :mod:`hqp_caging.sim.rope`: m, s, kg, N; world frame ENU.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hqp_caging._jit import light_cache_load
from hqp_caging._types import FloatArray
from hqp_caging.sim.jit import warm_up_once

__all__ = ["rope_substep"]

#: Floor of a segment length or tangent norm, against division by zero [m].
EPS_LEN = 1e-9


@njit(cache=True)
def _band_cholesky(ab: FloatArray, nd: int) -> int:  # pragma: no cover - compiled
    """In-place Cholesky of a symmetric band matrix, lower storage, half-bandwidth 3.

    ``ab[r, j]`` holds A[j + r, j] (LAPACK ``dpbtrf`` lower layout); on return it
    holds L with A = L L^T in the same layout. Returns 0, or j + 1 if the leading
    minor of order j + 1 is not positive definite (like LAPACK's ``info``).
    """
    for j in range(nd):
        s = ab[0, j]
        for k in range(max(0, j - 3), j):
            lj = ab[j - k, k]
            s -= lj * lj
        if not s > 0.0:  # also catches NaN
            return j + 1
        d = math.sqrt(s)
        ab[0, j] = d
        for i in range(j + 1, min(nd, j + 4)):
            s = ab[i - j, j]
            for k in range(max(0, i - 3), j):
                s -= ab[i - k, k] * ab[j - k, k]
            ab[i - j, j] = s / d
    return 0


@njit(cache=True)
def _band_solve(ab: FloatArray, nd: int, x: FloatArray, ncol: int) -> None:  # pragma: no cover
    """Solve L L^T y = x in place for the first ``ncol`` columns of ``x`` (nd, ncol)."""
    for col in range(ncol):
        for j in range(nd):  # forward: L z = x
            s = x[j, col]
            for k in range(max(0, j - 3), j):
                s -= ab[j - k, k] * x[k, col]
            x[j, col] = s / ab[0, j]
        for j in range(nd - 1, -1, -1):  # backward: L^T y = z
            s = x[j, col]
            for i in range(j + 1, min(nd, j + 4)):
                s -= ab[i - j, j] * x[i, col]
            x[j, col] = s / ab[0, j]


@njit(cache=True)
def rope_substep(  # pragma: no cover - compiled
    h: float,
    Z: np.ndarray,
    W: np.ndarray,
    cur: np.ndarray,
    rope_par: FloatArray,
    tension: FloatArray,
    side: FloatArray,
    has_obj: bool,
    obj_par: FloatArray,
    obj_state: np.ndarray,
    hulls: FloatArray,
    hull_force: FloatArray,
    stats: FloatArray,
) -> int:
    """One implicit rope (and object) step of length ``h`` [s], in place.

    Args:
        h: step [s].
        Z: (N + 1,) complex node positions [m]; the two ends already hold the
            attachment points at the start of the step. Updated to the end of step.
        W: (N + 1,) complex node velocities [m/s]; ends hold the attachment
            velocities (constant over the step). Updated.
        cur: (N + 1,) complex water velocity at the nodes [m/s].
        rope_par: (k [N/m], c [N s/m], l0 [m], m_int [kg], c_t l0, c_n l0 [N s^2/m^2],
            w0 [m/s], max_iterations) with k = EA / l0, c = C / l0.
        tension: (N,) out: segment tensions at the end of the step [N].
        side: (N,) the object's side memory per segment (+1 left of a -> b, -1 right,
            0 unknown); read and updated.
        has_obj: whether there is a floating object.
        obj_par: (reach [m], margin [m], effective mass [kg], k_c [N/m], c_c [N s/m],
            Fx, Fy [N], Dxx, Dxy, Dyy [N s/m]): rope-object reach (disk radius + half
            the rope diameter), contact margin for this step, contact spring and
            damper, and the object's drag force and Jacobian D = -dF/dv.
        obj_state: (2,) complex: object position [m] and velocity [m/s]; updated.
        hulls: (H, 5) hull contact candidates (gap [m], nx, ny, vx, vy [m/s]).
        hull_force: (H,) out: normal contact force on each hull candidate [N]
            (0 when not pushing); the force on the hull is -f n.
        stats: (9,) out: f0.x, f0.y, f1.x, f1.y (forces on the two ends [N]),
            iterations, converged (1/0), rope contact force [N], hull contact force [N],
            largest segment tension [N].

    Returns:
        0, or LAPACK-like ``info`` > 0 if the implicit matrix was not positive
        definite (non-finite input); positions and velocities are then left as
        they were (apart from the ends the caller set).
    """
    n = Z.shape[0] - 1
    k = rope_par[0]
    c = rope_par[1]
    l0 = rope_par[2]
    m_int = rope_par[3]
    dr_t = rope_par[4]
    dr_n = rope_par[5]
    w0 = rope_par[6]
    max_iter = int(rope_par[7])
    hh = h * h
    # ---- segments: geometry, tensions and the unmasked implicit blocks
    e = np.empty(n, dtype=np.complex128)
    dvs = np.empty(n, dtype=np.complex128)
    edot = np.empty(n)
    tel = np.empty(n)
    kg = np.empty(n)
    seg = np.empty((n, 3))
    t0 = np.empty(n)
    q = np.empty(n, dtype=np.complex128)
    lnmax = 0.0
    for s in range(n):
        d = Z[s + 1] - Z[s]
        ln = abs(d)
        if ln < EPS_LEN:
            ln = EPS_LEN
        if ln > lnmax:
            lnmax = ln
        es = d / ln
        e[s] = es
        dv = W[s + 1] - W[s]
        dvs[s] = dv
        ed = (dv * es.conjugate()).real  # strain rate x l0 [m/s]
        edot[s] = ed
        te = k * (ln - l0)  # elastic tension if taut (< 0: slack) [N]
        tel[s] = te
        g = max(te, 0.0) / ln  # geometric stiffness T / l [N/m]
        kgs = k - g
        kg[s] = kgs
        a1h = (0.5 * hh) * kgs + (0.5 * h * c)
        a2 = hh * g
        ee = es * es
        seg[s, 0] = a2 + a1h
        seg[s, 1] = a1h * ee.real
        seg[s, 2] = a1h * ee.imag
        t0[s] = te + c * ed
        q[s] = (h * (t0[s] + h * kgs * ed)) * es + a2 * dv
    # ---- drag at the interior nodes, split along the local tangent
    m = n - 1
    nd = 2 * m
    drag3 = np.empty((m, 3))
    b0 = np.empty(m, dtype=np.complex128)
    for j in range(m):
        tn = e[j] + e[j + 1]
        tl = abs(tn)
        if tl < EPS_LEN:
            tl = EPS_LEN
        tn = tn / tl
        wr = (W[j + 1] - cur[j + 1]) * tn.conjugate()
        pa = wr.real  # along the tangent
        pn = wr.imag  # across
        apa = abs(pa)
        apn = abs(pn)
        fd = complex(dr_t * (apa + w0) * pa, dr_n * (apn + w0) * pn) * tn
        jt = dr_t * (2.0 * apa + w0)
        jn = dr_n * (2.0 * apn + w0)
        sd0 = (jt * 0.5 + jn * 0.5) * h
        sd1 = (jt * 0.5 - jn * 0.5) * h
        tt = tn * tn
        drag3[j, 0] = sd0 + m_int
        drag3[j, 1] = sd1 * tt.real
        drag3[j, 2] = sd1 * tt.imag
        b0[j] = -h * fd
    # ---- object and its contact candidates
    nh = hulls.shape[0]
    cmax = 2 * n + 1 + nh
    c_gap = np.zeros(cmax)
    c_n = np.zeros(cmax, dtype=np.complex128)
    c_a = np.zeros(cmax, dtype=np.int64)
    c_b = np.zeros(cmax, dtype=np.int64)
    c_wa = np.zeros(cmax)
    c_wb = np.zeros(cmax)
    c_hull = np.full(cmax, -1, dtype=np.int64)
    c_vel = np.zeros(cmax, dtype=np.complex128)
    c_on = np.zeros(cmax, dtype=np.bool_)
    c_jv0 = np.zeros(cmax)
    nc = 0
    zo = obj_state[0]
    wo = obj_state[1]
    kc = 0.0
    cc = 0.0
    sc = 0.0
    aoo0, aoo1, aoo2 = 1.0, 0.0, 1.0
    bo0 = 0j
    if has_obj:
        reach = obj_par[0]
        margin = obj_par[1]
        mo = obj_par[2]
        kc = obj_par[3]
        cc = obj_par[4]
        aoo0 = mo + h * obj_par[7]
        aoo1 = h * obj_par[8]
        aoo2 = mo + h * obj_par[9]
        bo0 = complex(h * obj_par[5], h * obj_par[6])
        # rope contacts: only segments with a node within reach are examined
        lim = 0.5 * lnmax + reach + margin
        dn = np.empty(n + 1)
        near = np.zeros(n + 1, dtype=np.bool_)
        anynear = False
        for j in range(n + 1):
            dn[j] = abs(zo - Z[j])
            if dn[j] < lim:
                near[j] = True
                anynear = True
        if not anynear:
            side[:] = 0.0
        else:
            covered = np.zeros(n, dtype=np.bool_)
            for s in range(n):
                if not (near[s] or near[s + 1]):
                    side[s] = 0.0  # forget segments that left the neighbourhood
                    continue
                a = Z[s]
                dseg = Z[s + 1] - a
                lseg = abs(dseg)
                if lseg < EPS_LEN:
                    continue
                u = dseg / lseg
                rs = (zo - a) * u.conjugate()
                t = rs.real / lseg
                sig = rs.imag  # signed distance, > 0 on the left of a -> b
                if 0.0 < t < 1.0:
                    sd = side[s]
                    if abs(sig) > reach or sd == 0.0:
                        sd = 1.0 if sig >= 0.0 else -1.0
                        side[s] = sd
                    gap = sd * sig - reach
                    if gap < margin:
                        c_gap[nc] = gap
                        c_n[nc] = 1j * sd * u
                        c_a[nc] = s
                        c_b[nc] = s + 1
                        c_wa[nc] = 1.0 - t
                        c_wb[nc] = t
                        nc += 1
                        covered[s] = True
                elif abs(sig) > reach + margin:
                    side[s] = 0.0
            # node contacts where no adjacent segment has an interior contact
            for j in range(n + 1):
                if not near[j]:
                    continue
                if (j >= 1 and covered[j - 1]) or (j < n and covered[j]):
                    continue
                dist = dn[j]
                gap = dist - reach
                if gap >= margin or dist < 1e-12:
                    continue
                c_gap[nc] = gap
                c_n[nc] = (zo - Z[j]) / dist
                if j < n:
                    c_a[nc] = j
                    c_b[nc] = j + 1
                    c_wa[nc] = 1.0
                else:
                    c_a[nc] = j - 1
                    c_b[nc] = j
                    c_wb[nc] = 1.0
                nc += 1
        for i in range(nh):
            c_gap[nc] = hulls[i, 0]
            c_n[nc] = complex(hulls[i, 1], hulls[i, 2])
            c_hull[nc] = i
            c_vel[nc] = complex(hulls[i, 3], hulls[i, 4])
            nc += 1
        sc = hh * kc + h * cc
        for i in range(nc):
            if c_hull[i] >= 0:
                rel = wo - c_vel[i]
            else:
                rel = wo - (c_wa[i] * W[c_a[i]] + c_wb[i] * W[c_b[i]])
            jv = c_n[i].real * rel.real + c_n[i].imag * rel.imag
            c_jv0[i] = jv
            c_on[i] = -kc * c_gap[i] - (cc + h * kc) * jv > 0.0  # predicted force now
    # ---- active-set iteration on taut segments and pushing contacts
    hkc = h * k + c
    act = t0 > 0.0
    used = act.copy()
    tnew = t0.copy()
    lam = np.zeros(cmax)
    used_on = np.zeros(cmax, dtype=np.bool_)
    dvi = np.zeros(m, dtype=np.complex128)
    dvo = 0j
    diag = np.empty((m, 3))
    off = np.zeros((m, 3))
    rhs = np.zeros((nd, 3))
    a_ro = np.zeros((nd, 2))
    ab = np.zeros((4, nd))
    converged = False
    iters = 0
    info = 0
    while iters < max_iter:
        iters += 1
        for j in range(m):
            fa = 1.0 if act[j] else 0.0
            fb = 1.0 if act[j + 1] else 0.0
            for r in range(3):
                diag[j, r] = (seg[j, r] * fa + seg[j + 1, r] * fb) + drag3[j, r]
                off[j, r] = seg[j + 1, r] * fb if j < m - 1 else 0.0
            bj = b0[j] + (q[j + 1] * fb - q[j] * fa)
            rhs[2 * j, 0] = bj.real
            rhs[2 * j + 1, 0] = bj.imag
        a_ro[:, :] = 0.0
        coupled = False
        s00, s01, s11 = aoo0, aoo1, aoo2
        bo = bo0
        for i in range(nc):
            if not c_on[i]:
                continue
            nrm = c_n[i]
            nx = nrm.real
            ny = nrm.imag
            rc = h * (-kc * c_gap[i] - (cc + h * kc) * c_jv0[i])
            snx = sc * nx
            sny = sc * ny
            s00 += snx * nx
            s01 += snx * ny
            s11 += sny * ny
            bo += rc * nrm
            if c_hull[i] >= 0:
                continue
            s_i = 0.5 * sc
            s_d = s_i * nrm * nrm
            for side_ in range(2):
                node = c_a[i] if side_ == 0 else c_b[i]
                wgt = c_wa[i] if side_ == 0 else c_wb[i]
                j = node - 1
                if 0 <= j < m and wgt != 0.0:
                    w2 = wgt * wgt
                    diag[j, 0] += w2 * s_i
                    diag[j, 1] += w2 * s_d.real
                    diag[j, 2] += w2 * s_d.imag
                    wrc = wgt * rc
                    rhs[2 * j, 0] -= wrc * nx
                    rhs[2 * j + 1, 0] -= wrc * ny
                    a_ro[2 * j, 0] -= wgt * snx * nx
                    a_ro[2 * j, 1] -= wgt * snx * ny
                    a_ro[2 * j + 1, 0] -= wgt * snx * ny
                    a_ro[2 * j + 1, 1] -= wgt * sny * ny
                    coupled = True
            j = c_a[i] - 1
            if j >= 0 and c_b[i] <= n - 1:
                # off-diagonal block + wa wb s n n^T (``off`` holds it with a minus sign)
                ww = c_wa[i] * c_wb[i]
                off[j, 0] -= ww * s_i
                off[j, 1] -= ww * s_d.real
                off[j, 2] -= ww * s_d.imag
        # band matrix, lower storage: ab[r, col] = A[col + r, col]
        for j in range(m):
            cx = 2 * j
            ab[0, cx] = diag[j, 0] + diag[j, 1]  # Dxx
            ab[1, cx] = diag[j, 2]  # Dxy
            ab[2, cx] = -(off[j, 0] + off[j, 1])  # Oxx
            ab[3, cx] = -off[j, 2]  # Oyx
            ab[0, cx + 1] = diag[j, 0] - diag[j, 1]  # Dyy
            ab[1, cx + 1] = -off[j, 2]  # Oxy
            ab[2, cx + 1] = -(off[j, 0] - off[j, 1])  # Oyy
            ab[3, cx + 1] = 0.0
        info = _band_cholesky(ab, nd)
        if info != 0:
            return info
        if not coupled:
            _band_solve(ab, nd, rhs, 1)
            for j in range(m):
                dvi[j] = complex(rhs[2 * j, 0], rhs[2 * j + 1, 0])
            if has_obj:
                det = s00 * s11 - s01 * s01
                dvo = complex(
                    (s11 * bo.real - s01 * bo.imag) / det, (s00 * bo.imag - s01 * bo.real) / det
                )
        else:
            # bordered system: A_rr [y, Z] = [b_r, A_ro], then the object's 2 x 2
            # Schur complement S = A_oo - A_ro^T Z
            for r in range(nd):
                rhs[r, 1] = a_ro[r, 0]
                rhs[r, 2] = a_ro[r, 1]
            _band_solve(ab, nd, rhs, 3)
            r0 = bo.real
            r1 = bo.imag
            for r in range(nd):
                c0 = a_ro[r, 0]
                c1 = a_ro[r, 1]
                if c0 == 0.0 and c1 == 0.0:
                    continue
                s00 -= c0 * rhs[r, 1]
                s01 -= c0 * rhs[r, 2]
                s11 -= c1 * rhs[r, 2]
                r0 -= c0 * rhs[r, 0]
                r1 -= c1 * rhs[r, 0]
            det = s00 * s11 - s01 * s01
            dox = (s11 * r0 - s01 * r1) / det
            doy = (s00 * r1 - s01 * r0) / det
            for j in range(m):
                dvi[j] = complex(
                    rhs[2 * j, 0] - dox * rhs[2 * j, 1] - doy * rhs[2 * j, 2],
                    rhs[2 * j + 1, 0] - dox * rhs[2 * j + 1, 1] - doy * rhs[2 * j + 1, 2],
                )
            dvo = complex(dox, doy)
        # predicted end-of-step tensions and contact forces -> active sets
        changed = False
        for s in range(n):
            da = dvi[s - 1] if s >= 1 else 0j
            db = dvi[s] if s < m else 0j
            tnew[s] = tel[s] + hkc * (edot[s] + ((db - da) * e[s].conjugate()).real)
            used[s] = act[s]
            na = tnew[s] > 0.0
            if na != act[s]:
                changed = True
            act[s] = na
        if nc > 0:
            won = wo + dvo
            for i in range(nc):
                if c_hull[i] >= 0:
                    rel = won - c_vel[i]
                else:
                    a = c_a[i]
                    b = c_b[i]
                    wa_ = W[a] + (dvi[a - 1] if 1 <= a <= m else 0j)
                    wb_ = W[b] + (dvi[b - 1] if 1 <= b <= m else 0j)
                    rel = won - (c_wa[i] * wa_ + c_wb[i] * wb_)
                jv = c_n[i].real * rel.real + c_n[i].imag * rel.imag
                lam[i] = -kc * (c_gap[i] + h * jv) - cc * jv
                used_on[i] = c_on[i]
                on = lam[i] > 0.0
                if on != c_on[i]:
                    c_on[i] = on
                    changed = True
        if not changed:
            converged = True
            break
    # ---- commit the step with the forces of the last solve
    for j in range(m):
        W[j + 1] += dvi[j]
    for j in range(n + 1):
        Z[j] += h * W[j]
    tmax = 0.0
    for s in range(n):
        ts = max(tnew[s], 0.0) if used[s] else 0.0
        tension[s] = ts
        if ts > tmax:
            tmax = ts
    e0 = e[0]
    e1 = e[n - 1]
    f0 = tension[0] * e0 + _end_drag(W[0], e0, cur[0], dr_t, dr_n, w0)
    f1 = -tension[n - 1] * e1 + _end_drag(W[n], e1, cur[n], dr_t, dr_n, w0)
    csum = 0.0
    hsum = 0.0
    hull_force[:] = 0.0
    if has_obj:
        wo = wo + dvo
        obj_state[1] = wo
        obj_state[0] = zo + h * wo
        for i in range(nc):
            f = lam[i]
            if not (used_on[i] and f > 0.0):
                continue
            if c_hull[i] >= 0:
                hull_force[c_hull[i]] = f
                hsum += f
                continue
            fn_ = f * c_n[i]
            csum += f
            if c_a[i] == 0:
                f0 -= c_wa[i] * fn_
            if c_b[i] == n:
                f1 -= c_wb[i] * fn_
    stats[0] = f0.real
    stats[1] = f0.imag
    stats[2] = f1.real
    stats[3] = f1.imag
    stats[4] = iters
    stats[5] = 1.0 if converged else 0.0
    stats[6] = csum
    stats[7] = hsum
    stats[8] = tmax
    return 0


@njit(cache=True)
def _end_drag(  # pragma: no cover - compiled
    w: complex, t: complex, cj: complex, dr_t: float, dr_n: float, w0: float
) -> complex:
    """Drag on the half segment at an end node (carried by the hull) [N].

    ``dr_t``, ``dr_n`` are the drag coefficients of a whole segment (c l0).
    """
    wr = (w - cj) * t.conjugate()
    ft = 0.5 * dr_t * (abs(wr.real) + w0) * wr.real
    fn = 0.5 * dr_n * (abs(wr.imag) + w0) * wr.imag
    return -complex(ft, fn) * t


light_cache_load(_band_cholesky, _band_solve, rope_substep, _end_drag)


def warm_up() -> None:
    """Load (after a fresh install: compile) :func:`rope_substep` now (see :mod:`.jit`)."""
    warm_up_once("rope_substep", _first_step)


def _first_step() -> None:
    """One :func:`rope_substep` call with the argument types ``RopeModel`` uses."""
    z = np.array([0.0, 1.0, 2.0], dtype=np.complex128)
    w = np.zeros(3, dtype=np.complex128)
    par = np.array([1.0e4, 200.0, 1.0, 0.06, 0.0, 0.1, 0.02, 2.0])
    obj = np.array([0.3, 0.05, 5.0, 2000.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    state = np.array([1.0 + 5.0j, 0j])
    hulls = np.array([[1.0, 0.0, 1.0, 0.0, 0.0]])
    rope_substep(
        0.1,
        z,
        w,
        w.copy(),
        par,
        np.zeros(2),
        np.zeros(2),
        True,
        obj,
        state,
        hulls,
        np.zeros(1),
        np.zeros(9),
    )
