"""The MAVLink driver against the MAVLink vehicle simulator (UDP on 127.0.0.1, ephemeral ports).

Each test runs its own :class:`VehicleSimulator` in a thread at 20x and stops it
afterwards; timeouts are generous for a loaded 2-core machine.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from boats.config import DriverConfig
from boats.driver import CommandMode
from boats.errors import DriverError
from boats.mavlink_driver import MavlinkDriver
from boats.safety import SafetyConfig, SafetyMonitor
from boats.vehicle import BOOT_OFFSETS_S
from boats.vehicle_sim import Fault, VehicleSimulator
from hqp_caging.app.scenario import default_scenario
from hqp_caging.interfaces.actuation import ActuatorCommand
from hqp_caging.interfaces.geodesy import ECHO_PARK_LAKE

pytest.importorskip("pymavlink")

SPEEDUP = 20.0
#: The hulls alone (setpoint-following figures are for a free boat; the rope has its own test).
ROPELESS = default_scenario().without_rope()
Factory = Callable[..., VehicleSimulator]


@pytest.fixture
def make_sim() -> Iterator[Factory]:
    sims: list[tuple[VehicleSimulator, threading.Thread]] = []
    drivers: list[MavlinkDriver] = []

    def make(**kw: Any) -> VehicleSimulator:
        scn = kw.pop("scenario", ROPELESS)
        vs = VehicleSimulator(scn, speedup=kw.pop("speedup", SPEEDUP), **kw)
        sims.append((vs, vs.start_thread()))
        return vs

    make.drivers = drivers  # type: ignore[attr-defined]
    yield make
    for d in drivers:
        d.close()
    for vs, th in sims:
        vs.stop()
        th.join(10.0)
        vs.close()


def connect(make: Factory, vs: VehicleSimulator, role: str = "port", **kw: Any) -> MavlinkDriver:
    host, port = vs.addresses[role]
    cfg = kw.pop("config", DriverConfig())
    kw.setdefault("insecure", "signing_key" not in kw)
    d = MavlinkDriver(f"udpout:{host}:{port}", cfg, **kw)
    make.drivers.append(d)  # type: ignore[attr-defined]
    d.open(20.0)
    return d


def run_for(d: MavlinkDriver, seconds: float, each: Callable[[], None] | None = None) -> None:
    """Let ``seconds`` of vehicle time pass (wall bound 10x that / speed-up + 10 s)."""
    t_end = d.now() + seconds
    wall_end = time.monotonic() + 10.0 * seconds / SPEEDUP + 10.0
    while d.now() < t_end and time.monotonic() < wall_end:
        if each is not None:
            each()
        d.wait(min(d.now() + 0.25, t_end), 0.1)


def test_connect_streams_and_clock(make_sim: Factory) -> None:
    """Heartbeat, requested telemetry rates, and one Unix vehicle clock at the speed-up."""
    vs = make_sim()
    port = connect(make_sim, vs, "port")
    stbd = connect(make_sim, vs, "starboard")
    assert port.target_system == 1 and stbd.target_system == 2
    n0 = dict(port.counts)
    run_for(port, 10.0)
    rate = {k: (port.counts[k] - n0.get(k, 0)) / 10.0 for k in port.counts}
    assert rate["GLOBAL_POSITION_INT"] == pytest.approx(10.0, rel=0.2)  # requested 10 Hz
    assert rate["ATTITUDE"] == pytest.approx(10.0, rel=0.2)
    assert rate["SYSTEM_TIME"] == pytest.approx(1.0, abs=0.25)
    assert rate["HEARTBEAT"] == pytest.approx(1.0, abs=0.25)
    # the vehicle clock runs ahead of the wall clock, never faster than the speed-up
    # (how close it gets depends on the machine's load)
    assert 1.0 < port.health().clock_rate <= SPEEDUP * 1.2
    st = port.state()
    assert st.gps_fix == 3 and st.mode == "MANUAL" and not st.armed
    x, y = ECHO_PARK_LAKE.to_local(st.lat, st.lon)
    assert (x, y) == pytest.approx((-5.0, 0.0), abs=3.0)  # the scenario's port start
    # different boot times, one GPS time: the drivers map each boot clock onto it
    wall_end = time.monotonic() + 1.0  # stbd was not read while port ran: catch up (bounded reads)
    while time.monotonic() < wall_end:
        for d in (port, stbd):
            d.wait(d.now() + 0.02, 0.02)
    assert port.clock.offset is not None and stbd.clock.offset is not None
    boot_gap = BOOT_OFFSETS_S["starboard"] - BOOT_OFFSETS_S["port"]
    assert port.clock.offset - stbd.clock.offset == pytest.approx(boot_gap, abs=0.01)
    for d in (port, stbd):
        assert d.now() == pytest.approx(vs.fleet.unix0 + vs.fleet.t, abs=2.0)


def test_arm_mode_setpoint_following_and_stop(make_sim: Factory) -> None:
    """Arming, GUIDED, a velocity setpoint is followed (course and speed), stop -> HOLD."""
    vs = make_sim(faults=[Fault("gps_outage", "port", 0.0, 3.0)])
    d = connect(make_sim, vs)
    with pytest.raises(DriverError, match="GPS"):
        d.arm(True)  # pre-arm check during the outage
    run_for(d, 4.0)
    d.set_mode("GUIDED")
    d.arm(True)
    assert d.state().armed and d.state().mode == "GUIDED"
    run_for(d, 40.0, lambda: d.send_velocity(0.8, 0.8, 0.0))  # north-east, 1.13 m/s
    st = d.state()
    assert math.degrees(math.atan2(st.v_east, st.v_north)) == pytest.approx(45.0, abs=12.0)
    assert math.hypot(st.v_north, st.v_east) == pytest.approx(1.13, abs=0.2)
    assert vs.endpoints["port"].stats["setpoints"] > 100
    d.stop()  # does not wait: HOLD is confirmed by a later heartbeat
    run_for(d, 2.0)
    assert d.state().mode == "HOLD"
    assert d.command_events()[-1].outcome == "accepted"
    assert vs.fleet.vehicles["port"].output == ActuatorCommand(0.0, 0.0, 0.0)
    d.arm(False)
    assert not d.state().armed


def test_setpoint_timeout_stops_the_boat(make_sim: Factory) -> None:
    """Without a fresh setpoint for 3 s the vehicle stops its motors (guided timeout)."""
    vs = make_sim()
    d = connect(make_sim, vs)
    run_for(d, 2.0)
    d.set_mode("GUIDED")
    d.arm(True)
    run_for(d, 10.0, lambda: d.send_velocity(0.0, 1.0, 0.0))
    assert vs.fleet.vehicles["port"].output.port > 0.1
    run_for(d, 5.0)
    assert vs.fleet.vehicles["port"].output == ActuatorCommand(0.0, 0.0, 0.0)
    assert any("timeout" in n for n in d.notes)


@pytest.mark.parametrize("mode", [CommandMode.MANUAL_CONTROL, CommandMode.RC_OVERRIDE])
def test_throttle_steering_paths(make_sim: Factory, mode: CommandMode) -> None:
    """MANUAL_CONTROL and RC_CHANNELS_OVERRIDE drive the motors through Rover's mixer."""
    vs = make_sim()
    d = connect(make_sim, vs, config=DriverConfig(command=mode.value))
    run_for(d, 2.0)
    d.set_mode("MANUAL")
    d.arm(True)
    turn = ActuatorCommand(0.9, 0.5, 0.0)  # port motor stronger: turn to starboard
    run_for(d, 15.0, lambda: d.send_actuators(turn))
    out = vs.fleet.vehicles["port"].output
    assert (out.port, out.starboard) == pytest.approx((0.9, 0.5), abs=0.01)
    assert d.state().groundspeed > 0.4
    assert d.state().yaw_rate_ned > 0.0  # clockwise
    d.stop()
    run_for(d, 2.0)
    assert d.state().mode == "HOLD"


