"""Loading numba's cached kernels without its full start-up (shared by sim and control).

A numba dispatcher with ``cache=True`` loads its machine code from
``__pycache__`` on its first call; before that, numba refreshes its whole
compiler context once per process: it imports every lowering registry of
the library (``numba.np.arraymath``, ``linalg``, the typed containers, ...),
and ``numba.np.arraymath`` imports ``scipy.linalg`` for its BLAS check. A
cached kernel needs none of that: its code is already linked, and the
symbols it calls (numba's C helpers and math functions) are registered when
numba's CPU context is created. It only needs numba's runtime (NRT), whose
initialisation is what the refresh does first.

:func:`light_cache_load` gives each dispatcher a cache loader that
initialises the runtime and loads the cached code without that refresh. A
cache miss (a fresh install, a changed source, another CPU) then compiles as
before: numba's compiler refreshes the context itself. If numba's private
attributes used here are missing (another numba version), nothing is changed;
if the light load raises, numba's own loader runs.
"""

from __future__ import annotations

import logging
from typing import Any

__all__ = ["light_cache_load"]

log = logging.getLogger(__name__)


def light_cache_load(*dispatchers: Any) -> None:
    """Let each numba ``dispatcher`` (``cache=True``) load its cache without the context refresh.

    Call it right after the dispatchers are defined, before their first call.
    Dispatchers without a cache, or a numba without the attributes used here,
    are left as they are.
    """
    try:
        from numba.core.caching import Cache
        from numba.core.runtime import nrt
    except ImportError:  # pragma: no cover - numba without these modules
        return
    full = getattr(Cache, "load_overload", None)
    for disp in dispatchers:
        cache = getattr(disp, "_cache", None)
        if not isinstance(cache, Cache) or full is None:
            continue
        if not hasattr(cache, "_load_overload") or not hasattr(
            cache, "_guard_against_spurious_io_errors"
        ):
            continue
        cache.load_overload = _LightLoader(cache, full, nrt.rtsys)  # type: ignore[method-assign]


class _LightLoader:
    """``cache.load_overload`` without ``target_context.refresh()`` (falls back to ``full``)."""

    def __init__(self, cache: Any, full: Any, rtsys: Any) -> None:
        self._cache = cache
        self._full = full
        self._rtsys = rtsys

    def __call__(self, sig: Any, target_context: Any) -> Any:
        cache = self._cache
        try:
            self._rtsys.initialize(target_context)
            with cache._guard_against_spurious_io_errors():
                return cache._load_overload(sig, target_context)
        except Exception as exc:  # numba's errors have no common root
            log.debug("light cache load failed (%s: %s); numba's own loader", type(exc), exc)
        return self._full(cache, sig, target_context)
