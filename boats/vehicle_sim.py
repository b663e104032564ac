"""MAVLink vehicle simulator: both boats of a scenario, each a MAVLink 2 vehicle on UDP.

One process runs the project's simulator for both boats together
(:class:`~boats.vehicle.VehicleFleet`, one world, so a rope or object coupling
can join them) and exposes each boat as an ArduPilot-Rover-like vehicle on
its own UDP port (system id 1 for port, 2 for starboard, component 1):

* telemetry in vehicle time: HEARTBEAT (1 Hz, ``MAV_TYPE_SURFACE_BOAT``,
  ``MAV_AUTOPILOT_ARDUPILOTMEGA``, Rover custom modes), and, at 1 Hz until a
  client asks for another rate with ``MAV_CMD_SET_MESSAGE_INTERVAL``:
  GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD, SYSTEM_TIME, GPS_RAW_INT,
  SYS_STATUS. Messages are emitted at simulation steps (``mission.dt``,
  0.1 s), so rates above 10 Hz are capped at 10 Hz; the estimator they report
  updates at 10 Hz;
* commands: COMMAND_LONG (ARM_DISARM, DO_SET_MODE, SET_MESSAGE_INTERVAL,
  REQUEST_MESSAGE), SET_MODE, SET_POSITION_TARGET_GLOBAL_INT,
  MANUAL_CONTROL, RC_CHANNELS_OVERRIDE, each acknowledged as ArduPilot does;
  STATUSTEXT for refusals and failsafes (the :class:`~boats.vehicle.Autopilot`
  model);
* with the scenario's rope: rope and floating object couple the two hulls,
  and each report of the object's GPS puck (``[target]`` rate, noise and
  latency) goes to both nodes as FOLLOW_TARGET (position only);
* MAVLink 2 signing with ``--signing-key``: telemetry is signed and unsigned
  or badly signed input is dropped (and counted); the signature is checked
  before the timestamp is believed (:mod:`boats.signing`); each endpoint
  handles at most :data:`MAX_BATCH` datagrams per loop pass;
* clients: a vehicle answers every address that sent it a valid message in
  the last 10 s (like ArduPilot's UDP output to a GCS).

Clock. Simulation time runs ``--speedup`` times faster than the wall clock;
``time_boot_ms`` (each vehicle has its own boot time) and SYSTEM_TIME's Unix
time (``unix0 + t``, the same for both vehicles, as GPS time would be) carry
it to the nodes, which follow it. If the machine cannot keep up, simulation
time slows down rather than jumps. ``--wait-clients`` holds the clock at 0
(heartbeats only) until every vehicle has heard from a client, so a rehearsal
starts from the scenario's poses.

Faults for tests: ``--gps-outage ROLE:T0:T1`` (no fix in [T0, T1) s),
``--silence ROLE:T0[:T1]`` (the vehicle's link is cut: it neither sends nor
hears).

Command line: ``python -m boats.vehicle_sim [SCENARIO.toml] --speedup 10``.
It prints one JSON line ``{"event": "ready", "ports": {...}, "unix0": ...}``
when its sockets are bound, then ``{"event": "clock", "t": ...}`` every
simulated second. With ``--out`` it appends the true states, the rope's
record and the autopilots' status texts to ``vehicles.jsonl`` every
simulated second (:class:`~hqp_caging.app.logio.LineLog`, so a killed
simulator leaves them: :func:`load_records`), and on SIGINT/SIGTERM writes
``vehicles.npz`` (true states) and ``vehicles.json`` (events, counters),
each atomically, and exits 0.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import select
import signal
import socket
import struct
import sys
import threading
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from boats.frames import ROVER_MODES, deg_to_e7
from boats.keys import load_key
from boats.mavlink_driver import parse_datagram
from boats.signing import setup_signing
from boats.vehicle import SYSIDS, Autopilot, AutopilotConfig, VehicleFleet
from hqp_caging.app.logio import LineLog, atomic_file, read_lines, write_json_atomic
from hqp_caging.app.scenario import Scenario, default_scenario, load_scenario
from hqp_caging.errors import ConfigError, HqpCagingError

__all__ = ["Fault", "MavlinkEndpoint", "VehicleSimulator", "load_records", "main"]

log = logging.getLogger(__name__)

#: Forget a client address after this long without a valid message [s, wall].
CLIENT_TIMEOUT_S = 10.0
#: Datagrams handled per endpoint and loop pass, at most.
MAX_BATCH = 256
#: Parsers kept (one per client address), at most; the oldest is dropped.
MAX_PARSERS = 64
_DEFAULT_HZ = 1.0


def _mavlink() -> Any:
    from pymavlink.dialects.v20 import ardupilotmega

    return ardupilotmega


@dataclass(frozen=True)
class Fault:
    """A scheduled fault.

    Attributes:
        kind: ``"gps_outage"`` or ``"silence"``.
        role: which vehicle.
        t0: start [s, simulation time].
        t1: end [s] (inf: never).
    """

    kind: str
    role: str
    t0: float
    t1: float = math.inf


class _Sink:
    """File-like object the MAVLink encoder writes to: one datagram per message."""

    def __init__(self, endpoint: MavlinkEndpoint) -> None:
        self.endpoint = endpoint

    def write(self, buf: bytes) -> None:
        self.endpoint.transmit(bytes(buf))


class MavlinkEndpoint:
    """One vehicle's MAVLink 2 endpoint on a UDP socket.

    Args:
        role: vehicle name.
        vehicle: its autopilot model.
        fleet: the fleet (clock, telemetry).
        address: (host, port) to bind; port 0 picks a free one.
        signing_key: MAVLink 2 signing key, or None.
    """

    def __init__(
        self,
        role: str,
        vehicle: Autopilot,
        fleet: VehicleFleet,
        address: tuple[str, int],
        signing_key: bytes | None = None,
    ) -> None:
        m = _mavlink()
        self.m = m
        self.role = role
        self.vehicle = vehicle
        self.fleet = fleet
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(address)
        self.sock.setblocking(False)
        self.key = signing_key
        self.mav = m.MAVLink(_Sink(self), srcSystem=vehicle.sysid, srcComponent=1)
        if signing_key is not None:
            setup_signing(self.mav, signing_key, sign_outgoing=True)
        self.parsers: dict[tuple[str, int], Any] = {}
        self.clients: dict[tuple[str, int], float] = {}
        self.intervals: dict[int, float] = {
            m.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
            **{
                getattr(m, f"MAVLINK_MSG_ID_{name}"): 1.0 / _DEFAULT_HZ
                for name in (
                    "GLOBAL_POSITION_INT",
                    "ATTITUDE",
                    "VFR_HUD",
                    "SYSTEM_TIME",
                    "GPS_RAW_INT",
                    "SYS_STATUS",
                )
            },
        }
        self.next_due: dict[int, float] = {}
        self.target_sent = 0
        self.muted = False
        self.stats: Counter[str] = Counter()

    @property
    def address(self) -> tuple[str, int]:
        """Bound (host, port)."""
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    def fileno(self) -> int:
        """Socket descriptor."""
        return self.sock.fileno()

    # --------------------------------------------------------------- output
    def transmit(self, buf: bytes) -> None:
        """Send one encoded message to every live client."""
        if self.muted:
            return
        wall = time.monotonic()
        for addr, last in list(self.clients.items()):
            if wall - last > CLIENT_TIMEOUT_S:
                del self.clients[addr]
                continue
            try:
                self.sock.sendto(buf, addr)
                self.stats["sent"] += 1
            except OSError:
                self.stats["send_errors"] += 1

    def heartbeat(self) -> None:
        """Send a HEARTBEAT now."""
        m, ap = self.m, self.vehicle
        base = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if ap.armed:
            base |= m.MAV_MODE_FLAG_SAFETY_ARMED
        if ap.mode == "GUIDED":
            base |= m.MAV_MODE_FLAG_GUIDED_ENABLED
        if ap.mode == "MANUAL":
            base |= m.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        status = m.MAV_STATE_ACTIVE if ap.armed else m.MAV_STATE_STANDBY
        self.mav.heartbeat_send(
            m.MAV_TYPE_SURFACE_BOAT,
            m.MAV_AUTOPILOT_ARDUPILOTMEGA,
            base,
            ROVER_MODES[ap.mode],
            status,
        )

    def send_message(self, msg_id: int) -> None:
        """Send one telemetry message of id ``msg_id`` with the current state."""
        m, fleet, ap = self.m, self.fleet, self.vehicle
        t = fleet.t
        if msg_id == m.MAVLINK_MSG_ID_HEARTBEAT:
            self.heartbeat()
            return
        st = fleet.state(self.role)
        boot_ms = fleet.boot_ms(self.role, t) & 0xFFFFFFFF
        hdg_cd = round(math.degrees(st.yaw_ned) * 100.0) % 36000
        if msg_id == m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            self.mav.global_position_int_send(
                boot_ms,
                deg_to_e7(st.lat),
                deg_to_e7(st.lon),
                0,
                0,
                round(st.v_north * 100.0),
                round(st.v_east * 100.0),
                0,
                hdg_cd,
            )
        elif msg_id == m.MAVLINK_MSG_ID_ATTITUDE:
            self.mav.attitude_send(boot_ms, 0.0, 0.0, st.yaw_ned, 0.0, 0.0, st.yaw_rate_ned)
        elif msg_id == m.MAVLINK_MSG_ID_VFR_HUD:
            self.mav.vfr_hud_send(
                st.groundspeed,
                st.groundspeed,
                hdg_cd // 100,
                round(min(abs(st.throttle_pct), 100.0)),
                0.0,
                0.0,
            )
        elif msg_id == m.MAVLINK_MSG_ID_SYSTEM_TIME:
            self.mav.system_time_send(round((fleet.unix0 + t) * 1e6), boot_ms)
        elif msg_id == m.MAVLINK_MSG_ID_GPS_RAW_INT:
            fix = ap.gps_fix(t)
            ok = fix >= 3
            self.mav.gps_raw_int_send(
                round((fleet.unix0 + t) * 1e6),
                fix,
                deg_to_e7(st.lat) if ok else 0,
                deg_to_e7(st.lon) if ok else 0,
                0,
                120 if ok else 9999,
                200 if ok else 9999,
                round(st.groundspeed * 100.0) if ok else 0,
                hdg_cd if ok else 0,
                12 if ok else 0,
            )
        elif msg_id == m.MAVLINK_MSG_ID_SYS_STATUS:
            sensors = m.MAV_SYS_STATUS_SENSOR_GPS | m.MAV_SYS_STATUS_SENSOR_3D_MAG
            healthy = sensors if ap.gps_fix(t) >= 3 else m.MAV_SYS_STATUS_SENSOR_3D_MAG
            self.mav.sys_status_send(
                sensors, sensors, healthy, 100, 12000, -1, -1, 0, 0, 0, 0, 0, 0
            )
        else:
            self.stats["unsupported_request"] += 1

    def flush_texts(self) -> None:
        """Send the queued status texts (dropped when nobody listens)."""
        if not self.muted and self.clients:
            for st in self.vehicle.outbox:
                self.mav.statustext_send(st.severity, st.text.encode()[:50])
        self.vehicle.outbox.clear()

    def emit_due(self, t: float) -> None:
        """Send the telemetry due at simulation time ``t`` [s], and queued status texts."""
        self.flush_texts()
        if self.muted or not self.clients:
            return
        for msg_id, interval in self.intervals.items():
            if interval <= 0.0:
                continue
            due = self.next_due.get(msg_id, t)
            if t + 1e-9 >= due:
                try:
                    self.send_message(msg_id)
                except (struct.error, ValueError, OverflowError) as exc:  # never stop the vehicle
                    self.stats["encode_errors"] += 1
                    log.warning("%s: cannot encode message %d: %s", self.role, msg_id, exc)
                due += interval
                self.next_due[msg_id] = due if due > t else t + interval
        self.send_target()

    def send_target(self) -> None:
        """Relay a new report of the floating object as FOLLOW_TARGET (position only)."""
        report = self.fleet.target_report
        if report is None or report[0] <= self.target_sent:
            return
        seq, t_fix, x, y = report
        self.target_sent = seq
        lat, lon = self.fleet.origin.to_geodetic(x, y)
        sigma2 = self.fleet.scenario.target.noise_m**2
        self.mav.follow_target_send(
            self.fleet.boot_ms(self.role, t_fix) & 0xFFFFFFFF,
            1,  # est_capabilities: position
            deg_to_e7(lat),
            deg_to_e7(lon),
            0.0,
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [sigma2, sigma2, 0.0],
            0,
        )
        self.stats["follow_target"] += 1

    # ---------------------------------------------------------------- input
    def _parser(self, addr: tuple[str, int]) -> Any:
        p = self.parsers.get(addr)
        if p is None:
            p = self.m.MAVLink(None)
            p.robust_parsing = True
            if self.key is not None:
                setup_signing(p, self.key, sign_outgoing=False)
            if len(self.parsers) >= MAX_PARSERS:
                del self.parsers[next(iter(self.parsers))]
            self.parsers[addr] = p
        return p

    def poll(self) -> int:
        """Handle the waiting datagrams, at most :data:`MAX_BATCH`; returns how many."""
        n = 0
        while n < MAX_BATCH:
            try:
                data, addr = self.sock.recvfrom(65536)
            except BlockingIOError:
                return n
            except OSError:
                return n
            n += 1
            if self.muted:
                self.stats["dropped_muted"] += 1
                continue
            try:
                msgs, partial = parse_datagram(self._parser(addr), data)
                if partial:
                    self.stats["partial_frame"] += 1
            except Exception as exc:  # a parser failure must never stop the vehicle
                self.stats["parse_errors"] += 1
                log.debug("%s: parse error from %s: %s", self.role, addr, exc)
                continue
            for msg in msgs:
                self._handle(msg, addr)
        return n

    def _handle(self, msg: Any, addr: tuple[str, int]) -> None:
        m, ap = self.m, self.vehicle
        kind = msg.get_type()
        if kind == "BAD_DATA":
            reason = str(getattr(msg, "reason", ""))
            self.stats["bad_signature" if "signature" in reason else "bad_data"] += 1
            return
        if self.key is not None and not getattr(msg, "_signed", False):
            self.stats["bad_signature"] += 1  # e.g. an unknown message id, decoded unchecked
            return
        self.stats["received"] += 1
        self.clients[addr] = time.monotonic()
        t = self.fleet.t
        src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
        target = getattr(msg, "target_system", getattr(msg, "target", 0))
        if target not in (0, ap.sysid):
            return
        if kind == "HEARTBEAT":
            if msg.type != m.MAV_TYPE_SURFACE_BOAT:
                ap.gcs_heartbeat(t)
        elif kind == "COMMAND_LONG":
            result = self._command_long(msg, t)
            self.flush_texts()  # the reason first, as ArduPilot's pre-arm messages
            self.mav.command_ack_send(
                msg.command, result, target_system=src_sys, target_component=src_comp
            )
        elif kind == "SET_MODE":
            ok, _ = ap.set_mode(t, int(msg.custom_mode))
            self.flush_texts()
            res = m.MAV_RESULT_ACCEPTED if ok else m.MAV_RESULT_FAILED
            self.mav.command_ack_send(m.MAVLINK_MSG_ID_SET_MODE, res, 0, 0, src_sys, src_comp)
        elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
            self._setpoint(msg, t)
        elif kind == "MANUAL_CONTROL":
            ap.manual_input(t, msg.z / 1000.0, msg.y / 1000.0)
        elif kind == "RC_CHANNELS_OVERRIDE":
            ch1, ch3 = msg.chan1_raw, msg.chan3_raw
            if ch1 == 0 and ch3 == 0:
                ap.release_manual()
            elif 800 <= ch1 <= 2200 and 800 <= ch3 <= 2200:
                ap.manual_input(t, (ch3 - 1500) / 500.0, (ch1 - 1500) / 500.0)
        else:
            self.stats[f"ignored_{kind}"] += 1

    def _setpoint(self, msg: Any, t: float) -> None:
        m, ap = self.m, self.vehicle
        mask = int(msg.type_mask)
        frames = (
            m.MAV_FRAME_GLOBAL_INT,
            m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            m.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
        )
        pos_ignored = mask & 0b111 == 0b111
        vel_used = mask & 0b111000 == 0
        if msg.coordinate_frame not in frames or not (pos_ignored and vel_used):
            self.stats["setpoint_unsupported"] += 1
            return
        yaw = None if mask & 1024 else float(msg.yaw)
        if ap.velocity_target(t, float(msg.vx), float(msg.vy), yaw):
            self.stats["setpoints"] += 1
        else:
            self.stats["setpoint_rejected"] += 1

    def _command_long(self, msg: Any, t: float) -> int:
        m, ap = self.m, self.vehicle
        cmd = msg.command
        if cmd == m.MAV_CMD_COMPONENT_ARM_DISARM:
            ok, _ = ap.arm(t, msg.param1 > 0.5, force=int(msg.param2) == 21196)
            return int(m.MAV_RESULT_ACCEPTED if ok else m.MAV_RESULT_FAILED)
        if cmd == m.MAV_CMD_DO_SET_MODE:
            if not int(msg.param1) & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return int(m.MAV_RESULT_UNSUPPORTED)
            ok, _ = ap.set_mode(t, int(msg.param2))
            return int(m.MAV_RESULT_ACCEPTED if ok else m.MAV_RESULT_FAILED)
        if cmd == m.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(msg.param1), float(msg.param2)
            if msg_id not in self.intervals:
                return int(m.MAV_RESULT_UNSUPPORTED)
            if msg_id == m.MAVLINK_MSG_ID_HEARTBEAT:
                return int(m.MAV_RESULT_DENIED)
            if interval_us == 0:
                self.intervals[msg_id] = 1.0 / _DEFAULT_HZ
            else:
                self.intervals[msg_id] = -1.0 if interval_us < 0 else interval_us * 1e-6
            self.next_due.pop(msg_id, None)
            return int(m.MAV_RESULT_ACCEPTED)
        if cmd == m.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(msg.param1)
            if msg_id not in self.intervals:
                return int(m.MAV_RESULT_UNSUPPORTED)
            self.send_message(msg_id)
            return int(m.MAV_RESULT_ACCEPTED)
        return int(m.MAV_RESULT_UNSUPPORTED)

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


class _Recorder:
    """Appends the fleet's new records to ``vehicles.jsonl`` (see the module docstring)."""

    def __init__(self, fleet: VehicleFleet, path: Path) -> None:
        self.fleet = fleet
        self.lines = LineLog(path)
        self.lines.write({"type": "start", "unix0": fleet.unix0})
        self._next: dict[str, int] = {}

    def _series(self) -> dict[str, list[Any]]:
        sim = self.fleet.sim
        out = {role: list_rows(sim.series(f"{role}.truth").rows) for role in self.fleet.vehicles}
        if self.fleet.rig is not None:
            out["rope"] = list_rows(sim.series("rope").rows)
            out["rope_nodes"] = list_rows(sim.series("rope.nodes").rows)
        return out

    def update(self) -> None:
        """Write what is new since the last call."""
        for name, rows in self._series().items():
            k = self._next.get(name, 0)
            for row in rows[k:]:
                self.lines.write({"type": name, "row": [float(v) for v in row]})
            self._next[name] = len(rows)
        events = self.fleet.events()
        k = self._next.get("events", 0)
        for ev in events[k:]:
            self.lines.write({"type": "event", **ev})
        self._next["events"] = len(events)

    def close(self) -> None:
        self.update()
        self.lines.close()