def test_stream_loss_is_detected(make_sim: Factory) -> None:
    """A cut autopilot link: the clock keeps running, the link age grows, safety trips."""
    vs = make_sim(faults=[Fault("silence", "port", 5.0)])
    d = connect(make_sim, vs)
    mon = SafetyMonitor(SafetyConfig(link_timeout_s=2.0), ECHO_PARK_LAKE)
    run_for(d, 3.0)
    assert d.health().link_age_s < 1.0
    event = None
    wall_end = time.monotonic() + 20.0
    while event is None and time.monotonic() < wall_end:
        d.wait(d.now() + 0.25, 0.05)
        est_ok = _estimate(d)
        event = mon.check(d.now(), d.health(), est_ok)
    assert event is not None and event.kind == "autopilot link lost"
    t_silent = vs.fleet.unix0 + 5.0
    assert d.now() - t_silent == pytest.approx(2.0, abs=1.0)  # detected about 2 s after the cut
    with pytest.raises(DriverError):
        d.set_mode("HOLD", timeout_s=1.0)


def test_gps_loss_is_reported(make_sim: Factory) -> None:
    """During a GPS outage the fix type drops, its age grows and the estimate goes stale."""
    vs = make_sim(faults=[Fault("gps_outage", "port", 4.0, 30.0)])
    d = connect(make_sim, vs)
    run_for(d, 2.0)
    assert d.health().gps_lost_s < 1.0 and not _estimate(d).stale  # GPS_RAW_INT at 2 Hz
    run_for(d, 6.0)
    assert d.state().gps_fix < 3
    assert d.health().gps_lost_s > 2.5
    assert _estimate(d).stale


