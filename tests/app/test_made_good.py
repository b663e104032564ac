"""Speeds made good: straight-line progress over a phase's time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hqp_caging.app.results import made_good, made_good_along, phase_tracks
from hqp_caging.app.runner import run_mission
from hqp_caging.app.scenario import default_scenario


def _first(approach: float, transport: float, release: float) -> dict[str, float]:
    return {"APPROACH": approach, "TRANSPORT": transport, "RELEASE": release}


def test_straight_runs_give_distance_over_time() -> None:
    """Barycenter from (0, 0) at t = 10 s; the object (carried) at (0, 40) at t = 60 s;
    the goal 30 m east of it reached at t = 110 s: 40/50 and 30/50 m/s."""
    t = np.arange(0.0, 120.0, 0.1)
    bary = np.column_stack([t, np.zeros_like(t), np.clip(t - 10.0, 0.0, 40.0)])
    carried = np.column_stack([t, np.clip(t - 60.0, 0.0, 30.0) * 0.6, np.full_like(t, 40.0)])
    a, b = made_good(_first(10.0, 60.0, 110.0), bary, carried, (30.0, 40.0))
    assert a == pytest.approx(40.0 / 50.0)
    assert b == pytest.approx(30.0 / 50.0)


def test_a_detour_lowers_the_speed_made_good() -> None:
    """The same end points reached later give less, whatever the path between."""
    t = np.arange(0.0, 200.0, 0.5)
    bary = np.column_stack([t, np.zeros_like(t), np.zeros_like(t)])
    carried = np.column_stack([t, np.zeros_like(t), np.full_like(t, 40.0)])
    fast, _ = made_good(_first(0.0, 50.0, math.nan), bary, carried, (0.0, 90.0))
    slow, none = made_good(_first(0.0, 100.0, math.nan), bary, carried, (0.0, 90.0))
    assert slow == pytest.approx(fast / 2.0)
    assert math.isnan(none)  # never released


def test_along_the_track_counts_the_detour() -> None:
    """An L-shaped approach (30 m east, then 40 m north in 70 s) and a straight transport:
    along the track 70/70 m/s, made good 50/70; the transport's object track 30 m in 30 s."""
    t = np.arange(0.0, 120.0, 0.1)
    x = np.clip(t, 0.0, 30.0)
    y = np.clip(t - 30.0, 0.0, 40.0)
    bary = np.column_stack([t, x, y])
    carried = np.column_stack([t, 30.0 + np.clip(t - 70.0, 0.0, 30.0), np.full_like(t, 40.0)])
    first = _first(0.0, 70.0, 100.0)
    along_a, along_t = made_good_along(first, bary, carried)
    good_a, good_t = made_good(first, bary, bary, (60.0, 40.0))
    assert along_a == pytest.approx(70.0 / 70.0, rel=1e-3)
    assert good_a == pytest.approx(50.0 / 70.0, rel=1e-3)
    assert along_t == pytest.approx(30.0 / 30.0, rel=1e-3)
    assert good_t == pytest.approx(30.0 / 30.0, rel=1e-3)
    assert along_a >= good_a


def test_along_the_track_is_nan_where_a_phase_was_not_reached() -> None:
    t = np.arange(0.0, 10.0, 0.1)
    track = np.column_stack([t, t, t])
    a, b = made_good_along(_first(1.0, math.nan, math.nan), track, track)
    assert math.isnan(a) and math.isnan(b)
    a, b = made_good_along(_first(1.0, 5.0, math.nan), track, track)
    assert a == pytest.approx(math.sqrt(2.0), rel=1e-3) and math.isnan(b)


def test_never_captured_is_nan() -> None:
    t = np.arange(0.0, 10.0, 0.1)
    track = np.column_stack([t, t, t])
    a, b = made_good(_first(1.0, math.nan, math.nan), track, track, (5.0, 5.0))
    assert math.isnan(a) and math.isnan(b)


def test_default_mission_reports_both_speeds() -> None:
    """The default mission (rope and object) makes good a positive speed in both phases,
    below the hull's top speed."""
    result = run_mission(default_scenario(), controller="hqp", seed=0, progress=None)
    s = result.summary
    assert 0.0 < s.approach_made_good_mps < 1.5
    assert 0.0 < s.transport_made_good_mps < 1.5
    # the track flown is not shorter than the straight line, but for the ends: made
    # good ends at the object's position at capture (it drifts a little) and at the
    # goal, which the object stops short of by up to the release radius
    along = made_good_along(*phase_tracks(result))
    first = phase_tracks(result)[0]
    slack = result.scenario.supervisor.release_radius_m / (first["RELEASE"] - first["TRANSPORT"])
    assert 0.95 * s.approach_made_good_mps <= along[0] < 1.5
    assert s.transport_made_good_mps - slack <= along[1] < 1.5