def list_rows(rows: Any) -> list[Any]:
    """A series' rows as a list (the recorded list itself, not a copy, when it is one)."""
    return rows if isinstance(rows, list) else list(rows)


def load_records(out: Path) -> tuple[dict[str, np.ndarray[Any, Any]], dict[str, Any]]:
    """The true states and events a (possibly killed) simulator left in ``out``.

    Reads ``vehicles.npz`` and ``vehicles.json`` when the simulator ended
    normally, else rebuilds them from ``vehicles.jsonl``.

    Returns:
        (arrays, info): ``arrays`` as in ``vehicles.npz`` (``"port"``,
        ``"starboard"``, and ``"rope"``, ``"rope_nodes"`` with a rope); ``info``
        with ``unix0`` and ``events`` (and, after a normal end, everything of
        ``vehicles.json``).

    Raises:
        ConfigError: nothing recorded in ``out``.
    """
    npz, js, jl = out / "vehicles.npz", out / "vehicles.json", out / "vehicles.jsonl"
    if npz.exists() and js.exists():
        with np.load(npz) as data:
            arrays = {k: np.asarray(data[k]) for k in data.files}
        done = json.loads(js.read_text())
        return arrays, done if isinstance(done, dict) else {}
    if not jl.exists():
        raise ConfigError("vehicle_sim", str(out), "recorded nothing (no vehicles.jsonl)")
    rows: dict[str, list[list[float]]] = {}
    info: dict[str, Any] = {"events": [], "incomplete": True}
    for rec in read_lines(jl):
        kind = rec.pop("type", None)
        if kind == "start":
            info["unix0"] = rec.get("unix0", 0.0)
        elif kind == "event":
            info["events"].append(rec)
        elif isinstance(kind, str) and "row" in rec:
            rows.setdefault(kind, []).append(rec["row"])
    arrays = {k: np.asarray(v, dtype=np.float64) for k, v in rows.items()}
    t_end = max((float(a[-1, 0]) for a in arrays.values() if a.size), default=0.0)
    info["t_end"] = t_end
    return arrays, info