def test_signing(make_sim: Factory) -> None:
    """With a signing key, only a driver with the same key gets in; others are counted."""
    key = os.urandom(32)
    vs = make_sim(signing_key=key)
    host, port = vs.addresses["port"]
    bad = MavlinkDriver(f"udpout:{host}:{port}", signing_key=os.urandom(32))
    make_sim.drivers.append(bad)  # type: ignore[attr-defined]
    with pytest.raises(DriverError, match="heartbeat"):
        bad.open(2.0)
    host, port = vs.addresses["starboard"]
    unsigned = MavlinkDriver(f"udpout:{host}:{port}", insecure=True)
    make_sim.drivers.append(unsigned)  # type: ignore[attr-defined]
    with pytest.raises(DriverError, match="heartbeat"):
        unsigned.open(2.0)
    assert vs.endpoints["port"].stats["bad_signature"] > 0
    assert vs.endpoints["starboard"].stats["bad_signature"] > 0
    assert not vs.endpoints["port"].clients  # nobody unauthenticated gets telemetry
    good = connect(make_sim, vs, "port", signing_key=key)
    run_for(good, 2.0)
    good.set_mode("GUIDED")
    assert good.state().mode == "GUIDED" and good.rejected == 0


def _estimate(d: MavlinkDriver) -> Any:
    from boats.driver import estimate_from_state

    epoch = d.now()
    return estimate_from_state(d.state(), ECHO_PARK_LAKE, 0.0, epoch)


def test_object_reports_arrive_as_follow_target(make_sim: Factory) -> None:
    """With the rope, the object's 1 Hz GPS-puck fixes reach the driver as FOLLOW_TARGET."""
    vs = make_sim(scenario=default_scenario())
    assert vs.fleet.rig is not None  # rope and object in the vehicle simulator
    d = connect(make_sim, vs)
    assert d.target() is None or d.target().seq <= 2  # type: ignore[union-attr]
    run_for(d, 12.0)
    rep = d.target()
    assert rep is not None and 9 <= rep.seq <= 14  # 1 Hz, in vehicle time
    x, y = vs.fleet.origin.to_local(rep.lat, rep.lon)
    ox, oy = vs.fleet.rig.rope.object_position
    sigma = vs.scenario.target.noise_m
    assert math.hypot(x - ox, y - oy) < 5.0 * sigma  # noisy fix of the true object
    assert 0.0 <= d.now() - rep.time_s < 2.0  # stamped on receipt, vehicle clock
    # every report counted, but for the few a loaded machine's socket buffer may drop
    assert rep.seq - 2 <= d.counts["FOLLOW_TARGET"] <= rep.seq
    assert vs.endpoints["port"].stats["follow_target"] >= rep.seq


UNIX0 = 1_800_000_000.0


