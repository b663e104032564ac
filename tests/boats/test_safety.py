"""Safety monitor: autopilot link loss, GPS fix loss, geofence; latched with a reason."""

from __future__ import annotations

import math

import pytest

from boats.driver import Health
from boats.safety import SafetyConfig, SafetyMonitor, inside_polygon
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.geodesy import ECHO_PARK_LAKE


def est(x: float = 0.0, y: float = 0.0) -> StateEstimate:
    return StateEstimate(0.0, x, y, 0.0, 0.0, 0.0, 0.0, 0.1, 0.1, False)


def health(link: float = 0.1, gps: float = 0.0) -> Health:
    return Health(connected=True, link_age_s=link, clock_rate=1.0, gps_lost_s=gps)


def test_healthy_does_not_trip() -> None:
    """Within the limits nothing happens."""
    mon = SafetyMonitor(SafetyConfig(), ECHO_PARK_LAKE)
    assert mon.check(0.0, health(1.9, 2.9), est(100.0, 100.0)) is None
    assert mon.tripped is None


@pytest.mark.parametrize(
    ("h", "e", "kind"),
    [
        (health(link=2.5), est(), "autopilot link lost"),
        (health(gps=3.5), est(), "GPS fix lost"),
        (health(), est(250.0, 200.0), "geofence"),
    ],
)
def test_trips_once_with_reason(h: Health, e: StateEstimate, kind: str) -> None:
    """Each condition trips, is latched, and says why."""
    mon = SafetyMonitor(SafetyConfig(), ECHO_PARK_LAKE)
    ev = mon.check(5.0, h, e)
    assert ev is not None and ev.kind == kind and ev.t == 5.0 and kind in ev.reason
    assert mon.check(6.0, health(), est()) is None  # latched: no second event
    assert mon.tripped is ev


def test_polygon_fence() -> None:
    """A (lat, lon) polygon fence: inside is fine, outside trips."""
    corners = [(-50.0, -50.0), (50.0, -50.0), (50.0, 100.0), (-50.0, 100.0)]
    poly = tuple(ECHO_PARK_LAKE.to_geodetic(x, y) for x, y in corners)
    cfg = SafetyConfig(fence_radius_m=0.0, fence_polygon=poly)
    mon = SafetyMonitor(cfg, ECHO_PARK_LAKE)
    assert mon.check(0.0, health(), est(0.0, 90.0)) is None
    ev = mon.check(1.0, health(), est(0.0, 101.0))
    assert ev is not None and ev.kind == "geofence"


def test_inside_polygon() -> None:
    """Even-odd rule on a unit square and a concave L."""
    sq = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    assert inside_polygon(0.5, 0.5, sq) and not inside_polygon(1.5, 0.5, sq)
    ell = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)]
    assert inside_polygon(0.5, 1.5, ell) and not inside_polygon(1.5, 1.5, ell)


def test_nan_position_skips_fence() -> None:
    """Without a position the fence cannot be judged (the GPS check covers it)."""
    mon = SafetyMonitor(SafetyConfig(), ECHO_PARK_LAKE)
    assert mon.check(0.0, health(), est(math.nan, math.nan)) is None
