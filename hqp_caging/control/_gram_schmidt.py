"""Gram-Schmidt on four floats, compiled and inlined into the merge kernels.

Shared by the compiled NSB merge (:mod:`hqp_caging.control._nsb_kernel`) and
the fused DAQP merge (:mod:`hqp_caging.control.hqp.backends._daqp_kernel`):
the same float operations in the same order as
:func:`hqp_caging.control.linalg.extend_basis`, so that both
kernels stay bit-identical to the Python paths. Cached next to this file.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hqp_caging._jit import light_cache_load
from hqp_caging.control.linalg import RANK_TOL as _RANK_TOL

__all__ = ["extend_basis", "project_out"]


@numba.njit(cache=True, nogil=True, inline="always")
def project_out(
    fws: np.ndarray, q: int, nb: int, w0: float, w1: float, w2: float, w3: float
) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """``w`` minus its components along the ``nb`` orthonormal rows at ``fws[q:]``.

    One classical Gram-Schmidt pass, one row after the other.
    """
    for b in range(nb):
        qb = q + 4 * b
        q0 = fws[qb]
        q1 = fws[qb + 1]
        q2 = fws[qb + 2]
        q3 = fws[qb + 3]
        c = q0 * w0 + q1 * w1 + q2 * w2 + q3 * w3
        w0 -= c * q0
        w1 -= c * q1
        w2 -= c * q2
        w3 -= c * q3
    return w0, w1, w2, w3


@numba.njit(cache=True, nogil=True, inline="always")
def extend_basis(
    fws: np.ndarray, q: int, nb: int, r0: float, r1: float, r2: float, r3: float
) -> bool:  # pragma: no cover - compiled
    """Add a row to the ``nb`` orthonormal rows at ``fws[q:]``; True if it adds nothing.

    The arithmetic of :func:`~hqp_caging.control.linalg.extend_basis`.
    """
    scale2 = r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3
    if scale2 == 0.0:
        return True
    w0, w1, w2, w3 = project_out(fws, q, nb, r0, r1, r2, r3)
    nrm2 = w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3
    if nrm2 < 0.5 * scale2:  # cancellation: project again
        w0, w1, w2, w3 = project_out(fws, q, nb, w0, w1, w2, w3)
        nrm2 = w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3
    nrm = math.sqrt(nrm2)
    s = math.sqrt(scale2)
    if nrm > _RANK_TOL * (s if s > 1.0 else 1.0):
        qb = q + 4 * nb
        fws[qb] = w0 / nrm
        fws[qb + 1] = w1 / nrm
        fws[qb + 2] = w2 / nrm
        fws[qb + 3] = w3 / nrm
        return False
    return True


light_cache_load(project_out, extend_basis)