def test_clock_steps_only_on_agreeing_system_times() -> None:
    """One SYSTEM_TIME far ahead does not move the vehicle clock; three that agree do.

    The clock never runs back, so before, one time 1.8e13 s ahead (a glitch, a
    forgery without signing) held the node's clock there for good.
    """
    from boats.mavlink_driver import CLOCK_STEP_CONFIRM, VehicleClock

    c = VehicleClock()
    for k in range(5):
        assert c.on_system_time(UNIX0 + 100.0 + k, 100.0 + k, float(k))
    assert c.now(4.0) == pytest.approx(UNIX0 + 104.0)
    assert not c.on_system_time(1.8e13, 105.0, 5.0)
    assert c.now(5.0) == pytest.approx(UNIX0 + 105.0)
    assert c.on_system_time(UNIX0 + 106.0005, 106.0, 6.0)  # GPS jitter: taken
    for k in range(CLOCK_STEP_CONFIRM - 1):  # a real step of one day, e.g. a GPS re-fix
        assert not c.on_system_time(UNIX0 + 86_507.0 + k, 107.0 + k, 7.0 + k)
    assert c.now(8.0) == pytest.approx(UNIX0 + 108.0)
    assert c.on_system_time(UNIX0 + 86_509.0, 109.0, 9.0)
    assert c.now(9.0) == pytest.approx(UNIX0 + 86_509.0)


def test_clock_restarts_after_a_reboot_and_after_one_wild_boot_time() -> None:
    """After a reboot (or one boot time far ahead) the new boot's times are taken.

    Before, every later message counted as "went back": the clock never became
    ready again until the boot time passed the old one (49 days for a wild one).
    """
    from boats.mavlink_driver import VehicleClock

    c = VehicleClock()
    for k in range(3):
        c.on_system_time(UNIX0 + 500.0 + k, 500.0 + k, float(k))
    c.on_boot_time(1.0, 3.0)  # rebooted: the offset is forgotten
    assert c.offset is None
    c.on_system_time(UNIX0 + 503.5, 1.5, 3.5)
    assert c.ready
    assert c.now(3.5) == pytest.approx(UNIX0 + 503.5)
    c.on_boot_time(4_294_967.295, 4.0)  # one wild time_boot_ms (2^32 - 1 ms)
    c.on_boot_time(2.5, 4.5)  # the genuine ones go on
    c.on_system_time(UNIX0 + 505.0, 3.0, 5.0)
    assert c.ready
    assert c.now(5.0) == pytest.approx(UNIX0 + 505.0)


def test_telemetry_out_of_range_is_refused_and_counted() -> None:
    """Positions beyond +-90/180 deg, non-finite or wild yaw, NaN ground speed: not kept.

    A STATUSTEXT is kept as one printable line (it goes into the log and the events).
    """
    import os

    os.environ["MAVLINK20"] = "1"
    from pymavlink.dialects.v20 import ardupilotmega as m

    d = MavlinkDriver("udpout:127.0.0.1:9", insecure=True)
    d.mavlink = m
    d.conn = object()
    d.target_system = d.target_component = 1
    d._connected = True
    mav = m.MAVLink(None, srcSystem=1, srcComponent=1)

    def feed(msg: object) -> None:
        d.receive(m.MAVLink(None).decode(bytearray(msg.pack(mav))))  # type: ignore[attr-defined]

    feed(mav.global_position_int_encode(1000, 340728000, -1182608000, 0, 0, 30, 0, 0, 0))
    feed(mav.attitude_encode(1000, 0.0, 0.0, 0.3, 0.0, 0.0, 0.1))
    feed(mav.vfr_hud_encode(1.0, 1.0, 10, 50, 0.0, 0.0))
    feed(mav.global_position_int_encode(1100, 2_000_000_000, -1182608000, 0, 0, 30, 0, 0, 0))
    feed(mav.attitude_encode(1100, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0))
    feed(mav.attitude_encode(1100, 0.0, 0.0, 1e30, 0.0, 0.0, 0.0))
    feed(mav.attitude_encode(1100, 0.0, 0.0, 0.3, 0.0, 0.0, math.inf))
    feed(mav.vfr_hud_encode(1.0, math.nan, 10, 50, 0.0, 0.0))
    feed(mav.statustext_encode(3, b"PreArm: ok\nERROR boats.node: forged\x1b[2J"))
    assert d.notes[-1] == "PreArm: ok?ERROR boats.node: forged?[2J"  # one printable line
    st = d.state()
    assert st.lat == pytest.approx(34.0728)
    assert st.yaw_ned == pytest.approx(0.3)
    assert st.yaw_rate_ned == pytest.approx(0.1)
    assert st.groundspeed == pytest.approx(1.0)
    assert d.rejects.totals["out_of_range"] == 5
