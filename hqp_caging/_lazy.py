"""Lazy package attributes (PEP 562): a name loads its module on first use."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_getattr"]


def lazy_getattr(package: str, names: Mapping[str, str]) -> Callable[[str], Any]:
    """The module ``__getattr__`` of ``package`` for the lazily exported ``names``.

    Args:
        package: the package's ``__name__``.
        names: exported name -> the module that defines it.

    The returned function imports the defining module on first access, stores
    the value in the package's namespace (later accesses do not come back
    here) and raises AttributeError for any other name.
    """

    def _getattr(name: str) -> Any:
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)
        return value

    return _getattr
