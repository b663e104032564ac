"""HQP backends, registered by name (import registers them; the qpsolvers ones on first need).

``DEFAULT_BACKEND`` is the fastest backend that is verified against the
reference; :func:`default_chain` lists the accurate installed backends,
fastest first (``hqp-caging bench`` prints the timings), as the fallback
chain.
"""

import importlib

from hqp_caging.control.hqp.backends import (  # noqa: F401  (imported to register)
    casadi_backend,
    clarabel_cone,
    daqp_hier,
)
from hqp_caging.control.hqp.backends.registry import (
    BackendSpec,
    available_backends,
    get_backend,
    get_spec,
    register_backend,
    register_provider,
    registered_backends,
)
from hqp_caging.control.merger import DEFAULT_BACKEND

# The qpsolvers backends (importing qpsolvers loads scipy.sparse) register on first need.
register_provider(
    lambda: importlib.import_module("hqp_caging.control.hqp.backends.qpsolvers_backend")
)

__all__ = [
    "DEFAULT_BACKEND",
    "BackendSpec",
    "available_backends",
    "default_chain",
    "get_backend",
    "get_spec",
    "register_backend",
    "registered_backends",
]

#: First backend of the HQP merger.
#: Fallback order, fastest first (see ``hqp-caging bench``). OSQP is accurate
#: when it converges, but at the tolerances that keep hard bounds to 1e-7 it
#: often does not, and it is the slowest: registered, left out of the chain.
_CHAIN_ORDER = ("daqp-hier", "quadprog", "daqp", "casadi", "piqp", "clarabel", "proxqp")


def default_chain() -> list[str]:
    """Accurate installed backends in fallback order."""
    avail = set(available_backends())
    return [b for b in _CHAIN_ORDER if b in avail and get_spec(b).accurate]
