"""The Rover autopilot model on the simulated hull, and the in-process sim driver."""

from __future__ import annotations

import math

import pytest

from boats.driver import CommandMode
from boats.errors import DriverError
from boats.frames import rover_mode_number
from boats.sim_driver import SimDriver, parse_sim_url
from boats.vehicle import VehicleFleet
from hqp_caging.app.scenario import default_scenario
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.actuation import ActuatorCommand


@pytest.fixture
def fleet() -> VehicleFleet:
    return VehicleFleet(default_scenario(), roles=("port",), unix0=1_800_000_000.0)


def test_arming_needs_gps_fix(fleet: VehicleFleet) -> None:
    """Pre-arm check: no 3D fix, no arming (and the autopilot says why)."""
    ap = fleet.vehicles["port"]
    fleet.gps_outage("port", 0.0, 5.0)
    ok, reason = ap.arm(fleet.t, True)
    assert not ok and "GPS" in reason
    assert ap.events[-1].text.startswith("PreArm")
    fleet.advance_to(6.0)
    assert ap.arm(fleet.t, True)[0] and ap.armed


def test_guided_follows_and_times_out(fleet: VehicleFleet) -> None:
    """GUIDED: a velocity target is followed; without a new one for 3 s the boat stops."""
    drv = SimDriver(fleet, "port", CommandMode.SETPOINT, speedup=math.inf)
    drv.open(1.0)
    drv.wait(drv.now() + 2.0, 1.0)  # the estimator needs its first fixes
    drv.set_mode("GUIDED")
    drv.arm(True)
    t0 = drv.now()
    while drv.now() < t0 + 40.0:
        drv.send_velocity(1.0, 0.0, 0.0)  # east at 1 m/s
        drv.wait(drv.now() + 0.5, 1.0)
    st = drv.state()
    assert math.hypot(st.v_north, st.v_east) == pytest.approx(1.0, abs=0.15)
    assert math.degrees(math.atan2(st.v_east, st.v_north)) == pytest.approx(90.0, abs=10.0)
    t1 = drv.now() + 4.0
    while drv.now() < t1:  # no more targets
        drv.wait(t1, 5.0)
    assert fleet.vehicles["port"].output == ActuatorCommand(0.0, 0.0, 0.0)  # thrust off
    assert drv.state().mode == "GUIDED"
    assert any("timeout" in e.text for e in fleet.vehicles["port"].events)


def test_setpoints_ignored_unless_guided_and_armed(fleet: VehicleFleet) -> None:
    """ArduPilot ignores guided targets outside GUIDED or while disarmed."""
    ap = fleet.vehicles["port"]
    assert not ap.velocity_target(0.0, 1.0, 0.0, None)
    assert ap.set_mode(0.0, rover_mode_number("GUIDED"))[0]
    assert not ap.velocity_target(0.0, 1.0, 0.0, None)  # disarmed


def test_manual_mixing_and_override_timeout(fleet: VehicleFleet) -> None:
    """MANUAL: throttle drives both motors; without input for 3 s the failsafe holds."""
    drv = SimDriver(fleet, "port", CommandMode.MANUAL_CONTROL, speedup=math.inf)
    drv.open(1.0)
    drv.wait(drv.now() + 2.0, 1.0)
    drv.set_mode("MANUAL")
    drv.arm(True)
    for _ in range(100):
        drv.send_actuators(ActuatorCommand(0.8, 0.8, 0.0))
        drv.wait(drv.now() + 0.1, 1.0)
    out = fleet.vehicles["port"].output
    assert out.port == pytest.approx(0.8) and out.starboard == pytest.approx(0.8)
    assert drv.state().groundspeed > 0.5
    drv.wait(drv.now() + 4.0, 5.0)
    assert drv.state().mode == "HOLD"
    assert fleet.vehicles["port"].output == ActuatorCommand(0.0, 0.0, 0.0)


def test_gcs_failsafe(fleet: VehicleFleet) -> None:
    """A companion heard once and then silent for 5 s puts an armed GUIDED boat in HOLD."""
    ap = fleet.vehicles["port"]
    fleet.advance_to(2.0)
    ap.gcs_heartbeat(2.0)
    assert ap.set_mode(2.0, rover_mode_number("GUIDED"))[0]
    assert ap.arm(2.0, True)[0]
    fleet.advance_to(6.0)
    assert ap.mode == "GUIDED"
    fleet.advance_to(8.0)
    assert ap.mode == "HOLD"
    assert any("GCS Failsafe" in e.text for e in ap.events)


def test_cut_link_freezes_and_refuses(fleet: VehicleFleet) -> None:
    """A cut link: telemetry freezes, its age grows, and commands fail."""
    drv = SimDriver(fleet, "port", speedup=math.inf)
    drv.open(1.0)
    drv.cut_after = 1.0
    drv.wait(drv.now() + 4.0, 5.0)
    assert drv.health().link_age_s == pytest.approx(3.0, abs=0.15)
    with pytest.raises(DriverError):
        drv.arm(True)


def test_parse_sim_url() -> None:
    """``sim`` is real time; ``sim:speedup=K`` sets the pace; anything else names --driver."""
    assert parse_sim_url("sim") == 1.0
    assert parse_sim_url("sim:speedup=5") == 5.0
    with pytest.raises(ConfigError, match="--driver"):
        parse_sim_url("sim:fast")
