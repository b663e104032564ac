"""Capture geometry (caged / outside / boundary) and the capture monitor's hysteresis."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hqp_caging.errors import ConfigError, StateError
from hqp_caging.sim.capture import (
    CaptureConfig,
    CaptureMonitor,
    CaptureState,
    cage_depth,
    cage_polygon,
    is_caged,
    point_in_polygon,
)

#: A U-shaped rope: port stern at (0, 0), down to y = -10, across, up to the
#: starboard stern at (10, 0). The mouth is the segment (10, 0) -> (0, 0).
U_ROPE = np.array(
    [[0.0, 0.0], [0.0, -5.0], [0.0, -10.0], [5.0, -10.0], [10.0, -10.0], [10.0, -5.0], [10.0, 0.0]]
)
R = 0.4


@pytest.mark.parametrize(
    ("centre", "depth"),
    [
        ((5.0, -5.0), 5.0 - R),  # in the middle: 5 m below the mouth
        ((5.0, -9.8), 9.8 - R),  # pressed against the bottom of the U: still caged
        ((0.2, -5.0), 5.0 - R),  # pressed against a side
        ((5.0, -0.4), 0.0),  # just past the mouth: caged, on the limit
        ((5.0, -0.3), -0.1),  # straddles the mouth: not yet
        ((5.0, 1.0), -(1.0 + R)),  # ahead of the boats
        ((-2.0, -5.0), -(2.0 + R)),  # outside the rope
        ((5.0, -12.0), -(2.0 + R)),  # behind the rope
    ],
)
def test_depth_on_a_u_shaped_rope(centre: tuple[float, float], depth: float) -> None:
    assert cage_depth(centre, R, U_ROPE) == pytest.approx(depth, abs=1e-12)
    assert is_caged(centre, R, U_ROPE) == (depth >= 0.0)


@pytest.mark.parametrize(
    "centre",
    [(0.0, -5.0), (5.0, -10.0), (10.0, -2.0), (5.0, 0.0), (0.0, 0.0), (10.0, -10.0)],
    ids=["on-side", "on-bottom", "on-other-side", "on-mouth", "at-port-stern", "at-corner"],
)
def test_centre_on_the_boundary_counts_as_outside(centre: tuple[float, float]) -> None:
    assert not point_in_polygon(centre, U_ROPE)
    assert cage_depth(centre, R, U_ROPE) == pytest.approx(-R)
    assert not is_caged(centre, 0.0, U_ROPE)
    # a hair inside, a point is caged (radius 0) unless that is the mouth side
    assert point_in_polygon((5.0, -5.0), U_ROPE)


def test_depth_is_continuous_across_the_mouth() -> None:
    ys = np.linspace(-1.0, 1.0, 2001)
    d = np.array([cage_depth((5.0, float(y)), R, U_ROPE) for y in ys])
    assert np.abs(np.diff(d)).max() < 2e-3


def test_winding_direction_does_not_matter() -> None:
    flipped = U_ROPE[::-1]  # starboard listed first: same region, mouth the same segment
    for c in [(5.0, -5.0), (5.0, 1.0), (5.0, -0.3)]:
        assert cage_depth(c, R, flipped) == pytest.approx(cage_depth(c, R, U_ROPE))


def test_a_self_crossing_rope_uses_the_even_odd_rule() -> None:
    # figure-of-eight: the rope crosses itself at (5, -5); two lobes, both inside
    eight = np.array([[0.0, 0.0], [10.0, -10.0], [0.0, -10.0], [10.0, 0.0]])
    assert point_in_polygon((5.0, -8.0), eight)  # lower lobe
    assert point_in_polygon((5.0, -2.0), eight)  # upper lobe, under the mouth
    assert not point_in_polygon((1.0, -5.0), eight)  # left of the crossing
    assert not point_in_polygon((9.0, -5.0), eight)


def test_a_slack_rope_that_has_not_closed_cages_nothing() -> None:
    # boats 10 m apart, rope a straight line between the sterns (degenerate cage)
    line = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])
    assert cage_depth((5.0, -1.0), R, line) == pytest.approx(-(1.0 + R))
    assert not is_caged((5.0, 0.0), 0.0, line)


def test_bad_inputs_are_state_errors() -> None:
    with pytest.raises(StateError):
        cage_depth((math.nan, 0.0), R, U_ROPE)
    with pytest.raises(StateError):
        cage_depth((0.0, 0.0), -1.0, U_ROPE)
    with pytest.raises(StateError):
        cage_polygon(np.zeros((2, 2)))
    bad = U_ROPE.copy()
    bad[3, 0] = math.inf
    with pytest.raises(StateError):
        cage_depth((5.0, -5.0), R, bad)


# ------------------------------------------------------------------------ monitor
def _feed(mon: CaptureMonitor, depths: list[float], dt: float = 1.0, t0: float = 0.0) -> float:
    t = t0
    for d in depths:
        mon.update(t, d)
        t += dt
    return t


def test_capture_needs_the_hold_time() -> None:
    mon = CaptureMonitor(CaptureConfig(capture_hold_s=2.0))
    assert mon.update(0.0, -3.0) is None
    assert mon.update(1.0, 0.5) is None
    assert (mon.caged, mon.captured) == (True, False)  # tuples: no narrowing for mypy
    assert mon.update(2.0, 0.2) is None
    ev = mon.update(3.0, 0.1)
    assert ev is not None
    assert ev.state is CaptureState.CAPTURED
    assert (ev.t, ev.since) == (3.0, 1.0)
    assert (mon.captured, mon.t_captured) == (True, 3.0)
    assert mon.state is CaptureState.CAPTURED


def test_a_brief_dip_in_and_out_is_not_a_capture() -> None:
    mon = CaptureMonitor(CaptureConfig(capture_hold_s=2.0))
    _feed(mon, [1.0, -0.1, 1.0, -0.1, 1.0, -0.1])
    assert not mon.captured
    assert mon.state is CaptureState.FREE


def test_hysteresis_keeps_a_capture_through_shallow_excursions() -> None:
    mon = CaptureMonitor(CaptureConfig(capture_hold_s=0.0, lost_depth=-1.0, lost_hold_s=3.0))
    t = _feed(mon, [0.5])
    assert mon.captured
    # straddling the mouth (depth > lost_depth) for a long time: still captured
    t = _feed(mon, [-0.3] * 20, t0=t)
    assert mon.state is CaptureState.CAPTURED
    # clearly out but only briefly: still captured
    t = _feed(mon, [-2.0, -2.0, -0.5, -2.0, -2.0], t0=t)
    assert mon.lost is False
    # clearly out for the hold time: lost
    t = _feed(mon, [-2.0] * 4, t0=t)
    assert (mon.lost, mon.state) == (True, CaptureState.LOST)
    assert [e.state for e in mon.events] == [CaptureState.CAPTURED, CaptureState.LOST]


def test_recapture_after_a_loss_keeps_the_loss_on_record() -> None:
    mon = CaptureMonitor(CaptureConfig(capture_hold_s=1.0, lost_hold_s=1.0))
    t = _feed(mon, [1.0, 1.0, -5.0, -5.0, -5.0, 2.0, 2.0, 2.0])
    assert mon.state is CaptureState.CAPTURED
    assert mon.captured and mon.lost
    assert mon.t_captured == 1.0
    assert mon.t_lost == 3.0
    assert [e.state for e in mon.events] == [
        CaptureState.CAPTURED,
        CaptureState.LOST,
        CaptureState.CAPTURED,
    ]
    assert t == 8.0


def test_missing_geometry_resets_the_timers() -> None:
    mon = CaptureMonitor(CaptureConfig(capture_hold_s=2.0))
    _feed(mon, [1.0, 1.0, math.nan, 1.0, 1.0])
    assert not mon.captured
    mon.update(5.0, 1.0)
    assert mon.captured


def test_monitor_from_geometry_and_time_must_not_go_back() -> None:
    mon = CaptureMonitor(CaptureConfig(capture_hold_s=0.0))
    ev = mon.update_geometry(0.0, (5.0, -5.0), R, U_ROPE)
    assert ev is not None
    assert mon.depth == pytest.approx(5.0 - R)
    with pytest.raises(StateError):
        mon.update(-1.0, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"capture_hold_s": -1.0}, "capture.capture_hold_s"),
        ({"lost_hold_s": math.nan}, "capture.lost_hold_s"),
        ({"lost_depth": 0.5}, "capture.lost_depth"),
        ({"capture_depth": math.inf}, "capture.capture_depth"),
    ],
)
def test_invalid_capture_settings_name_the_field(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ConfigError) as err:
        CaptureConfig(**kwargs)
    assert err.value.field == field
