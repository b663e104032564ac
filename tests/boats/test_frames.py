"""MAVLink boundary conversions: NED/geodetic/compass <-> local ENU."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from boats.driver import (
    VehicleState,
    estimate_from_state,
    mix_throttle_steering,
    throttle_steering,
)
from boats.frames import (
    deg_to_e7,
    e7_to_deg,
    enu_to_ned_velocity,
    enu_yaw_to_ned,
    ned_to_enu_velocity,
    ned_yaw_to_enu,
    rover_mode_number,
)
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.actuation import ActuatorCommand
from hqp_caging.interfaces.geodesy import ECHO_PARK_LAKE

angles = st.floats(-math.pi, math.pi, allow_nan=False)


def test_known_directions() -> None:
    """North in NED is +y in ENU; a NED yaw of 90 deg (east) is an ENU yaw of 0."""
    assert ned_to_enu_velocity(1.0, 0.0) == (0.0, 1.0)  # moving north
    assert ned_to_enu_velocity(0.0, 2.0) == (2.0, 0.0)  # moving east
    assert ned_yaw_to_enu(math.pi / 2) == pytest.approx(0.0)  # heading east
    assert ned_yaw_to_enu(0.0) == pytest.approx(math.pi / 2)  # heading north
    assert ned_yaw_to_enu(-math.pi / 2) == pytest.approx(math.pi)  # heading west
    assert enu_yaw_to_ned(-math.pi / 2) == pytest.approx(math.pi)  # heading south


@given(angles)
def test_yaw_round_trip(psi: float) -> None:
    """ENU -> NED -> ENU yaw is the identity (up to the wrap at +-pi)."""
    back = ned_yaw_to_enu(enu_yaw_to_ned(psi))
    assert math.cos(back - psi) == pytest.approx(1.0, abs=1e-12)


@given(st.floats(-3, 3), st.floats(-3, 3))
def test_velocity_round_trip(vx: float, vy: float) -> None:
    """ENU -> NED -> ENU velocity is the identity."""
    assert ned_to_enu_velocity(*enu_to_ned_velocity(vx, vy)) == (vx, vy)


@given(st.floats(-90, 90))
def test_degE7_resolution(lat: float) -> None:
    """degE7 quantisation is below 1e-7 deg (about 1.1 cm of latitude)."""
    assert abs(e7_to_deg(deg_to_e7(lat)) - lat) <= 0.5e-7 + 1e-12


def test_rover_modes() -> None:
    """GUIDED is mode 15 and HOLD 4 in ArduPilot Rover; unknown names name the field."""
    assert rover_mode_number("guided") == 15
    assert rover_mode_number("HOLD") == 4
    with pytest.raises(ConfigError, match="mode"):
        rover_mode_number("LAND")


def test_estimate_from_telemetry() -> None:
    """A boat 10 m north of the origin heading east at 1 m/s gives x=0, y=10, psi=0, vx=1.

    The telemetry is moved forward to the estimate's time (latency compensation).
    """
    lat, lon = ECHO_PARK_LAKE.to_geodetic(0.0, 10.0)
    st_ = VehicleState(
        time_s=1000.0,
        lat=lat,
        lon=lon,
        v_north=0.0,
        v_east=1.0,
        position_time_s=999.9,
        yaw_ned=math.pi / 2,
        yaw_rate_ned=0.1,  # turning clockwise (to starboard)
        attitude_time_s=999.95,
        gps_fix=3,
        gps_fix_time_s=999.5,
    )
    est = estimate_from_state(st_, ECHO_PARK_LAKE, t=10.0, epoch=990.0, max_extrapolation_s=0.0)
    assert est.x == pytest.approx(0.0, abs=1e-6)
    assert est.y == pytest.approx(10.0, abs=1e-6)
    assert est.psi == pytest.approx(0.0, abs=1e-12)
    moved = estimate_from_state(st_, ECHO_PARK_LAKE, t=10.0, epoch=990.0)
    assert moved.x == pytest.approx(0.1, abs=1e-6)  # 0.1 s old at 1 m/s east
    assert moved.psi == pytest.approx(-0.1 * 0.05, abs=1e-9)  # 0.05 s of turning clockwise
    capped = estimate_from_state(st_, ECHO_PARK_LAKE, t=15.0, epoch=990.0)
    assert capped.x == pytest.approx(0.5, abs=1e-6)  # at most 0.5 s
    assert (est.vx, est.vy) == (1.0, 0.0)
    assert est.r == -0.1  # ENU: clockwise is negative
    assert est.position_age == pytest.approx(0.5)  # counted from the last 3D fix
    assert not est.stale
    lost = estimate_from_state(st_, ECHO_PARK_LAKE, t=13.0, epoch=990.0)
    assert lost.stale  # no fresh fix for 3.5 s > 2 s


def test_no_telemetry_is_stale() -> None:
    """Before any position arrives the estimate is NaN and stale."""
    est = estimate_from_state(VehicleState(time_s=0.0), ECHO_PARK_LAKE, 0.0, 0.0)
    assert est.stale and math.isnan(est.x)


@given(st.floats(-1, 1), st.floats(-1, 1))
def test_mixer_inverts_differential(port: float, starboard: float) -> None:
    """Without rudder, throttle/steering through Rover's mixer gives the motors back."""
    cmd = ActuatorCommand(port, starboard, 0.0)
    out = mix_throttle_steering(*throttle_steering(cmd, 0.5), 0.5)
    assert out.port == pytest.approx(port, abs=1e-12)
    assert out.starboard == pytest.approx(starboard, abs=1e-12)


def test_rudder_maps_to_steering_sense() -> None:
    """A rudder to port (> 0) is steering to port (< 0), which Rover turns back into it."""
    thr, steer = throttle_steering(ActuatorCommand(0.5, 0.5, 0.25), 0.5)
    assert thr == 0.5 and steer == pytest.approx(-0.5)
    out = mix_throttle_steering(thr, steer, 0.5)
    assert out.rudder == pytest.approx(0.25)
    assert out.starboard > out.port  # the differential thrust turns to port too