class VehicleSimulator:
    """Fleet + one MAVLink endpoint per vehicle + the paced loop.

    Args:
        scenario: the scenario.
        speedup: simulation seconds per wall second.
        host: address to bind.
        ports: UDP port per vehicle (0: free port).
        signing_key: MAVLink 2 signing key, or None.
        seed: seed (as ``hqp-caging run --seed``).
        wait_for_clients: hold the clock until every vehicle has a client.
        faults: scheduled faults.
        autopilot: autopilot parameters.
        status: stream for the JSON status lines (None: silent).
        out: directory of ``vehicles.jsonl``, written as the simulation runs (None: none).
    """

    def __init__(
        self,
        scenario: Scenario,
        speedup: float = 1.0,
        host: str = "127.0.0.1",
        ports: dict[str, int] | None = None,
        signing_key: bytes | None = None,
        seed: int = 0,
        wait_for_clients: bool = False,
        faults: Sequence[Fault] = (),
        autopilot: AutopilotConfig | None = None,
        status: Any = None,
        out: Path | None = None,
    ) -> None:
        if not (math.isfinite(speedup) and speedup > 0.0):
            raise ConfigError("--speedup", speedup, "must be a finite number > 0")
        self.scenario = scenario
        self.speedup = speedup
        self.fleet = VehicleFleet(scenario, seed=seed, autopilot=autopilot)
        ports = ports or {}
        self.endpoints = {
            role: MavlinkEndpoint(role, ap, self.fleet, (host, ports.get(role, 0)), signing_key)
            for role, ap in self.fleet.vehicles.items()
        }
        self.wait_for_clients = wait_for_clients
        self.faults = list(faults)
        for f in self.faults:
            if f.role not in self.fleet.vehicles or f.kind not in ("gps_outage", "silence"):
                raise ConfigError("fault", f, "unknown vehicle or fault kind")
            if f.kind == "gps_outage":
                self.fleet.gps_outage(f.role, f.t0, f.t1)
        self.status = status
        self.recorder = _Recorder(self.fleet, out / "vehicles.jsonl") if out is not None else None
        self._stop = threading.Event()
        self.started = not wait_for_clients
        self.wall_run = 0.0
        self.t_start_wall = math.nan

    @property
    def addresses(self) -> dict[str, tuple[str, int]]:
        """(host, port) of each vehicle."""
        return {role: ep.address for role, ep in self.endpoints.items()}

    def _say(self, **data: Any) -> None:
        if self.status is not None:
            self.status.write(json.dumps(data) + "\n")
            self.status.flush()

    def stop(self) -> None:
        """Ask the loop to end."""
        self._stop.set()

    def _apply_faults(self, t: float) -> None:
        for f in self.faults:
            if f.kind == "silence":
                ep = self.endpoints[f.role]
                muted = f.t0 <= t < f.t1
                if muted != ep.muted:
                    ep.muted = muted
                    self._say(event="fault", kind="silence", vehicle=f.role, on=muted, t=t)

    def run(self, duration_s: float | None = None) -> None:
        """Run until :meth:`stop` (or ``duration_s`` of simulation time)."""
        fleet = self.fleet
        fds = [ep.fileno() for ep in self.endpoints.values()]
        self._say(
            event="ready",
            ports={role: addr[1] for role, addr in self.addresses.items()},
            host=next(iter(self.addresses.values()))[0],
            unix0=fleet.unix0,
            sysids={role: SYSIDS[role] for role in self.endpoints},
            speedup=self.speedup,
        )
        wall0 = time.monotonic()
        try:
            self._loop(fds, duration_s)
        finally:
            t0 = self.t_start_wall if math.isfinite(self.t_start_wall) else wall0
            self.wall_run = time.monotonic() - t0

    def _loop(self, fds: list[int], duration_s: float | None) -> None:
        fleet = self.fleet
        dt = fleet.dt
        wall0 = time.monotonic()
        t_anchor = fleet.t
        next_clock = 1.0
        last_hb = -math.inf
        while not self._stop.is_set():
            for ep in self.endpoints.values():
                ep.poll()
            now = time.monotonic()
            if not self.started:
                if now - last_hb >= 1.0:
                    for ep in self.endpoints.values():
                        ep.heartbeat()
                    last_hb = now
                if all(ep.clients for ep in self.endpoints.values()):
                    self.started = True
                    wall0, t_anchor = time.monotonic(), fleet.t
                    self.t_start_wall = wall0
                    self._say(event="started", t=fleet.t)
                select.select(fds, [], [], 0.02)
                continue
            if math.isnan(self.t_start_wall):
                self.t_start_wall = wall0
            allowed = t_anchor + self.speedup * (now - wall0)
            if allowed - fleet.t > 0.5:  # cannot keep up: slow down, do not jump
                wall0, t_anchor = now, fleet.t
                allowed = fleet.t + dt
            if fleet.t + dt <= allowed + 1e-9:
                fleet.step()
                t = fleet.t
                self._apply_faults(t)
                for ep in self.endpoints.values():
                    ep.emit_due(t)
                if t + 1e-9 >= next_clock:
                    self._say(event="clock", t=round(t, 3))
                    next_clock += 1.0
                    if self.recorder is not None:
                        self.recorder.update()
                if duration_s is not None and t >= duration_s:
                    break
                continue
            wait = (fleet.t + dt - allowed) / self.speedup
            select.select(fds, [], [], max(0.0, min(wait, 0.05)))

    def start_thread(self) -> threading.Thread:
        """Run the loop in a daemon thread (tests)."""
        th = threading.Thread(target=self.run, name="vehicle-sim", daemon=True)
        th.start()
        return th

    def close(self) -> None:
        """Close the sockets and the record."""
        for ep in self.endpoints.values():
            ep.close()
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None

    def outputs(self) -> dict[str, Any]:
        """Counters, events and clock figures (``vehicles.json``)."""
        t = self.fleet.t
        return {
            "unix0": self.fleet.unix0,
            "t_end": t,
            "speedup": self.speedup,
            "achieved_speedup": t / self.wall_run if self.wall_run > 0 else math.nan,
            "events": self.fleet.events(),
            "object": self.fleet.rig.record() if self.fleet.rig is not None else None,
            "endpoints": {
                role: {"address": list(ep.address), "stats": dict(ep.stats)}
                for role, ep in self.endpoints.items()
            },
        }

    def write_outputs(self, out: Path) -> list[Path]:
        """Write ``vehicles.npz`` (true states, rope record) and ``vehicles.json``, atomically."""
        out.mkdir(parents=True, exist_ok=True)
        npz = out / "vehicles.npz"
        arrays: dict[str, Any] = {role: self.fleet.truth(role) for role in self.fleet.vehicles}
        arrays.update(self.fleet.object_series())
        with atomic_file(npz, "wb") as fh:
            np.savez(fh, **arrays)
        js = write_json_atomic(out / "vehicles.json", self.outputs(), indent=2)
        return [npz, js]


