"""A Gram-Schmidt pass on four floats, compiled and inlined into the merge kernels.

Shared by the compiled NSB merge (:mod:`hqp_caging.control._nsb_kernel`) and
the fused DAQP merge (:mod:`hqp_caging.control.hqp.backends._daqp_kernel`):
the same float operations in the same order as
:func:`hqp_caging.control.linalg.extend_basis`'s projection, so that both
kernels stay bit-identical to the Python paths. Cached next to this file.
"""

from __future__ import annotations

import numba
import numpy as np

from hqp_caging._jit import light_cache_load

__all__ = ["project_out"]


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


light_cache_load(project_out)
