"""The on-board node on the in-process sim driver: safety stops, peer stop flags, signals."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from boats.config import BoatConfig, DriverConfig
from boats.driver import CommandMode
from boats.keys import generate_key, link_key
from boats.link import PeerLink
from boats.mavlink_driver import MavlinkDriver
from boats.node import Node, NodeResult, write_node_outputs
from boats.rehearse import free_udp_port
from boats.safety import SafetyConfig
from boats.sim_driver import SimDriver
from boats.vehicle import VehicleFleet
from hqp_caging.app.scenario import default_scenario

KEY = link_key(b"n" * 32)
ROOT = Path(__file__).resolve().parents[2]


def make_node(
    fleet: VehicleFleet,
    role: str,
    listen: int,
    peer: int,
    config: BoatConfig | None = None,
    speedup: float = math.inf,
) -> Node:
    scn = fleet.scenario
    cfg = config or BoatConfig()
    drv = SimDriver(fleet, role, CommandMode(cfg.driver.command), speedup)
    link = PeerLink(role, ("127.0.0.1", listen), ("127.0.0.1", peer), KEY, scn.geo_origin)
    return Node(role, scn, drv, link, cfg, controller="nsb")


def test_gps_loss_stops_and_reports() -> None:
    """A GPS outage longer than gps_loss_s stops the boat (HOLD, disarmed) with its reason."""
    fleet = VehicleFleet(default_scenario(), roles=("port",))
    fleet.gps_outage("port", 6.0, 1e9)
    node = make_node(fleet, "port", 0, free_udp_port())
    result = node.run()
    assert result.status == 0
    assert result.stop_reason.startswith("safety stop: GPS fix lost")
    ap = fleet.vehicles["port"]
    assert ap.mode == "HOLD" and not ap.armed
    stop = next(e for e in result.record["events"] if e["kind"] == "safety stop")
    assert stop["t"] == pytest.approx(6.0 + 3.0, abs=1.0)  # gps_loss_s = 3 s after the fix ended
    assert result.record["safety"].startswith("GPS fix lost")
    assert result.record["planning"] == {"where": "tick"}  # unpaced: the clock waits for plans


def test_autopilot_link_loss_stops() -> None:
    """Silence from the autopilot for link_timeout_s is a safety stop."""
    fleet = VehicleFleet(default_scenario(), roles=("port",))
    node = make_node(fleet, "port", 0, free_udp_port())
    assert isinstance(node.driver, SimDriver)
    node.driver.cut_after = 5.0
    result = node.run()
    assert result.stop_reason.startswith("safety stop: autopilot link lost")


class _SilentCompanion(SimDriver):
    """The companion's heartbeats stop reaching the autopilot after ``quiet_after`` [s]
    (telemetry still flows): Rover's GCS failsafe switches to HOLD 5 s later."""

    quiet_after = 6.0

    def _heard(self) -> None:
        if self._t() < self.quiet_after:
            super()._heard()


class _PilotSwitch(SimDriver):
    """A pilot flips the mode switch to MANUAL at ``switch_at`` [s]."""

    switch_at = 8.0

    def _heard(self) -> None:
        super()._heard()
        if self._t() >= self.switch_at and self.vehicle.mode == "GUIDED":
            self.vehicle.mode = "MANUAL"


@pytest.mark.parametrize(
    ("driver", "at", "why"),
    [(_SilentCompanion, 6.0 + 5.0, "mode HOLD"), (_PilotSwitch, 8.0, "mode MANUAL")],
)
def test_autopilot_taking_over_is_a_safety_stop(
    driver: type[SimDriver], at: float, why: str
) -> None:
    """A mode the node did not command (failsafe, pilot) ends the mission with the reason:
    the node stops commanding instead of sending setpoints the autopilot ignores."""
    fleet = VehicleFleet(default_scenario(), roles=("port",))
    cfg = BoatConfig()
    drv = driver(fleet, "port", CommandMode(cfg.driver.command), math.inf)
    link = PeerLink(
        "port", ("127.0.0.1", 0), ("127.0.0.1", free_udp_port()), KEY, fleet.scenario.geo_origin
    )
    result = Node("port", fleet.scenario, drv, link, cfg, controller="nsb").run()
    assert result.status == 0
    assert result.stop_reason.startswith("safety stop: autopilot took over"), result.stop_reason
    assert why in result.stop_reason and "not commanded by the node" in result.stop_reason
    stop = next(e for e in result.record["events"] if e["kind"] == "safety stop")
    assert stop["t"] == pytest.approx(at, abs=0.5)
    assert not fleet.vehicles["port"].armed  # the node's shutdown still disarms


