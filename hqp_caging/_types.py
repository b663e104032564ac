"""Shared type aliases, and a faster constructor for frozen dataclasses built every tick."""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

__all__ = ["FloatArray", "IntArray", "fast_init"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int32]


_T = TypeVar("_T")
_FACTORY = object()  # marks an argument left to its field's default factory


def fast_init(cls: type[_T]) -> type[_T]:
    """Give a frozen dataclass an ``__init__`` that fills the instance dict directly.

    The dataclass's generated ``__init__`` of a frozen class sets each field
    through ``object.__setattr__`` (a call per field); the one made here takes
    the same arguments (names, order, defaults, default factories) and calls
    ``__post_init__`` likewise, so instances are the same, still frozen, and
    ``dataclasses.replace`` works as before. For records built at every merger
    tick. Apply it on top of ``@dataclass(frozen=True)`` (not with slots,
    ``init=False`` fields, ``InitVar`` or keyword-only fields).

    Raises:
        TypeError: ``cls`` is not such a dataclass.
    """
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen or "__slots__" in cls.__dict__:
        raise TypeError(f"{cls.__name__} is not a frozen dataclass without slots")
    names: list[str] = []
    lines: list[str] = []
    env: dict[str, Any] = {"_FACTORY": _FACTORY}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if (
            not f.init
            or f.kw_only
            or f._field_type is not dataclasses._FIELD  # type: ignore[attr-defined]
            or f.name in ("self", "_fi_dict", "_FACTORY")
            or f.name.startswith(("_d_", "_f_"))
        ):
            raise TypeError(f"{cls.__name__}.{f.name}: only plain init fields are supported")
        if f.default is not dataclasses.MISSING:
            env[f"_d_{f.name}"] = f.default
            names.append(f"{f.name}=_d_{f.name}")
            lines.append(f"    _fi_dict['{f.name}'] = {f.name}")
        elif f.default_factory is not dataclasses.MISSING:
            env[f"_f_{f.name}"] = f.default_factory
            names.append(f"{f.name}=_FACTORY")
            value = f"_f_{f.name}() if {f.name} is _FACTORY else {f.name}"
            lines.append(f"    _fi_dict['{f.name}'] = {value}")
        else:
            names.append(f.name)
            lines.append(f"    _fi_dict['{f.name}'] = {f.name}")
    if hasattr(cls, "__post_init__"):
        lines.append("    self.__post_init__()")
    src = f"def __init__(self, {', '.join(names)}):\n    _fi_dict = self.__dict__\n" + "\n".join(
        lines or ["    pass"]
    )
    exec(src, env)  # generated from the class's own field names
    init = env["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init  # type: ignore[method-assign]
    return cls
