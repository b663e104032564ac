"""The virtual target (the barycenter task's moving desired point) and the turn speed cap."""

from __future__ import annotations

import math

import pytest

from hqp_caging.errors import StateError
from hqp_caging.guidance.los import SpeedProfile, VirtualTarget, point_at
from hqp_caging.guidance.path import Path, Pose

NORTH = Pose(0.0, 0.0, math.pi / 2)
PROFILE = SpeedProfile(cruise_mps=0.8, arrival_mps=0.2, slowdown_m=10.0)


def line_north(length: float = 100.0) -> Path:
    """``length`` [m] north from the origin."""
    return Path.chain(NORTH, [(0.0, length)])


def test_point_at_extends_the_path_straight_past_both_ends() -> None:
    """Inside the path: its point; past the end (before the start): on along the end tangent."""
    path = Path.chain(NORTH, [(0.0, 10.0), (1.0 / 20.0, 20.0 * math.pi / 2)])
    assert point_at(path, 5.0) == pytest.approx((0.0, 5.0))
    end, (tx, ty) = path.point(path.length), path.tangent(path.length)
    assert point_at(path, path.length + 3.0) == pytest.approx((end[0] + 3 * tx, end[1] + 3 * ty))
    assert point_at(path, -4.0) == pytest.approx((0.0, -4.0))


def test_virtual_target_moves_at_the_profile_speed_up_to_its_lead() -> None:
    """A formation standing still: the target runs ahead at cruise, then waits max_lead ahead."""
    vt = VirtualTarget(line_north(), PROFILE, max_lead_m=4.0)
    assert vt.update(0.0, 0.0) == pytest.approx((0.0, 0.0))  # starts at the closest point
    assert vt.update(2.0, 0.0) == pytest.approx((0.0, 1.6))  # 0.8 m/s x 2 s
    assert vt.update(10.0, 0.0) == pytest.approx((0.0, 4.0))  # capped at the lead
    assert vt.update(11.0, 3.5) == pytest.approx((0.0, 4.8))  # moves on from where it was


def test_virtual_target_is_never_behind_the_closest_point() -> None:
    """A formation ahead of the target pushes it on to its own closest point."""
    vt = VirtualTarget(line_north(), PROFILE, max_lead_m=4.0)
    vt.update(0.0, 0.0)
    assert vt.update(1.0, 20.0) == pytest.approx((0.0, 20.0))


def test_virtual_target_slows_with_the_profile_near_the_end() -> None:
    """5 m before the end of a 100 m line the target moves at the profile's 0.5 m/s."""
    vt = VirtualTarget(line_north(), PROFILE, max_lead_m=10.0)
    vt.update(0.0, 95.0)
    _, y = vt.update(0.1, 95.0)
    assert y - 95.0 == pytest.approx(0.1 * PROFILE.speed(5.0))
    assert PROFILE.speed(5.0) == pytest.approx(0.5)


def test_virtual_target_refuses_time_going_back() -> None:
    """An update earlier than the last one raises StateError."""
    vt = VirtualTarget(line_north(), PROFILE, max_lead_m=4.0)
    vt.update(5.0, 0.0)
    with pytest.raises(StateError):
        vt.update(4.0, 0.0)


def test_turn_speed_cap_keeps_the_outer_boat_within_its_speed() -> None:
    """On an arc of radius r: boat_speed r / (r + half_width), at least the arrival speed."""
    p = SpeedProfile(1.2, 0.2, 10.0, boat_speed_mps=1.2, half_width_m=7.0)
    assert p.speed(50.0) == pytest.approx(1.2)
    u = p.speed(50.0, 1.0 / 20.0)
    assert u == pytest.approx(1.2 * 20.0 / 27.0)
    assert u * (1.0 + 7.0 / 20.0) == pytest.approx(1.2)  # the outer boat's speed
    assert p.speed(50.0, -1.0 / 20.0) == pytest.approx(u)  # either way round
    assert p.speed(50.0, 1.0) == pytest.approx(0.2)  # never below the arrival speed
    assert SpeedProfile(0.8, 0.2, 10.0).speed(50.0, 1.0) == pytest.approx(0.8)  # no cap
