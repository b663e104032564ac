"""The speed polygon's hard rows, compiled and inlined into the one-pass merge kernels.

Shared by the fused DAQP merge (:mod:`hqp_caging.control.hqp.backends._daqp_kernel`)
and the compiled level loop (:mod:`hqp_caging.control.hqp._lex_kernel`). Cached
next to this file.
"""

from __future__ import annotations

import numba
import numpy as np

from hqp_caging._jit import light_cache_load

__all__ = ["polygon_rows"]


@numba.njit(cache=True, nogil=True, inline="always")
def polygon_rows(
    out: np.ndarray,
    a_at: int,
    ub_at: int,
    lb_at: int,
    fin: np.ndarray,
    nrm_at: int,
    sides: int,
    offset: float,
) -> None:  # pragma: no cover - compiled
    """Write each vessel's ``sides``-gon speed rows n . v_i <= ``offset`` [m/s] into ``out``.

    The unit normals are ``fin[nrm_at:]`` as (x, y) pairs; the rows (four words
    each: the port vessel's ``sides`` rows, then the starboard's) go to
    ``out[a_at:]``, their upper bounds to ``out[ub_at:]`` and their lower
    bounds (-inf) to ``out[lb_at:]``.
    """
    inf = np.inf
    for j in range(sides):
        nx = fin[nrm_at + 2 * j]
        ny = fin[nrm_at + 2 * j + 1]
        p = a_at + 4 * j
        out[p] = nx
        out[p + 1] = ny
        out[p + 2] = 0.0
        out[p + 3] = 0.0
        p = a_at + 4 * (sides + j)
        out[p] = 0.0
        out[p + 1] = 0.0
        out[p + 2] = nx
        out[p + 3] = ny
        out[ub_at + j] = offset
        out[ub_at + sides + j] = offset
        out[lb_at + j] = -inf
        out[lb_at + sides + j] = -inf


light_cache_load(polygon_rows)
