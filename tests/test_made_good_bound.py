"""experiments/made_good_bound.py: the perfect follower's flying time on lines and arcs."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from hqp_caging.guidance import SpeedProfile

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "made_good_bound.py"


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("made_good_bound", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_straight_line_is_flown_at_the_cruise_speed() -> None:
    mod = _script()
    pts = np.column_stack([np.linspace(0.0, 30.0, 31), np.zeros(31)])
    profile = SpeedProfile(1.2, 1.2, 12.0, 1.2, 7.0)
    assert mod.flying_time(pts, profile, 1.2, 7.0) == pytest.approx(30.0 / 1.2)


def test_an_arc_is_flown_at_the_turn_cap() -> None:
    mod = _script()
    r, n = 12.0, 200
    a = np.linspace(0.0, math.pi, n + 1)
    pts = np.column_stack([r * np.cos(a), r * np.sin(a)])
    profile = SpeedProfile(1.2, 1.2, 12.0, 1.2, 7.0)
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    cap = 1.2 / (1.0 + 7.0 / r)
    # the end segments see half the joint curvature: a slightly faster start and end
    t = mod.flying_time(pts, profile, 1.2, 7.0)
    assert length / 1.2 < t <= length / cap * (1.0 + 1e-9)
    assert t == pytest.approx(length / cap, rel=0.02)


def test_the_slow_down_to_the_arrival_speed_lengthens_the_flight() -> None:
    mod = _script()
    pts = np.column_stack([np.linspace(0.0, 30.0, 301), np.zeros(301)])
    profile = SpeedProfile(0.8, 0.2, 12.0, 1.2, 7.0)
    # 18 m at 0.8 m/s, then 12 m at a speed falling linearly from 0.8 to 0.2:
    # integral of ds / (0.2 + 0.6 s / 12) over [0, 12] = 12 / 0.6 ln(0.8 / 0.2)
    expected = 18.0 / 0.8 + 12.0 / 0.6 * math.log(4.0)
    assert mod.flying_time(pts, profile, 1.2, 7.0) == pytest.approx(expected, rel=1e-3)