@pytest.mark.filterwarnings("ignore:No artists with labels")
def test_two_nodes_leave_geofence(tmp_path: Path) -> None:
    """Two nodes (threads, one fleet, UDP link): leaving the fence stops; the peer learns why."""
    # no look-ahead: the command gate lets them reach the fence (the monitor is tested here)
    fence = SafetyConfig(fence_radius_m=15.0, stop_linger_s=3.0, fence_lookahead_s=0.0)
    cfg = BoatConfig(safety=fence)
    fleet = VehicleFleet(default_scenario())
    p1, p2 = free_udp_port(), free_udp_port()
    nodes = {
        "port": make_node(fleet, "port", p1, p2, cfg, speedup=40.0),
        "starboard": make_node(fleet, "starboard", p2, p1, cfg, speedup=40.0),
    }
    results: dict[str, NodeResult] = {}
    threads = [
        threading.Thread(target=lambda r=r, n=n: results.__setitem__(r, n.run()), daemon=True)
        for r, n in nodes.items()
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join(60.0)
    assert set(results) == {"port", "starboard"}
    reasons = [r.stop_reason for r in results.values()]
    assert any(r.startswith("safety stop: geofence") for r in reasons), reasons
    first = min(results.values(), key=lambda r: r.record["t_end"])
    assert first.record["link"]["accepted"] > 10  # they flew in formation first
    phases = {tr["state"] for r in results.values() for tr in r.record["transitions"]}
    assert "APPROACH" in phases
    for r in results.values():  # paced: the approach path was planned on the worker thread
        planning = r.record["planning"]
        assert planning["where"] == "background", planning
        assert planning["requests"] >= planning["finished"] >= 1
        assert [p["phase"] for p in r.record["plans"]][:1] == ["APPROACH"]
    last = max(results.values(), key=lambda r: r.record["t_end"])
    assert last.record["peer_stops"][0]["reason"] == "geofence"  # the peer's stop flag arrived
    for ap in fleet.vehicles.values():
        assert ap.mode == "HOLD" and not ap.armed
    files = write_node_outputs(results["starboard"], tmp_path)
    names = {f.name for f in files}
    assert {"node.json", "summary.json", "timeseries.csv", "paths.png", "log.mcap"} <= names
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["node"]["role"] == "starboard" and summary["success"] is False


def test_no_vehicle_fails_cleanly() -> None:
    """No autopilot at the URL: the node ends with status 1 and says so."""
    drv = MavlinkDriver(
        f"udpout:127.0.0.1:{free_udp_port()}", DriverConfig(connect_timeout_s=1.0), insecure=True
    )
    scn = default_scenario()
    link = PeerLink("port", ("127.0.0.1", 0), ("127.0.0.1", 9), KEY, scn.geo_origin)
    cfg = BoatConfig(driver=DriverConfig(connect_timeout_s=1.0))
    result = Node("port", scn, drv, link, cfg).run()
    assert result.status == 1 and "no heartbeat" in result.stop_reason


def test_sigterm_stops_boat_and_exits_cleanly(tmp_path: Path) -> None:
    """``hqp-caging boat`` on SIGTERM commands a stop, writes its outputs and exits 0."""
    key = tmp_path / "link.key"
    generate_key(key)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    cmd = [
        sys.executable,
        "-m",
        "hqp_caging",
        "boat",
        "--role",
        "port",
        "--driver",
        "sim:speedup=5",
        "--listen",
        "127.0.0.1:0",
        "--peer",
        f"127.0.0.1:{free_udp_port()}",
        "--key",
        str(key),
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("hqp-caging boat: port"), line
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        rest, _ = proc.communicate(timeout=60.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, rest
    assert "operator stop (SIGTERM)" in rest
    rec = json.loads((out / "node.json").read_text())
    assert rec["stop_reason"] == "operator stop (SIGTERM)"
    assert rec["events"][-1] == {**rec["events"][-1], "kind": "stopped", "mode": "HOLD"}


def test_object_reports_are_checked_as_peer_positions_are() -> None:
    """FOLLOW_TARGET fixes outside the area, jumping, or without a vehicle time are refused.

    Before, every fix with a valid latitude and longitude went to the target
    tracker: one fix at (0 deg, 0 deg) put the object some 10,000 km away.
    """
    from boats.driver import TargetReport

    fleet = VehicleFleet(default_scenario(), roles=("port",))
    node = make_node(fleet, "port", 0, free_udp_port())
    try:
        origin = node.scenario.geo_origin
        node.epoch = 1.8e9
        reports: list[TargetReport] = []
        node.driver.target = lambda: reports[-1]  # type: ignore[method-assign]
        tracker = node.agent.target_tracker

        def offer(seq: int, t: float, x: float, y: float) -> None:
            lat, lon = origin.to_geodetic(x, y)
            reports.append(TargetReport(seq, node.epoch + t, lat, lon))
            node._target()

        reports.append(TargetReport(1, node.epoch + 1.0, 0.0, 0.0))
        node._target()
        assert not tracker.has_fix
        offer(2, 2.0, 8.0, 40.0)
        assert tracker.position(2.0) == pytest.approx((8.0, 40.0), abs=1e-6)
        offer(3, 3.0, 508.0, 40.0)  # 500 m in one second
        offer(4, 4.0, 8.0, 40.0 + 2000.0)  # past the 1000 m mission area
        reports.append(TargetReport(5, math.nan, *origin.to_geodetic(8.0, 41.0)))
        node._target()
        assert tracker.position(4.0)[0] == pytest.approx(8.0, abs=1e-6)
        offer(6, 5.0, 9.0, 41.0)  # a genuine fix is taken again
        assert tracker.t == pytest.approx(5.0)
        assert dict(node.target_rejects.totals) == {
            "out_of_area": 2,
            "jumped": 1,
            "no_clock": 1,
        }
        assert node.target_reports == 6
    finally:
        node.link.close()


def test_boat_config_fifo_is_refused_without_reading_it(tmp_path: Path) -> None:
    """A FIFO given as --config is refused at once (reading it blocked the node for good)."""
    from boats.config import load_boat_config
    from hqp_caging.errors import ConfigError

    fifo = tmp_path / "boat.toml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file") as info:
        load_boat_config(fifo)
    assert info.value.field == "--config"
