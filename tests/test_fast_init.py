"""``fast_init``: the faster constructor of the frozen records built every tick."""

from __future__ import annotations

import copy
import dataclasses
import inspect
import math
import pickle
from dataclasses import dataclass, field

import pytest

from hqp_caging._types import fast_init
from hqp_caging.control.merger import VelocityLimits
from hqp_caging.errors import ConfigError, StateError
from hqp_caging.guidance.los import GuidanceReference
from hqp_caging.guidance.path import Pose


@dataclass(frozen=True)
class _Plain:
    x: float
    d: tuple[float, float] = (1.0, 2.0)
    items: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not math.isfinite(self.x):
            raise ValueError("x")


@fast_init
@dataclass(frozen=True)
class _Fast:
    x: float
    d: tuple[float, float] = (1.0, 2.0)
    items: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not math.isfinite(self.x):
            raise ValueError("x")


def test_fast_init_builds_the_same_frozen_record() -> None:
    """Same fields, defaults, default factories (a new list each time), signature,
    __post_init__ check, frozenness, replace, copy and pickle as the dataclass's own."""
    for args, kwargs in (((1.0,), {}), ((2.0, (3.0, 4.0)), {}), ((), {"x": 5.0, "items": [1]})):
        fast, plain = _Fast(*args, **kwargs), _Plain(*args, **kwargs)  # type: ignore[arg-type]
        assert dataclasses.astuple(fast) == dataclasses.astuple(plain)
        assert repr(fast).replace("_Fast", "_Plain") == repr(plain)
    assert _Fast(1.0).items is not _Fast(1.0).items
    assert list(inspect.signature(_Fast).parameters) == list(inspect.signature(_Plain).parameters)
    with pytest.raises(ValueError, match="x"):
        _Fast(math.nan)
    with pytest.raises(dataclasses.FrozenInstanceError):
        _Fast(1.0).x = 2.0  # type: ignore[misc]
    one = _Fast(1.0, (0.0, 0.0), [7])
    assert dataclasses.replace(one, x=3.0) == _Fast(3.0, (0.0, 0.0), [7])
    assert copy.deepcopy(one) == one
    assert pickle.loads(pickle.dumps(one)) == one


def test_fast_init_refuses_what_it_does_not_build() -> None:
    """Only frozen dataclasses without slots, with plain init fields."""

    @dataclass
    class Mutable:
        x: float

    @dataclass(frozen=True, slots=True)
    class Slotted:
        x: float

    @dataclass(frozen=True)
    class NoInit:
        x: float = field(default=0.0, init=False)

    for cls in (Mutable, Slotted, NoInit, int):
        with pytest.raises(TypeError):
            fast_init(cls)


def test_records_built_every_tick_still_check_their_fields() -> None:
    """The tick records keep their checks (VelocityLimits, Pose) and their values."""
    with pytest.raises(ConfigError, match="v_max"):
        VelocityLimits(v_max=-1.0)
    with pytest.raises(StateError, match=r"pose\.x"):
        Pose(math.inf, 0.0, 0.0)
    assert VelocityLimits(1.2, 0.5) == VelocityLimits(v_max=1.2, backward_axis=0.5)
    ref = GuidanceReference(*range(13))
    assert [getattr(ref, f.name) for f in dataclasses.fields(ref)] == list(range(13))
