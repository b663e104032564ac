"""Registry of HQP backends, selected by name.

Each backend module registers a :class:`BackendSpec` at import time; nothing
in the code dispatches on backend names. :func:`available_backends` lists the
registered backends whose solver is installed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from hqp_caging.control.hqp.solver import HierarchySolver
from hqp_caging.errors import UnknownBackendError

__all__ = [
    "BackendSpec",
    "available_backends",
    "get_backend",
    "get_spec",
    "register_backend",
    "register_provider",
    "registered_backends",
]


@dataclass(frozen=True)
class BackendSpec:
    """How to build one backend.

    Attributes:
        name: registry name (``"daqp-hier"``, ``"osqp"``, ...).
        factory: builds a fresh solver instance.
        installed: tells whether the underlying package can be imported.
        description: one line for ``hqp-caging bench`` and the docs.
        accurate: verified to 1e-5 of the reference on the benchmark set and
            to 1e-6 on the hard speed bounds; only accurate backends enter the
            default fallback chain.
        supports_cone: takes the exact speed cone as well as the polygon.
    """

    name: str
    factory: Callable[[], HierarchySolver]
    installed: Callable[[], bool]
    description: str
    accurate: bool = True
    supports_cone: bool = False


_REGISTRY: dict[str, BackendSpec] = {}
#: Loaders of backends registered on first need (see :func:`register_provider`).
_PROVIDERS: list[Callable[[], object]] = []


def register_provider(load: Callable[[], object]) -> None:
    """Register backends later: ``load`` runs before the registry is next listed or misses a name.

    For backends whose registration needs a heavy import (qpsolvers and
    scipy): a mission on the default backend never pays for it. Names
    registered before ``load`` runs keep their spec, as if ``load`` had run first.
    """
    _PROVIDERS.append(load)


def _load_providers() -> None:
    while _PROVIDERS:
        load = _PROVIDERS.pop(0)
        earlier = dict(_REGISTRY)
        load()
        _REGISTRY.update(earlier)


def register_backend(spec: BackendSpec) -> None:
    """Add (or replace) a backend in the registry."""
    _REGISTRY[spec.name] = spec


def registered_backends() -> list[str]:
    """Every registered name, installed or not, in registration order."""
    _load_providers()
    return list(_REGISTRY)


def available_backends() -> list[str]:
    """Registered backends whose solver package is installed."""
    _load_providers()
    return [name for name, spec in _REGISTRY.items() if spec.installed()]


def get_spec(name: str, field: str = "backend") -> BackendSpec:
    """Return the spec of an installed backend.

    Args:
        name: backend name.
        field: name of the setting reported in the error (e.g. ``"--solver"``).

    Raises:
        UnknownBackendError: if ``name`` is not registered or not installed.
    """
    spec = _REGISTRY.get(name)
    if spec is None and _PROVIDERS:
        _load_providers()
        spec = _REGISTRY.get(name)
    if spec is None or not spec.installed():
        raise UnknownBackendError(name, available_backends(), field=field)
    return spec


def get_backend(name: str) -> HierarchySolver:
    """Build the backend registered as ``name``.

    Raises:
        UnknownBackendError: if ``name`` is not registered or not installed.
    """
    return get_spec(name).factory()
