"""Attacks on and faults of the boat node, one test each (all sockets on 127.0.0.1).

Floods of bad datagrams on the peer link and on the MAVLink socket, a forged
MAVLink packet with the largest signing timestamp, FOLLOW_TARGET from an
unknown system, non-finite or too fast merger output, implausible peer
messages, exceptions in a layer, signals during start-up, a silent
autopilot, a GPS stream that stops, a peer never heard, SIGKILL in the
middle of a run, and the key-file rules.

Timing: the loop period is measured on the node's own (vehicle) clock, at
speed-up 1, and judged by its median and 95th percentile; every wall bound
is generous for a loaded 2-core machine.
"""

from __future__ import annotations

import json
import logging
import math
import os
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from boats.config import BoatConfig, DriverConfig, LinkCheckConfig
from boats.driver import CommandMode, VehicleState
from boats.errors import DriverError
from boats.keys import generate_key, link_key, load_key
from boats.link import (
    PACKET_SIZE,
    LinkReceiver,
    PeerLimits,
    PeerLink,
    WireState,
    decode,
    encode,
)
from boats.mavlink_driver import MavlinkDriver
from boats.node import Node, NodeResult, write_node_outputs
from boats.rehearse import free_udp_port
from boats.rejects import RejectLog
from boats.safety import CommandGate, SafetyConfig, SafetyMonitor
from boats.signing import check_signature, setup_signing, signing_timestamp
from boats.sim_driver import SimDriver
from boats.vehicle import VehicleFleet
from boats.vehicle_sim import Fault, VehicleSimulator, load_records
from hqp_caging.app.logio import read_lines, read_mcap
from hqp_caging.app.scenario import Scenario, default_scenario
from hqp_caging.control.merger import Merger, MergeResult, VelocityLimits
from hqp_caging.control.nsb import NSBMerger
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.geodesy import ECHO_PARK_LAKE
from hqp_caging.interfaces.phase import Phase
from tests.boats.attacktools import (
    bad_link_datagrams,
    bad_signature_frames,
    forged_frame,
    mavlink,
)

pytest.importorskip("pymavlink")

ROOT = Path(__file__).resolve().parents[2]
KEY = link_key(b"a" * 32)
ROPELESS = default_scenario().without_rope()
NOMINAL_S = 1.0 / ROPELESS.mission.control_rate_hz  # the node's control-rate layer
#: "within 20 ms of nominal" [s, vehicle time].
PERIOD_TOLERANCE_S = 0.020
NOW = 1_800_000_000.0
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}


def short(scn: Scenario, duration_s: float) -> Scenario:
    """``scn`` with its mission capped at ``duration_s`` [s]."""
    return scn.model_copy(
        update={"mission": scn.mission.model_copy(update={"duration_s": duration_s})}
    )


def period_stats(node: Node, after: float = -math.inf) -> tuple[float, float, int]:
    """(median, 95th percentile, count) of the node's loop periods after node time ``after``."""
    dts = sorted(dt for t, dt in node.periods if t > after)
    assert len(dts) >= 10, node.periods
    return statistics.median(dts), dts[int(0.95 * (len(dts) - 1))], len(dts)


def assert_nominal_period(node: Node, after: float = -math.inf) -> None:
    med, p95, _ = period_stats(node, after)
    assert abs(med - NOMINAL_S) <= PERIOD_TOLERANCE_S, (med, p95)
    assert abs(p95 - NOMINAL_S) <= PERIOD_TOLERANCE_S, (med, p95)


def key_file(tmp_path: Path, name: str = "signing.key") -> Path:
    path = tmp_path / name
    generate_key(path)
    return path


# --------------------------------------------------------------- vehicle sims
@pytest.fixture
def make_sim() -> Iterator[Callable[..., VehicleSimulator]]:
    """A vehicle simulator in a thread, stopped afterwards (and the drivers closed)."""
    sims: list[tuple[VehicleSimulator, threading.Thread]] = []

    def make(**kw: Any) -> VehicleSimulator:
        scn = kw.pop("scenario", ROPELESS)
        vs = VehicleSimulator(scn, speedup=kw.pop("speedup", 20.0), **kw)
        sims.append((vs, vs.start_thread()))
        return vs

    yield make
    for vs, th in sims:
        vs.stop()
        th.join(10.0)
        vs.close()


def connect(vs: VehicleSimulator, role: str = "port", **kw: Any) -> MavlinkDriver:
    host, port = vs.addresses[role]
    cfg = kw.pop("config", DriverConfig())
    kw.setdefault("insecure", "signing_key" not in kw)
    d = MavlinkDriver(f"udpout:{host}:{port}", cfg, **kw)
    d.open(20.0)
    return d


def run_for(d: MavlinkDriver, seconds: float, speedup: float = 20.0) -> None:
    """Let ``seconds`` of vehicle time pass (bounded in wall time)."""
    t_end = d.now() + seconds
    wall_end = time.monotonic() + 10.0 * seconds / speedup + 10.0
    while d.now() < t_end and time.monotonic() < wall_end:
        d.wait(min(d.now() + 0.25, t_end), 0.1)


def client_of(vs: VehicleSimulator, role: str = "port") -> tuple[str, int]:
    """The (single) MAVLink client address of vehicle ``role``: the driver's socket."""
    clients = list(vs.endpoints[role].clients)
    assert len(clients) == 1, clients
    return clients[0]


