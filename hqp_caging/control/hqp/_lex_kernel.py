"""Compiled (numba) duplicate-row grouping of the sequential solver's fixed rows.

Imported on first need by :mod:`hqp_caging.control.hqp.lexicographic` (which
keeps its Python loop when numba is not installed); compiled once and cached
next to this file (``cache=True``).
"""

from __future__ import annotations

import numba
import numpy as np

from hqp_caging._jit import light_cache_load

__all__ = ["tightest_of_groups"]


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


light_cache_load(tightest_of_groups)