def _fault(text: str, kind: str) -> Fault:
    parts = text.split(":")
    try:
        role = parts[0]
        t0 = float(parts[1])
        t1 = float(parts[2]) if len(parts) > 2 else math.inf
    except (IndexError, ValueError):
        raise ConfigError(f"--{kind.replace('_', '-')}", text, "expected ROLE:T0[:T1]") from None
    return Fault(kind, role, t0, t1)


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``python -m boats.vehicle_sim``."""
    p = argparse.ArgumentParser(
        prog="python -m boats.vehicle_sim",
        description="Both boats of a scenario as MAVLink 2 vehicles on UDP.",
    )
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML (default: Echo Park)")
    p.add_argument("--speedup", type=float, default=1.0, help="simulated s per wall s")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port-udp", type=int, default=0, help="port vehicle's UDP port (0: free)")
    p.add_argument("--starboard-udp", type=int, default=0, help="starboard vehicle's UDP port")
    p.add_argument("--signing-key", type=Path, default=None, help="MAVLink 2 signing key file")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--wait-clients", action="store_true", help="hold the clock until connected")
    p.add_argument("--duration", type=float, default=None, help="stop after this simulated time")
    p.add_argument("--gps-outage", action="append", default=[], metavar="ROLE:T0:T1")
    p.add_argument("--silence", action="append", default=[], metavar="ROLE:T0[:T1]")
    p.add_argument("--out", type=Path, default=None, help="write vehicles.npz/json here")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the vehicle simulator; returns the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
        key = load_key(args.signing_key, "--signing-key") if args.signing_key else None
        faults = [_fault(f, "gps_outage") for f in args.gps_outage]
        faults += [_fault(f, "silence") for f in args.silence]
        vsim = VehicleSimulator(
            scenario,
            speedup=args.speedup,
            host=args.host,
            ports={"port": args.port_udp, "starboard": args.starboard_udp},
            signing_key=key,
            seed=args.seed,
            wait_for_clients=args.wait_clients,
            faults=faults,
            status=sys.stdout,
            out=args.out,
        )
    except (HqpCagingError, OSError) as exc:
        print(f"vehicle_sim: error: {exc}", file=sys.stderr)
        return 2

    def on_signal(signum: int, frame: FrameType | None) -> None:
        vsim.stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        vsim.run(args.duration)
    finally:
        if args.out is not None:
            vsim.write_outputs(args.out)
        out = vsim.outputs()
        vsim.close()
        vsim._say(event="stopped", t=out["t_end"], achieved_speedup=out["achieved_speedup"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