# ====================================================================== floods
def test_link_receive_is_bounded_per_call() -> None:
    """One receive() handles at most max_batch datagrams, or max_batch_s of work; the rest waits."""
    addr = ("127.0.0.1", 0), ("127.0.0.1", 9)
    # the count bound alone (a loaded machine may use up a 5 ms budget mid-batch)
    rx = PeerLink("port", *addr, KEY, ECHO_PARK_LAKE, max_batch=50, max_batch_s=10.0)
    one = PeerLink("port", ("127.0.0.1", 0), ("127.0.0.1", 9), KEY, ECHO_PARK_LAKE, max_batch_s=0.0)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for d in bad_link_datagrams(120):
                s.sendto(d, rx.address)
                s.sendto(d, one.address)
        time.sleep(0.2)
        counts = []
        while True:
            before = rx.stats.received
            rx.receive(0.0)
            counts.append(rx.stats.received - before)
            if counts[-1] == 0:
                break
        assert max(counts) == 50 and counts[0] == 50  # 120 queued (loopback keeps them)
        assert rx.stats.rejected["forged"] == sum(counts) == 120
        one.receive(0.0)
        assert one.stats.received == 1  # a zero time budget still makes progress, one at a time
    finally:
        rx.close()
        one.close()


def test_rejections_are_reported_at_most_once_per_second(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Every rejection is counted by reason; one WARNING with the counts per second at most."""
    now = [100.0]
    rejects = RejectLog("peer link", logging.getLogger("test.rejects"), clock=lambda: now[0])
    with caplog.at_level(logging.WARNING, logger="test.rejects"):
        for k in range(1000):
            rejects.count("forged" if k % 2 else "truncated")
            rejects.report()
            now[0] += 0.0005  # 1000 rejections in 0.5 s
        assert len(caplog.records) == 1
        now[0] += 0.6
        rejects.count("replayed")
        rejects.report()
    assert len(caplog.records) == 2
    assert "replayed=1" in caplog.records[1].getMessage()
    assert rejects.totals == {"forged": 500, "truncated": 500, "replayed": 1}


def test_mavlink_receive_is_bounded_per_call_and_socket_bound_to_the_vehicle(
    make_sim: Callable[..., VehicleSimulator], tmp_path: Path
) -> None:
    """One pump handles at most max_batch messages; the udpout socket takes only the vehicle."""
    key = load_key(key_file(tmp_path), "k")
    vs = make_sim(signing_key=key)
    d = connect(vs, signing_key=key, max_batch=20)
    try:
        sockname, peername = d.conn.port.getsockname(), d.conn.port.getpeername()
        assert sockname[0] == "127.0.0.1"  # not 0.0.0.0
        assert peername == vs.addresses["port"]
        addr = client_of(vs)
        run_for(d, 1.0)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
            for f in bad_signature_frames(50):
                other.sendto(f, addr)  # another address: dropped by the kernel
        for f in bad_signature_frames(60):
            vs.endpoints["port"].sock.sendto(f, addr)  # from the vehicle's address (queued now)
        rejected0 = d.rejected
        assert d._pump(0.0) <= 20
        assert d.rejected - rejected0 <= 20
        run_for(d, 10.0)
        assert d.rejects.totals["bad_signature"] == 60  # all of them, in later calls
    finally:
        d.close()


def _flood_node(
    tmp_path: Path, target: str, rate: float
) -> tuple[Node, NodeResult, dict[str, Any]]:
    """A node on a flooding vehicle simulator (speed-up 1, signed) for 10 s of mission."""
    key = key_file(tmp_path)
    scn = short(ROPELESS, 10.0)
    listen = free_udp_port()
    tgt = "mavlink" if target == "mavlink" else f"link:127.0.0.1:{listen}"
    cmd = [sys.executable, "-m", "tests.boats.attacktools", "--signing-key", str(key)]
    cmd += ["--target", tgt, "--rate", str(rate), "--flood-after", "0.3", "--flood-s", "60"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=ENV)
    try:
        assert proc.stdout is not None
        ready = json.loads(proc.stdout.readline())
        drv = MavlinkDriver(
            f"udpout:127.0.0.1:{ready['ports']['port']}", DriverConfig(), load_key(key, "k")
        )
        link = PeerLink(
            "port", ("127.0.0.1", listen), ("127.0.0.1", free_udp_port()), KEY, scn.geo_origin
        )
        node = Node("port", scn, drv, link, BoatConfig(), controller="nsb")
        calls: list[int] = []
        receive, pump = link.receive, drv._pump

        def counted_receive(t: float) -> Any:
            n0 = link.stats.received
            out = receive(t)
            calls.append(link.stats.received - n0)
            return out

        def counted_pump(timeout: float) -> int:
            n = pump(timeout)
            calls.append(n)
            return n

        link.receive = counted_receive  # type: ignore[method-assign]
        drv._pump = counted_pump  # type: ignore[method-assign]
        result = node.run()
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=20.0)
    flood = [json.loads(x) for x in out.splitlines() if '"flood"' in x]
    return node, result, {"calls": calls, "flood": flood}


@pytest.mark.parametrize("target", ["link", "mavlink"])
def test_flood_of_bad_datagrams_keeps_the_loop_period(tmp_path: Path, target: str) -> None:
    """A flood of bad datagrams (link: bad tag; MAVLink: bad signature) far above what the node
    can process: every receive call stays bounded and the node's loop period stays within
    20 ms of nominal (median and 95th percentile, on the node's clock)."""
    node, result, info = _flood_node(tmp_path, target, rate=30000.0)
    assert info["flood"] and info["flood"][0]["state"] == "started"
    assert result.status == 0, result.stop_reason
    if target == "link":
        assert node.link.stats.rejected["forged"] > 2000  # the flood arrived
        assert node.link.stats.accepted == 0
    else:
        assert isinstance(node.driver, MavlinkDriver)
        assert node.driver.rejects.totals["bad_signature"] > 2000
    assert max(info["calls"]) <= 256  # per call, whatever the input rate
    assert_nominal_period(node)


# ====================================================== MAVLink signing attacks
def test_forged_max_timestamp_does_not_poison_a_stream() -> None:
    """pymavlink's own check lets a forged packet with timestamp 2^48-1 lock out the genuine
    stream; the project's check verifies the signature first, so nothing changes."""
    m = mavlink()
    key = os.urandom(32)
    sender = m.MAVLink(None, srcSystem=1, srcComponent=1)
    setup_signing(sender, key)
    forged = forged_frame(2**48 - 1)

    def genuine() -> bytes:
        return bytes(sender.heartbeat_encode(11, 3, 0, 4, 3).pack(sender))

    stock = m.MAVLink(None)
    stock.robust_parsing = True
    stock.signing.secret_key, stock.signing.timestamp = key, signing_timestamp()
    assert stock.parse_buffer(genuine())[0].get_type() == "HEARTBEAT"
    stock.parse_buffer(forged)
    assert stock.parse_buffer(genuine())[0].get_type() == "BAD_DATA"  # the stock hazard

    ours = m.MAVLink(None)
    ours.robust_parsing = True
    setup_signing(ours, key, sign_outgoing=False)
    assert ours.parse_buffer(genuine())[0].get_type() == "HEARTBEAT"
    before = dict(ours.signing.stream_timestamps), ours.signing.timestamp
    assert ours.parse_buffer(forged)[0].get_type() == "BAD_DATA"
    assert (dict(ours.signing.stream_timestamps), ours.signing.timestamp) == before
    assert ours.parse_buffer(genuine())[0].get_type() == "HEARTBEAT"
    assert not check_signature(ours, bytearray(forged), 1, 1)


def test_forged_max_timestamp_packet_has_no_effect_on_the_driver(
    make_sim: Callable[..., VehicleSimulator], tmp_path: Path
) -> None:
    """The forgery sent from the vehicle's own address: the driver keeps hearing its autopilot."""
    key = load_key(key_file(tmp_path), "k")
    vs = make_sim(signing_key=key)
    d = connect(vs, signing_key=key)
    try:
        run_for(d, 2.0)
        vs.endpoints["port"].sock.sendto(forged_frame(2**48 - 1), client_of(vs))
        n0 = d.messages
        run_for(d, 5.0)
        assert d.rejects.totals["bad_signature"] == 1
        assert d.messages - n0 > 50  # 10 Hz position and attitude, 5 s
        assert d.health().link_age_s < 1.0
        assert max(d.conn.mav.signing.stream_timestamps.values()) < 2**48 - 1
    finally:
        d.close()


class _Datagrams:
    """A pymavlink UDP connection stand-in: ``recv`` hands out queued datagrams."""

    def __init__(self, mav: Any, datagrams: Sequence[bytes]) -> None:
        self.mav = mav
        self.queue = list(datagrams)
        self.fd = -1

    def recv(self) -> bytes | str:
        return self.queue.pop(0) if self.queue else ""

    def probably_vehicle_heartbeat(self, msg: Any) -> bool:
        return True

    def close(self) -> None:
        """Nothing to close."""


def test_a_partial_frame_does_not_swallow_the_next_datagram() -> None:
    """A datagram that announces a long frame and stops: the genuine frame in the next
    datagram is still parsed (each datagram on its own), the partial one is counted."""
    m = mavlink()
    key = os.urandom(32)
    sender = m.MAVLink(None, srcSystem=1, srcComponent=1)
    setup_signing(sender, key)
    parser = m.MAVLink(None)
    parser.robust_parsing = True
    setup_signing(parser, key, sign_outgoing=False)
    genuine = [
        bytes(sender.attitude_encode(1000 + i, 0.0, 0.0, 0.1 * i, 0.0, 0.0, 0.0).pack(sender))
        for i in range(5)
    ]
    partial = b"\xfd\xff\x00"  # MAVLink 2 start, payload length 255, then nothing
    d = MavlinkDriver("udpout:127.0.0.1:9", signing_key=key, max_batch_s=10.0)  # count only
    d.conn, d.mavlink = _Datagrams(parser, [x for g in genuine for x in (partial, g)]), m
    d.target_system, d.target_component, d._connected = 1, 1, True
    d._pump(0.0)
    assert d.counts["ATTITUDE"] == 5
    assert d.rejects.totals["partial_frame"] == 5


def test_unsigned_follow_target_from_an_unknown_system_is_ignored(
    make_sim: Callable[..., VehicleSimulator],
) -> None:
    """FOLLOW_TARGET counts only from the autopilot or a configured system id."""
    m = mavlink()
    vs = make_sim()
    d = connect(vs)  # unsigned (insecure): anyone on the link may send
    allow = connect(vs, "starboard", config=DriverConfig(target_systems=(99,)))
    try:
        run_for(d, 1.0)
        run_for(allow, 1.0)
        intruder = m.MAVLink(None, srcSystem=99, srcComponent=1)
        lat, lon = ECHO_PARK_LAKE.to_geodetic(3.0, 40.0)
        msg = intruder.follow_target_encode(
            0, 1, round(lat * 1e7), round(lon * 1e7), 0.0, [0.0] * 3, [0.0] * 3,
            [1.0, 0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3, 0,
        )  # fmt: skip
        frame = bytes(msg.pack(intruder))
        vs.endpoints["port"].sock.sendto(frame, client_of(vs, "port"))
        vs.endpoints["starboard"].sock.sendto(frame, client_of(vs, "starboard"))
        run_for(d, 2.0)
        run_for(allow, 2.0)
        assert d.target() is None
        assert d.rejects.totals["follow_target_refused"] == 1
        rep = allow.target()
        assert rep is not None and rep.lat == pytest.approx(lat, abs=1e-6)
    finally:
        d.close()
        allow.close()


def test_signing_is_required_unless_insecure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    """No key: the driver refuses; `hqp-caging boat` exits 2 with one line; --insecure-mavlink
    runs unsigned and warns at start and every minute."""
    from hqp_caging.app.cli import main

    with pytest.raises(ConfigError, match="insecure-mavlink"):
        MavlinkDriver("udpout:127.0.0.1:9")
    link = key_file(tmp_path, "link.key")
    args = ["boat", "--role", "port", "--driver", "mavlink:udpout:127.0.0.1:9"]
    args += ["--listen", "127.0.0.1:0", "--peer", "127.0.0.1:9", "--key", str(link)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--signing-key" in err[0]
    d = MavlinkDriver("udpout:127.0.0.1:9", insecure=True)
    with caplog.at_level(logging.WARNING, logger="boats.mavlink_driver"):
        d._warn_insecure(1000.0)  # start
        d._warn_insecure(1030.0)
        d._warn_insecure(1061.0)  # a minute later
    warnings = [r for r in caplog.records if "signing is OFF" in r.getMessage()]
    assert len(warnings) == 2


# ====================================================== command gate, peer data
class FaultyMerger:
    """A real NSB merger whose output turns to ``value`` (or raises it) after ``after`` merges."""

    name = "faulty"

    def __init__(self, after: int, value: float | BaseException) -> None:
        self.inner: Merger = NSBMerger()
        self.after = after
        self.value = value
        self.calls = 0

    def merge(self, tasks: Sequence[Any], p: object, limits: VelocityLimits | None = None) -> Any:
        self.calls += 1
        res = self.inner.merge(tasks, p, limits)
        if self.calls <= self.after:
            return res
        if isinstance(self.value, BaseException):
            raise self.value
        return MergeResult(np.full(4, self.value), "faulty", "faulty")


def _two_nodes(
    tmp_path: Path,
    port_merger: Any,
    duration_s: float = 60.0,
    config: BoatConfig | None = None,
) -> tuple[dict[str, Node], dict[str, NodeResult], VehicleFleet, list[tuple[float, float]]]:
    """Both boats' nodes in threads on one fleet (speed-up 40); the port node's setpoints."""
    scn = short(default_scenario(), duration_s)
    fleet = VehicleFleet(scn)
    cfg = config or BoatConfig(safety=SafetyConfig(stop_linger_s=2.0))
    p1, p2 = free_udp_port(), free_udp_port()
    nodes: dict[str, Node] = {}
    for role, lp, pp in (("port", p1, p2), ("starboard", p2, p1)):
        drv = SimDriver(fleet, role, CommandMode.SETPOINT, 40.0)
        link = PeerLink(role, ("127.0.0.1", lp), ("127.0.0.1", pp), KEY, scn.geo_origin)
        nodes[role] = Node(role, scn, drv, link, cfg, controller="nsb", out=tmp_path / role)
    nodes["port"].agent.merger = port_merger
    sent: list[tuple[float, float]] = []
    drv_port = nodes["port"].driver
    real_send = drv_port.send_velocity

    def record(vx: float, vy: float, heading: float) -> None:
        sent.append((vx, vy))
        real_send(vx, vy, heading)

    drv_port.send_velocity = record  # type: ignore[method-assign]
    results: dict[str, NodeResult] = {}
    threads = [
        threading.Thread(target=lambda r=r, n=n: results.__setitem__(r, n.run()), daemon=True)
        for r, n in nodes.items()
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join(120.0)
    assert set(results) == {"port", "starboard"}
    return nodes, results, fleet, sent


@pytest.mark.parametrize("value", [50.0, math.inf, -math.inf, math.nan])
def test_no_insane_setpoint_leaves_the_node(tmp_path: Path, value: float) -> None:
    """A merger output of 50 m/s is clamped to v_max (counted); inf or NaN stops the boat with a
    safety event; no setpoint faster than v_max or non-finite reaches the driver."""
    merger = FaultyMerger(after=3, value=value)
    _, results, fleet, sent = _two_nodes(tmp_path, merger, duration_s=25.0)
    port = results["port"]
    assert merger.calls > 3  # the faulty output was produced
    assert sent, "no setpoint was sent"
    assert all(math.isfinite(vx) and math.isfinite(vy) for vx, vy in sent)
    v_max = ROPELESS.controller.v_max
    assert max(math.hypot(vx, vy) for vx, vy in sent) <= v_max + 1e-9
    gate = port.record["gate"]
    if math.isfinite(value):
        assert gate["clamped"] >= 1
        assert not port.stop_reason.startswith("safety stop")
    else:
        assert gate["non_finite"] >= 1
        assert port.stop_reason.startswith("safety stop: invalid command"), port.stop_reason
        ap = fleet.vehicles["port"]
        assert ap.mode == "HOLD" and not ap.armed
        peer_stops = results["starboard"].record["peer_stops"]
        assert peer_stops and peer_stops[0]["reason"] == "invalid command"


def test_setpoints_leading_out_of_the_fence_are_refused() -> None:
    """A velocity that would leave the fence within the look-ahead is refused (zero, counted);
    one inward or along the fence passes; a too fast one is clamped to v_max first."""
    gate = CommandGate(1.5, SafetyMonitor(SafetyConfig(fence_radius_m=50.0), ECHO_PARK_LAKE), 2.0)
    near = StateEstimate(0.0, 0.0, 48.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.1, False)  # 2 m inside
    assert gate.check(0.0, near, 0.0, 1.5) == (0.0, 0.0, None)  # outside within 2 s
    assert gate.check(0.0, near, 0.0, -1.5) == (0.0, -1.5, None)
    assert gate.check(0.0, near, 0.5, 0.0) == (0.5, 0.0, None)
    vx, vy, event = gate.check(0.0, near, -50.0, 0.0)
    assert (vx, vy, event) == (-1.5, 0.0, None)
    assert gate.counts == {"outside_fence": 1, "clamped": 1}


def _wire(**kw: Any) -> WireState:
    lat, lon = ECHO_PARK_LAKE.to_geodetic(5.0, 0.0)
    base: dict[str, Any] = {
        "sender": "starboard",
        "phase": Phase.APPROACH,
        "ready": True,
        "stopped": False,
        "stop_code": 0,
        "session": 7,
        "seq": 1,
        "stamp": NOW,
        "lat": lat,
        "lon": lon,
        "v_north": 0.5,
        "v_east": 0.0,
        "heading_deg": 0.0,
    }
    base.update(kw)
    return WireState(**base)


def test_implausible_peer_messages_are_rejected() -> None:
    """Authentic messages with absurd speeds, positions far outside the mission area or
    impossibly far from the last report are rejected and counted; a stop flag still gets in."""
    rx = LinkReceiver("port", KEY, origin=ECHO_PARK_LAKE, limits=PeerLimits())
    far_lat, far_lon = ECHO_PARK_LAKE.to_geodetic(10_000.0, 0.0)
    jump_lat, jump_lon = ECHO_PARK_LAKE.to_geodetic(5.0, 300.0)
    near_lat, near_lon = ECHO_PARK_LAKE.to_geodetic(5.0, 3.0)
    cases = [
        (_wire(seq=1, v_north=1e6), "too_fast"),
        (_wire(seq=2, v_east=3.4e38), "too_fast"),
        (_wire(seq=3, lat=far_lat, lon=far_lon), "out_of_area"),
    ]
    for msg, reason in cases:
        assert rx.accept(encode(msg, KEY), NOW) is None
        assert rx.stats.rejected[reason] >= 1
    assert rx.accept(encode(_wire(seq=4), KEY), NOW) is not None
    jumped = _wire(seq=5, stamp=NOW + 1.0, lat=jump_lat, lon=jump_lon)
    assert rx.accept(encode(jumped, KEY), NOW + 1.0) is None
    assert rx.stats.rejected["jumped"] == 1
    near = _wire(seq=6, stamp=NOW + 1.0, lat=near_lat, lon=near_lon)
    assert rx.accept(encode(near, KEY), NOW + 1.0) is not None  # 3 m in 1 s: fine
    stop = _wire(seq=7, stamp=NOW + 1.1, stopped=True, stop_code=1, lat=far_lat, lon=far_lon)
    got = rx.accept(encode(stop, KEY), NOW + 1.1)
    assert got is not None and got.stopped and rx.stats.peer_stopped == 1


def test_implausible_peer_messages_never_reach_the_agent() -> None:
    """Over UDP: the link drops the implausible messages; only the sane one is delivered."""
    rx = PeerLink(
        "port",
        ("127.0.0.1", 0),
        ("127.0.0.1", 9),
        KEY,
        ECHO_PARK_LAKE,
        epoch=NOW,
        limits=LinkCheckConfig().limits,
    )
    far_lat, far_lon = ECHO_PARK_LAKE.to_geodetic(0.0, 10_000.0)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for msg in (
                _wire(seq=1, v_north=1e6),
                _wire(seq=2, v_north=3.4e38),
                _wire(seq=3, lat=far_lat, lon=far_lon),
                _wire(seq=4),
            ):
                s.sendto(encode(msg, KEY), rx.address)
        got: list[Any] = []
        deadline = time.monotonic() + 2.0
        while rx.stats.received < 4 and time.monotonic() < deadline:
            got += rx.receive(0.0)
            time.sleep(0.01)
        assert len(got) == 1 and got[0].velocity[1] == pytest.approx(0.5)
        assert rx.stats.rejected["too_fast"] == 2 and rx.stats.rejected["out_of_area"] == 1
    finally:
        rx.close()


# ============================================================= node faults
@pytest.mark.parametrize(
    "error",
    [RuntimeError("solver blew up"), np.linalg.LinAlgError("singular"), ZeroDivisionError("x")],
)
def test_exception_in_the_merger_stops_safely_tells_the_peer_and_keeps_records(
    tmp_path: Path, error: Exception
) -> None:
    """An exception escaping the merger: HOLD and disarm, the peer gets a stop message, the
    records are on disk, and the node ends with status 1 and the reason."""
    _, results, fleet, _ = _two_nodes(tmp_path, FaultyMerger(after=3, value=error))
    port = results["port"]
    assert port.status == 1
    assert port.stop_reason.startswith(f"node fault: {type(error).__name__}"), port.stop_reason
    ap = fleet.vehicles["port"]
    assert ap.mode == "HOLD" and not ap.armed
    stops = results["starboard"].record["peer_stops"]
    assert stops and stops[0]["reason"] == "node fault"
    lines = read_lines(tmp_path / "port" / "node.jsonl")
    assert any(r.get("kind") == "node fault" for r in lines)
    assert any(r["type"] == "tick" for r in lines)
    messages, complete = read_mcap(tmp_path / "port" / "log.mcap")
    assert complete and any(m.topic == "/port/state" for m in messages)
    files = write_node_outputs(port, tmp_path / "port")
    rec = json.loads((tmp_path / "port" / "node.json").read_text())
    assert rec["status"] == 1 and rec["fault"].startswith(type(error).__name__)
    assert {f.name for f in files} >= {"node.json", "node.jsonl", "log.mcap"}


def test_cli_node_fault_exits_non_zero_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """`hqp-caging boat` whose node raises ValueError in a layer exits 1 with one error line."""
    from hqp_caging.app.cli import main

    def broken(self: Node) -> None:
        raise ValueError("bad report")

    monkeypatch.setattr(Node, "_target", broken)
    out = tmp_path / "out"
    args = ["boat", "--role", "port", "--driver", "sim:speedup=50", "--listen", "127.0.0.1:0"]
    args += ["--peer", f"127.0.0.1:{free_udp_port()}", "--key", str(key_file(tmp_path))]
    args += ["--out", str(out)]
    assert main(args) == 1
    err = [x for x in capsys.readouterr().err.splitlines() if x.startswith("hqp-caging")]
    assert err == ["hqp-caging boat: error: port: node fault: ValueError: bad report"]
    assert json.loads((out / "node.json").read_text())["status"] == 1


class _StagedDriver(SimDriver):
    """A simulated vehicle on which SIGTERM arrives at a chosen start-up stage."""

    def __init__(self, fleet: VehicleFleet, stage: str, log: list[str]) -> None:
        super().__init__(fleet, "port", CommandMode.SETPOINT, math.inf)
        self.stage = stage
        self.log = log
        self.node: Node | None = None
        self._waits = 0

    def _signal(self, stage: str) -> None:
        if stage == self.stage and self.node is not None:
            self.node._on_signal(signal.SIGTERM, None)

    def open(self, timeout_s: float, cancel: Callable[[], bool] | None = None) -> None:
        self._signal("open")
        if cancel is not None and cancel():
            raise DriverError("connect", "cancelled")
        super().open(timeout_s, cancel)

    def state(self) -> VehicleState:
        if self.stage == "telemetry":  # nothing from the vehicle yet: no position, no attitude
            return VehicleState(time_s=self.now())
        return super().state()

    def wait(self, until: float, max_wall_s: float, also: Sequence[int] = ()) -> float:
        self._waits += 1
        if self._waits == 2:
            self._signal("telemetry")
        return super().wait(until, max_wall_s, also)

    def request_mode(self, mode: str) -> None:
        self._signal("set_mode")
        super().request_mode(mode)

    def request_arm(self, arm: bool) -> None:
        self._signal("arm" if arm else "")
        super().request_arm(arm)

    def stop(self) -> None:
        self.log.append("halt")
        super().stop()

    def arm(self, arm: bool = True, timeout_s: float = 5.0) -> None:
        self.log.append("arm" if arm else "disarm")
        super().arm(arm, timeout_s)


@pytest.mark.parametrize("stage", ["open", "telemetry", "set_mode", "arm"])
def test_sigterm_during_start_up_halts_then_tells_the_peer(tmp_path: Path, stage: str) -> None:
    """SIGTERM at any start-up stage: no exception, the boat is halted first, then the peer is
    told (stop code 4, operator stop), then disarmed; the run ends as an operator stop."""
    fleet = VehicleFleet(ROPELESS, roles=("port",))
    calls: list[str] = []
    drv = _StagedDriver(fleet, stage, calls)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(5.0)
        link = PeerLink("port", ("127.0.0.1", 0), peer.getsockname(), KEY, ROPELESS.geo_origin)
        real_send = link.send

        def send(t: float, msg: Any, stop_code: int = 0) -> None:
            calls.append(f"peer:{stop_code}")
            real_send(t, msg, stop_code)

        link.send = send  # type: ignore[method-assign]
        node = Node("port", ROPELESS, drv, link, BoatConfig(), out=tmp_path)
        drv.node = node
        result = node.run()
        data = peer.recv(PACKET_SIZE + 1)
    assert result.status == 0 and result.stop_reason == "operator stop (SIGTERM)"
    assert "halt" in calls and "peer:4" in calls
    assert calls.index("halt") < calls.index("peer:4")
    if "disarm" in calls:
        assert calls.index("peer:4") < calls.index("disarm")
    wire = decode(data, KEY)
    assert wire.stopped and wire.stop_code == 4
    assert any(r.get("kind") == "stopped" for r in read_lines(tmp_path / "node.jsonl"))


def test_sigterm_before_the_autopilot_answers(tmp_path: Path) -> None:
    """`hqp-caging boat` waiting for a silent MAVLink autopilot: SIGTERM ends it at once (not
    after the connect timeout), exit 0, the peer is told, node.json is written."""
    key = key_file(tmp_path, "link.key")
    out = tmp_path / "out"
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(10.0)
        cmd = [sys.executable, "-m", "hqp_caging", "boat", "--role", "port", "--driver"]
        cmd += [f"mavlink:udpout:127.0.0.1:{free_udp_port()}", "--insecure-mavlink"]
        cmd += ["--listen", "127.0.0.1:0", "--peer", f"127.0.0.1:{peer.getsockname()[1]}"]
        cmd += ["--key", str(key), "--out", str(out)]
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV
        )
        try:
            assert proc.stdout is not None
            assert proc.stdout.readline().startswith("hqp-caging boat: port")
            time.sleep(0.5)
            t0 = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            rest, _ = proc.communicate(timeout=20.0)
            elapsed = time.monotonic() - t0
            data = peer.recv(PACKET_SIZE + 1)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert proc.returncode == 0, rest
    assert elapsed < DriverConfig().connect_timeout_s / 2  # did not sit out the timeout
    assert "operator stop (SIGTERM)" in rest
    wire = decode(data, link_key(load_key(key)))
    assert wire.stopped and wire.stop_code == 4 and not wire.ready
    assert abs(wire.stamp - time.time()) < 60.0  # no vehicle clock: this computer's
    assert json.loads((out / "node.json").read_text())["stop_reason"] == "operator stop (SIGTERM)"


def test_silent_autopilot_does_not_stall_the_loop(
    make_sim: Callable[..., VehicleSimulator],
) -> None:
    """The autopilot falls silent: the node stops (link lost), its HOLD request gets no ack, and
    the loop keeps its period meanwhile; the missing ack is an event."""
    vs = make_sim(speedup=1.0, faults=[Fault("silence", "port", 5.0)])
    cfg = BoatConfig(safety=SafetyConfig(stop_linger_s=4.0))
    host, port = vs.addresses["port"]
    drv = MavlinkDriver(f"udpout:{host}:{port}", cfg.driver, insecure=True)
    scn = short(ROPELESS, 60.0)
    link = PeerLink("port", ("127.0.0.1", 0), ("127.0.0.1", 9), KEY, scn.geo_origin)
    node = Node("port", scn, drv, link, cfg, controller="nsb")
    result = node.run()
    assert result.stop_reason.startswith("safety stop: autopilot link lost"), result.stop_reason
    trip = next(e for e in result.record["events"] if e["kind"] == "safety stop")
    assert_nominal_period(node, after=trip["t"])  # the stop did not block the loop
    assert max(dt for t, dt in node.periods if t > trip["t"]) < 0.5
    missing = [e for e in result.record["events"] if e["kind"] == "command no_ack"]
    assert missing and missing[0]["command"] == "set_mode(HOLD)"


def test_gps_stream_stopping_is_a_gps_loss(make_sim: Callable[..., VehicleSimulator]) -> None:
    """GPS_RAW_INT stops while every other message goes on: the node stops for GPS loss."""
    vs = make_sim(speedup=20.0)
    m = mavlink()
    ep = vs.endpoints["port"]
    host, port = vs.addresses["port"]
    drv = MavlinkDriver(f"udpout:{host}:{port}", DriverConfig(), insecure=True)
    scn = short(ROPELESS, 60.0)
    link = PeerLink("port", ("127.0.0.1", 0), ("127.0.0.1", 9), KEY, scn.geo_origin)
    node = Node("port", scn, drv, link, BoatConfig(), controller="nsb")
    cut_at: list[float] = []

    def cut() -> None:  # 2 s into the mission, the GPS stream stops; the fix does not
        wall_end = time.monotonic() + 60.0
        while not math.isfinite(node.t_start) and time.monotonic() < wall_end:
            time.sleep(0.002)
        t_cut = vs.fleet.t + 2.0
        while vs.fleet.t < t_cut and time.monotonic() < wall_end:
            time.sleep(0.002)
        ep.intervals[m.MAVLINK_MSG_ID_GPS_RAW_INT] = -1.0
        cut_at.append(vs.fleet.unix0 + vs.fleet.t)

    threading.Thread(target=cut, daemon=True).start()
    result = node.run()
    # the link is judged before the GPS: the rest of the telemetry went on
    assert result.stop_reason.startswith("safety stop: GPS fix lost"), result.stop_reason
    trip = next(e for e in result.record["events"] if e["kind"] == "safety stop")
    t_cut = cut_at[0] - node.epoch  # node time of the cut
    assert trip["t"] == pytest.approx(t_cut + 3.0, abs=1.5)  # gps_loss_s = 3 s after it


def test_peer_never_heard_disarms_after_the_timeout() -> None:
    """Armed and no word from the peer for peer_wait_s: the node stops, disarms and says why."""
    fleet = VehicleFleet(ROPELESS, roles=("port",))
    drv = SimDriver(fleet, "port", CommandMode.SETPOINT, math.inf)
    link = PeerLink("port", ("127.0.0.1", 0), ("127.0.0.1", 9), KEY, ROPELESS.geo_origin)
    cfg = BoatConfig(safety=SafetyConfig(peer_wait_s=20.0, stop_linger_s=1.0))
    result = Node("port", ROPELESS, drv, link, cfg, controller="nsb").run()
    assert result.stop_reason.startswith("safety stop: peer never heard"), result.stop_reason
    trip = next(e for e in result.record["events"] if e["kind"] == "safety stop")
    assert trip["t"] - result.record["t_start"] == pytest.approx(20.0, abs=0.5)
    ap = fleet.vehicles["port"]
    assert ap.mode == "HOLD" and not ap.armed


# ============================================================= crash-safe logs
def _wait_for(cond: Callable[[], bool], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def test_sigkill_mid_run_leaves_a_readable_log(tmp_path: Path) -> None:
    """SIGKILL a running node: its MCAP log reads back with the standard reader up to about its
    last second, and its line records up to the kill."""
    key = key_file(tmp_path, "link.key")
    out = tmp_path / "out"
    speedup = 5.0
    cmd = [sys.executable, "-m", "hqp_caging", "boat", "--role", "port", "--driver"]
    cmd += [f"sim:speedup={speedup:g}", "--listen", "127.0.0.1:0"]
    cmd += ["--peer", f"127.0.0.1:{free_udp_port()}", "--key", str(key), "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=ENV)
    try:
        jsonl = out / "node.jsonl"

        def ticks() -> list[dict[str, Any]]:
            return [r for r in read_lines(jsonl) if r["type"] == "tick"] if jsonl.exists() else []

        _wait_for(lambda: len(ticks()) >= 12, 60.0)  # 1 Hz ticks at 5x: a few wall seconds
        proc.send_signal(signal.SIGKILL)
        proc.wait(10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    last_tick = max(float(r["t"]) for r in ticks())
    messages, complete = read_mcap(out / "log.mcap")
    assert not complete  # no summary: the process died
    states = [json.loads(m.data) for m in messages if m.topic == "/port/state"]
    assert states, [m.topic for m in messages]
    # flushed at least once per wall second: at most ~1 s x speed-up (+ a tick) behind
    assert max(float(s["t"]) for s in states) >= last_tick - speedup * 1.0 - 1.5
    assert [s["t"] for s in states] == sorted(s["t"] for s in states)


def test_sigkill_of_the_vehicle_simulator_leaves_its_records(tmp_path: Path) -> None:
    """SIGKILL the vehicle simulator: vehicles.jsonl holds the true states up to ~1 s before."""
    out = tmp_path / "vehicles"
    cmd = [sys.executable, "-m", "boats.vehicle_sim", "--speedup", "20", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=ENV)
    last = 0.0
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            ev = json.loads(line)
            if ev.get("event") == "clock":
                last = float(ev["t"])
                if last >= 30.0:
                    break
        proc.send_signal(signal.SIGKILL)
        proc.wait(10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not (out / "vehicles.npz").exists()
    arrays, info = load_records(out)
    assert info.get("incomplete") is True
    for role in ("port", "starboard"):
        assert arrays[role].shape[1] > 3 and arrays[role][-1, 0] >= last - 1.0


# ================================================================= key files
def test_key_file_rules(tmp_path: Path) -> None:
    """0600, no symlink, no overwrite; group/world-readable refused; short passphrase refused;
    hex of the wrong length refused."""
    k = tmp_path / "k.key"
    generate_key(k)
    assert (k.stat().st_mode & 0o777) == 0o600
    before = k.read_bytes()
    with pytest.raises(ConfigError, match="never overwritten"):
        generate_key(k)
    assert k.read_bytes() == before
    target = tmp_path / "elsewhere"
    (tmp_path / "link").symlink_to(target)
    with pytest.raises(ConfigError):
        generate_key(tmp_path / "link")
    assert not target.exists()  # not written through the link
    for mode in (0o644, 0o640, 0o604, 0o620):
        os.chmod(k, mode)
        with pytest.raises(ConfigError, match="chmod 600"):
            load_key(k)
    os.chmod(k, 0o600)
    assert len(load_key(k)) == 32

    def write(name: str, text: str) -> Path:
        p = tmp_path / name
        p.write_text(text)
        os.chmod(p, 0o600)
        return p

    with pytest.raises(ConfigError, match="shorter than 16"):
        load_key(write("short", "x\n"))
    with pytest.raises(ConfigError, match="62 hex characters"):
        load_key(write("hex62", "ab" * 31 + "\n"))
    assert len(load_key(write("pass", "a long enough passphrase\n"))) == 32
    assert load_key(write("hex64", "0f" * 32 + "\n")) == bytes.fromhex("0f" * 32)
