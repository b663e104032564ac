"""MAVLink driver (pymavlink): an ArduPilot Rover boat over UDP or serial.

URL (after ``mavlink:`` on the command line): any pymavlink device,
e.g. ``udpout:127.0.0.1:14550`` (send to the vehicle; it answers to our
address), ``udpin:0.0.0.0:14550`` (listen), ``tcp:127.0.0.1:5760`` or a
serial port ``/dev/ttyAMA0`` with an optional ``,BAUD`` (default
``driver.baud``).

:meth:`MavlinkDriver.open`:

1. sends this node's HEARTBEAT (``MAV_TYPE_ONBOARD_CONTROLLER``) until the
   autopilot's HEARTBEAT arrives (a UDP vehicle learns our address from it);
2. requests the telemetry with ``MAV_CMD_SET_MESSAGE_INTERVAL`` (rates in
   vehicle time): GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD, SYSTEM_TIME and
   GPS_RAW_INT (the fix type);
3. waits for SYSTEM_TIME with a valid Unix time (GPS time) and for position
   and attitude.

The vehicle clock is ``time_boot_ms`` of the latest message plus the offset
``time_unix_usec - time_boot_ms`` of the latest SYSTEM_TIME; between messages
it advances at the observed clock rate (vehicle seconds per wall second, i.e.
the simulator's speed-up, 1 on a real boat), so it keeps running when the
link is lost and the safety monitor can time the loss.

Commands:

* setpoint: ``SET_POSITION_TARGET_GLOBAL_INT`` with velocity (NED) and yaw
  (type mask 2503: position, acceleration and yaw rate ignored). Rover's
  GUIDED mode turns it into a heading (the yaw) and a speed (|v|). The yaw is
  the course of the velocity, or the current heading at zero speed, so that
  a stopped skid-steer boat does not pivot to north. The node resends the
  last setpoint at ``driver.setpoint_rate_hz`` (Rover stops a target older
  than 3 s).
* manual_control: ``MANUAL_CONTROL`` with y = steering and z = throttle in
  [-1000, 1000] (Rover maps them onto its steering and throttle channels).
* rc_override: ``RC_CHANNELS_OVERRIDE`` on channel 1 (steering) and 3
  (throttle), 1000-2000 us, others ignored (RCMAP defaults).

Target: ``FOLLOW_TARGET`` messages with a position (``est_capabilities``
bit 0) from the autopilot's system id or one of ``driver.target_systems`` (a
tracker, a ground station) are the floating object's fixes
(:meth:`MavlinkDriver.target`), stamped with the vehicle clock on receipt;
from any other system they are dropped and counted.

MAVLink 2 signing (required unless the driver is made with ``insecure=True``,
``--insecure-mavlink``): outgoing messages are signed and incoming ones must
carry a valid signature, checked before their timestamp is believed
(:mod:`boats.signing`); unsigned, MAVLink 1, badly signed and replayed
messages are dropped. Without signing the driver warns at start and every
minute.

Input is bounded: one call of the receive loop handles at most
:data:`MAX_BATCH` messages and :data:`MAX_BATCH_S` of work, so a flood cannot
stretch :meth:`MavlinkDriver.wait`. On UDP each datagram is parsed on its own
(:func:`parse_datagram`): a partial frame cannot swallow the next
datagram's. Rejections are counted by reason (:attr:`Health.rejected_by`)
and reported in one WARNING line with the counts at most once per second.
A ``udpout`` socket is connected to the vehicle's address: it is bound to
the local address that reaches it (not 0.0.0.0) and the kernel drops
datagrams from any other address.

Commands in the control loop do not wait: :meth:`MavlinkDriver.request_mode`
and :meth:`MavlinkDriver.request_arm` send ``COMMAND_LONG`` and return; the
acknowledgement is awaited while the loop runs (resent every second, three
times) and its outcome, or its absence, is a :class:`~boats.driver.CommandEvent`
(:meth:`MavlinkDriver.command_events`). :meth:`MavlinkDriver.set_mode` and
:meth:`MavlinkDriver.arm` wait (start-up and shutdown).

:meth:`MavlinkDriver.stop`: zero setpoint (or neutral sticks), then a HOLD
request; the override is released; it does not wait.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import math
import os
import select
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from boats.config import DriverConfig
from boats.driver import (
    GPS_FIX_3D,
    CommandEvent,
    CommandMode,
    Driver,
    Health,
    TargetReport,
    VehicleState,
    throttle_steering,
)
from boats.errors import DriverError
from boats.frames import (
    ROVER_MODE_NAMES,
    e7_to_deg,
    enu_to_ned_velocity,
    enu_yaw_to_ned,
    rover_mode_number,
)
from boats.rejects import RejectLog
from boats.signing import setup_signing
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.actuation import ActuatorCommand

__all__ = [
    "MAX_BATCH",
    "MAX_BATCH_S",
    "TYPE_MASK_VELOCITY_YAW",
    "MavlinkDriver",
    "VehicleClock",
    "parse_datagram",
]

log = logging.getLogger(__name__)

#: SET_POSITION_TARGET type mask: use vx, vy, vz and yaw (ignore x, y, z, accelerations, yaw rate).
TYPE_MASK_VELOCITY_YAW = 1 | 2 | 4 | 64 | 128 | 256 | 2048
_UINT16_MAX = 65535
#: Full rudder assumed by the steering mapping [rad] (QBoat-I: 30 deg).
RUDDER_MAX = math.radians(30.0)
#: Messages handled per receive call, at most.
MAX_BATCH = 256
#: Work per receive call, at most [s, wall].
MAX_BATCH_S = 0.005
#: MAVLink 1 header length [bytes] (the parser's initial expectation is this + 2).
_HEADER_LEN_V1 = 6
#: Interval of the warning that signing is off [s, wall].
INSECURE_WARNING_S = 60.0
#: COMMAND_LONG attempts, one per :data:`COMMAND_RETRY_S`, before the ack counts as missing.
COMMAND_ATTEMPTS = 3
COMMAND_RETRY_S = 1.0
#: Largest change of the vehicle's Unix-time offset (``time_unix_usec - time_boot_ms``)
#: one SYSTEM_TIME may make without a reboot [s]; GPS time moves it by milliseconds.
MAX_CLOCK_STEP_S = 1.0
#: SYSTEM_TIME messages that must agree on a stepped offset before it is taken.
CLOCK_STEP_CONFIRM = 3


@dataclass
class _Pending:
    """A COMMAND_LONG waiting for its COMMAND_ACK."""

    command: int
    name: str
    params: tuple[float, ...]
    blocking: bool
    attempts: int = 0
    next_send: float = -math.inf
    result: int | None = None
    outcome: str = ""
    detail: str = ""


class VehicleClock:
    """Vehicle clock from message timestamps (see the module docstring)."""

    def __init__(self) -> None:
        self.offset: float | None = None
        self._boot: float | None = None
        self._wall = 0.0
        self._now = -math.inf
        self.rate = 1.0
        self._samples: collections.deque[tuple[float, float]] = collections.deque()
        self._step: tuple[float, int] | None = None  # a stepped offset [s] and its count

    @property
    def ready(self) -> bool:
        """Unix time known and at least one timestamped message seen."""
        return self.offset is not None and self._boot is not None

    def on_boot_time(self, boot_s: float, wall: float) -> None:
        """A message stamped ``boot_s`` [s since boot] arrived at wall time ``wall``.

        A boot time more than 1 s behind the latest is a reboot: the clock starts
        afresh from it (the offset waits for the next SYSTEM_TIME).
        """
        if self._boot is not None and boot_s < self._boot - 1.0:  # the vehicle rebooted
            log.warning("vehicle clock went back from %.3f to %.3f s: reboot?", self._boot, boot_s)
            self._samples.clear()
            self.offset = None
            self._now = -math.inf
            self._boot = None  # the new boot's times are taken, not dropped as reordered
            self._step = None
        if self._boot is not None and boot_s < self._boot:
            return  # reordered message
        self._boot, self._wall = boot_s, wall
        s = self._samples
        s.append((wall, boot_s))
        while len(s) > 2 and wall - s[0][0] > 5.0:
            s.popleft()
        w0, b0 = s[0]
        if wall - w0 > 0.5 and boot_s > b0:
            self.rate = min(max((boot_s - b0) / (wall - w0), 0.01), 1000.0)

    def on_system_time(self, unix_s: float, boot_s: float, wall: float) -> bool:
        """A SYSTEM_TIME (Unix time ``unix_s`` at ``boot_s``) arrived at ``wall``.

        The first Unix time after start or a reboot sets the offset; later ones
        may move it by at most :data:`MAX_CLOCK_STEP_S`. A larger step (a
        glitch, a forged or corrupted time: the clock never runs back, so one
        time far ahead would hold it there) is taken only when
        :data:`CLOCK_STEP_CONFIRM` messages in a row agree on it.

        Returns:
            False when the message's time was not taken (a step not yet confirmed).
        """
        self.on_boot_time(boot_s, wall)  # a reboot first: it forgets the offset
        if not unix_s > 0.0:  # no GPS time yet
            return True
        offset = unix_s - boot_s
        if self.offset is None or abs(offset - self.offset) <= MAX_CLOCK_STEP_S:
            self.offset, self._step = offset, None
            return True
        step = self._step
        same = step is not None and abs(offset - step[0]) <= MAX_CLOCK_STEP_S
        agreed = step[1] + 1 if step is not None and same else 1
        if agreed < CLOCK_STEP_CONFIRM:
            self._step = (offset, agreed)
            return False
        log.warning(
            "vehicle Unix time stepped by %+.3f s (%d SYSTEM_TIME messages agree)",
            offset - self.offset,
            agreed,
        )
        self.offset, self._step = offset, None
        return True

    def to_unix(self, boot_s: float) -> float:
        """Vehicle Unix time of a boot-time stamp [s]."""
        return (self.offset or 0.0) + boot_s

    def boot_now(self, wall: float) -> float:
        """Extrapolated time since boot [s]."""
        if self._boot is None:
            return 0.0
        return self._boot + (wall - self._wall) * self.rate

    def now(self, wall: float) -> float:
        """Extrapolated, monotone vehicle Unix time at wall time ``wall`` [s]."""
        if self.offset is None or self._boot is None:
            return math.nan
        self._now = max(self._now, self.offset + self.boot_now(wall))
        return self._now

    def age(self, wall: float) -> float:
        """Vehicle time since the last timestamped message [s]."""
        if self._boot is None:
            return math.inf
        return (wall - self._wall) * self.rate


def parse_datagram(mav: Any, data: bytes) -> tuple[list[Any], bool]:
    """Parse one UDP datagram on its own with the pymavlink parser ``mav``.

    Whatever a previous datagram left in the parser (a frame that never
    completed) is dropped first, so no frame continues across datagrams.

    Returns:
        (messages, partial): ``partial`` is True when the previous datagram
        had left an incomplete frame.
    """
    partial = mav.buf_len() > 0
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = _HEADER_LEN_V1 + 2
    mav.have_prefix_error = False
    if not data:
        return [], partial
    return list(mav.parse_buffer(data) or []), partial


def _fields_usable(kind: str, msg: Any) -> bool:
    """Whether the telemetry fields the driver keeps are in their ranges.

    GLOBAL_POSITION_INT: latitude within +-90 deg, longitude within +-180 deg
    (an int32 of 1e-7 deg reaches +-214 deg); ATTITUDE: a finite yaw within
    +-2 pi rad and a finite yaw rate; VFR_HUD: a finite, non-negative ground
    speed. Other messages: True.
    """
    if kind == "GLOBAL_POSITION_INT":
        return bool(abs(msg.lat) <= 900_000_000 and abs(msg.lon) <= 1_800_000_000)
    if kind == "ATTITUDE":
        return bool(abs(msg.yaw) <= 2.0 * math.pi and math.isfinite(msg.yawspeed))
    if kind == "VFR_HUD":
        return bool(0.0 <= msg.groundspeed < math.inf)
    return True


def _split_url(url: str, baud: int) -> tuple[str, int]:
    if not url:
        raise ConfigError(
            "--driver", url, "expected mavlink:DEVICE, e.g. mavlink:udpout:127.0.0.1:14550"
        )
    if url.startswith(("udp", "tcp")):
        return url, baud
    device, _, rate = url.partition(",")
    if rate and not rate.isdigit():
        raise ConfigError("--driver", url, "serial baud rate must be an integer")
    return device, int(rate) if rate else baud


class MavlinkDriver(Driver):
    """ArduPilot Rover over MAVLink 2 (see the module docstring).

    Args:
        url: pymavlink device (without the ``mavlink:`` prefix).
        config: connection settings, stream rates, ids.
        signing_key: 32-byte MAVLink 2 signing key, or None (needs ``insecure``).
        insecure: allow running without signing (warned at start and every minute).
        max_batch: messages handled per receive call, at most.
        max_batch_s: work per receive call, at most [s, wall].

    Raises:
        ConfigError: no signing key and not ``insecure``.
    """

    def __init__(
        self,
        url: str,
        config: DriverConfig | None = None,
        signing_key: bytes | None = None,
        insecure: bool = False,
        max_batch: int = MAX_BATCH,
        max_batch_s: float = MAX_BATCH_S,
    ) -> None:
        self.config = config or DriverConfig()
        self.device, self.baud = _split_url(url, self.config.baud)
        self.name = f"mavlink:{url}"
        self.command_mode = self.config.command_mode
        if signing_key is None and not insecure:
            raise ConfigError(
                "--signing-key",
                None,
                "MAVLink signing is required: give the autopilot's signing key file, "
                "or --insecure-mavlink to run unsigned",
            )
        self.signing_key = signing_key
        self.insecure = signing_key is None
        self.max_batch = max_batch
        self.max_batch_s = max_batch_s
        self._udp = self.device.startswith("udp")
        self._next_insecure_warning = -math.inf
        self.conn: Any = None
        self.mavlink: Any = None
        self.clock = VehicleClock()
        self.target_system = self.config.target_system
        self.target_component = 1
        self._connected = False
        self._wall_rx = -math.inf
        self._st: dict[str, Any] = {
            "lat": math.nan,
            "lon": math.nan,
            "v_north": math.nan,
            "v_east": math.nan,
            "yaw_ned": math.nan,
            "yaw_rate_ned": 0.0,
            "gps_fix": 0,
            "gps_fix_time_s": -math.inf,
            "groundspeed": math.nan,
            "throttle_pct": math.nan,
            "armed": False,
            "mode": "UNKNOWN",
        }
        self._pending: dict[int, _Pending] = {}
        self._events: list[CommandEvent] = []
        self._target: TargetReport | None = None
        self.notes: collections.deque[str] = collections.deque(maxlen=20)
        self.messages = 0
        self.rejects = RejectLog("autopilot link", log)
        self.counts: collections.Counter[str] = collections.Counter()
        #: Messages from other systems, ignored (not the autopilot, not an allowed target source).
        self.ignored: collections.Counter[str] = collections.Counter()
        self.refused_commands = 0
        self._next_hb_boot = -math.inf
        self._last_hb_wall = -math.inf
        self._t_open = -math.inf
        self._boot_pos = -math.inf
        self._boot_att = -math.inf

    @property
    def rejected(self) -> int:
        """Messages rejected so far (all reasons)."""
        return self.rejects.total

    # ------------------------------------------------------------ connection
    def open(self, timeout_s: float, cancel: Callable[[], bool] | None = None) -> None:
        """Connect, wait for the heartbeat, request streams, wait for the clock and telemetry.

        Raises:
            DriverError: nothing heard within ``timeout_s`` [s, wall], or ``cancel()`` became true.
        """

        def cancelled() -> None:
            if cancel is not None and cancel():
                raise DriverError("connect", "cancelled")

        os.environ["MAVLINK20"] = "1"  # pymavlink picks the MAVLink 2 dialect (signing) from this
        from pymavlink import mavutil

        c = self.config
        try:
            self.conn = mavutil.mavlink_connection(
                self.device,
                baud=self.baud,
                source_system=c.source_system,
                source_component=c.source_component,
                dialect="ardupilotmega",
                autoreconnect=True,
            )
        except (OSError, ValueError) as exc:
            raise DriverError("connect", f"cannot open {self.device}: {exc}") from None
        self.mavlink = mavutil.mavlink
        self._connect_udpout()
        if self.signing_key is not None:
            setup_signing(self.conn.mav, self.signing_key, sign_outgoing=True)
        self._warn_insecure()
        deadline = time.monotonic() + timeout_s
        while not self._connected:
            cancelled()
            self._heartbeat(force=True)
            self._pump(0.2)
            if time.monotonic() > deadline:
                raise DriverError("connect", f"no heartbeat from {self.device} in {timeout_s:g} s")
        self._request_streams(deadline, cancel)
        while not (self.clock.ready and math.isfinite(self._st["lat"])):
            cancelled()
            self._heartbeat()
            self._pump(0.1)
            if time.monotonic() > deadline:
                raise DriverError(
                    "connect", "no SYSTEM_TIME (GPS time) or position telemetry from the vehicle"
                )
        self._t_open = self.now()
        log.info("connected to system %d on %s", self.target_system, self.device)

    def _connect_udpout(self) -> None:
        """``udpout``: connect the socket to the vehicle (local address chosen by the route)."""
        if not self.device.startswith("udpout:"):
            return
        sock = getattr(self.conn, "port", None)
        dest = getattr(self.conn, "destination_addr", None)
        if not isinstance(sock, socket.socket) or dest is None:
            return
        try:
            host = socket.gethostbyname(str(dest[0]))
            sock.connect((host, int(dest[1])))
        except OSError as exc:
            raise DriverError("connect", f"cannot reach {self.device}: {exc}") from None
        self.conn.destination_addr = (host, int(dest[1]))
        log.info("MAVLink socket %s -> %s:%d", sock.getsockname(), host, int(dest[1]))

    def _warn_insecure(self, wall: float | None = None) -> None:
        """Without signing: a WARNING at start and every :data:`INSECURE_WARNING_S` [s, wall]."""
        if not self.insecure:
            return
        wall = time.monotonic() if wall is None else wall
        if wall >= self._next_insecure_warning:
            log.warning(
                "MAVLink signing is OFF (--insecure-mavlink): anyone on %s can command "
                "this boat and feed it telemetry",
                self.device,
            )
            self._next_insecure_warning = wall + INSECURE_WARNING_S

    def _request_streams(self, deadline: float, cancel: Callable[[], bool] | None = None) -> None:
        m = self.mavlink
        for name, hz in self.config.stream_rates_hz.items():
            msg_id = getattr(m, f"MAVLINK_MSG_ID_{name}", None)
            if msg_id is None:
                raise ConfigError("driver.stream_rates_hz", name, "unknown MAVLink message")
            interval_us = int(1e6 / hz) if hz > 0 else -1
            if cancel is not None and cancel():
                raise DriverError("connect", "cancelled")
            try:
                self._command(
                    m.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us, 0, 0, 0, 0, 0), deadline
                )
            except DriverError as exc:  # an old autopilot: streams may still be on by default
                log.warning("stream %s not confirmed: %s", name, exc)

    def close(self) -> None:
        """Close the connection."""
        if self.conn is not None:
            with contextlib.suppress(OSError):
                self.conn.close()
            self.conn = None

    # ----------------------------------------------------------------- clock
    def now(self) -> float:
        """Vehicle Unix time [s] (extrapolated between messages)."""
        return self.clock.now(time.monotonic())

    def wait(self, until: float, max_wall_s: float, also: Sequence[int] = ()) -> float:
        """Read messages until the vehicle clock reaches ``until`` [s, Unix].

        Returns early when a descriptor of ``also`` is readable or after ``max_wall_s``.
        """
        deadline = time.monotonic() + max_wall_s
        while True:
            self._heartbeat()
            self._warn_insecure()
            self._pump(0.0)
            wall = time.monotonic()
            now = self.clock.now(wall)
            if not now < until or wall >= deadline:
                return now
            remaining = (until - now) / max(self.clock.rate, 1e-3)
            timeout = max(0.0, min(deadline - wall, remaining))
            fds = [*also]
            fd = self._fd()
            if fd is not None:
                fds.append(fd)
            if not fds:
                time.sleep(timeout)
                continue
            ready, _, _ = select.select(fds, [], [], timeout)
            if any(r in also for r in ready):
                self._pump(0.0)
                return self.clock.now(time.monotonic())

    def _fd(self) -> int | None:
        fd = getattr(self.conn, "fd", None)
        return fd if isinstance(fd, int) and fd >= 0 else None

    # -------------------------------------------------------------- messages
    def _pump(self, timeout: float) -> int:
        """Handle the waiting messages (after waiting up to ``timeout`` [s] for one).

        At most :attr:`max_batch` messages (or datagrams) and :attr:`max_batch_s`
        of work; the rest stay queued for the next call. Then the pending
        commands are served.
        """
        if self.conn is None:
            return 0
        fd = self._fd()
        if timeout > 0.0 and fd is not None:
            select.select([fd], [], [], timeout)
        n = 0
        t_end = time.perf_counter() + self.max_batch_s
        while n < self.max_batch:
            try:
                msgs = self._next_messages()
            except (OSError, ValueError) as exc:
                log.warning("MAVLink receive failed: %s", exc)
                break
            except Exception as exc:  # a parser failure must never stop the node
                self.rejects.count("parser_error")
                log.debug("MAVLink parser error: %r", exc)
                n += 1
                continue
            if msgs is None:
                break
            n += max(1, len(msgs))
            for msg in msgs:
                self.receive(msg)
            if time.perf_counter() > t_end:
                break
        self._serve_commands()
        self.rejects.report()
        return n

    def _next_messages(self) -> list[Any] | None:
        """The messages of the next datagram (UDP) or the next message (a stream); None: none.

        On UDP every datagram is parsed on its own: a frame never continues into
        the next datagram, so a truncated or forged partial frame cannot swallow
        the genuine messages that follow it (a stream parser would wait for the
        bytes it announced and take them from the next datagrams).
        """
        conn = self.conn
        if not self._udp:
            msg = conn.recv_msg()
            return None if msg is None else [msg]
        data = conn.recv()  # one datagram; "" (a str) when none is waiting
        if isinstance(data, str):
            return None
        msgs, partial = parse_datagram(conn.mav, data)
        if partial:
            self.rejects.count("partial_frame")
        if not data:
            self.rejects.count("empty")
        return msgs

    def receive(self, msg: Any) -> None:
        """Handle one parsed message (the receive path; never raises on bad input)."""
        try:
            self._handle(msg)
        except (AttributeError, TypeError, ValueError, OverflowError, KeyError) as exc:
            self.rejects.count("bad_fields")
            log.debug("MAVLink message not usable: %r", exc)

    def _reject_bad_data(self, msg: Any) -> None:
        reason = str(getattr(msg, "reason", ""))
        data = bytes(getattr(msg, "data", b"") or b"")
        if "signature" in reason:
            if data[:1] == b"\xfe":
                kind = "mavlink1"
            elif len(data) > 2 and not data[2] & 0x01:
                kind = "unsigned"
            else:
                kind = "bad_signature"
        elif "CRC" in reason:
            kind = "bad_crc"
        elif "prefix" in reason:
            kind = "bad_prefix"
        else:
            kind = "malformed"
        self.rejects.count(kind)

    def _from_autopilot(self, msg: Any) -> bool:
        return bool(
            msg.get_srcSystem() == self.target_system
            and msg.get_srcComponent() == self.target_component
        )

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self._reject_bad_data(msg)
            return
        if self.signing_key is not None and not getattr(msg, "_signed", False):
            # e.g. an unknown message id: pymavlink decodes those before any signature check
            self.rejects.count("unsigned")
            return
        m = self.mavlink
        if (
            kind == "HEARTBEAT"
            and not self._connected
            and self.conn.probably_vehicle_heartbeat(msg)
            and self.target_system in (0, msg.get_srcSystem())
        ):
            self.target_system = msg.get_srcSystem()
            self.target_component = msg.get_srcComponent()
            self._connected = True
        if not self._connected:
            return
        if kind == "FOLLOW_TARGET":
            src = msg.get_srcSystem()
            if src == self.target_system or src in self.config.target_systems:
                self._on_target(msg)
            else:
                self.rejects.count("follow_target_refused")
            return
        if not self._from_autopilot(msg):
            self.ignored[kind] += 1
            return
        if not _fields_usable(kind, msg):
            self.rejects.count("out_of_range")
            return
        wall = time.monotonic()
        self._wall_rx = wall
        self.messages += 1
        self.counts[kind] += 1
        st = self._st
        clock = self.clock
        if kind == "SYSTEM_TIME":
            if not clock.on_system_time(msg.time_unix_usec * 1e-6, msg.time_boot_ms * 1e-3, wall):
                self.rejects.count("clock_step")
        elif hasattr(msg, "time_boot_ms"):
            clock.on_boot_time(msg.time_boot_ms * 1e-3, wall)
        if kind == "HEARTBEAT":
            st["armed"] = bool(msg.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED)
            st["mode"] = ROVER_MODE_NAMES.get(msg.custom_mode, f"MODE{msg.custom_mode}")
        elif kind == "GLOBAL_POSITION_INT":
            st["lat"], st["lon"] = e7_to_deg(msg.lat), e7_to_deg(msg.lon)
            st["v_north"], st["v_east"] = msg.vx * 0.01, msg.vy * 0.01
            self._boot_pos = msg.time_boot_ms * 1e-3
        elif kind == "ATTITUDE":
            st["yaw_ned"] = msg.yaw
            st["yaw_rate_ned"] = msg.yawspeed
            self._boot_att = msg.time_boot_ms * 1e-3
        elif kind == "GPS_RAW_INT":
            st["gps_fix"] = msg.fix_type
            if msg.fix_type >= GPS_FIX_3D:
                st["gps_fix_time_s"] = clock.now(wall)
        elif kind == "VFR_HUD":
            st["groundspeed"] = msg.groundspeed
            st["throttle_pct"] = float(msg.throttle)
        elif kind == "COMMAND_ACK":
            self._on_ack(int(msg.command), int(msg.result))
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            # one printable line: a newline or an escape sequence must not forge log lines
            text = "".join(c if c.isprintable() else "?" for c in text.rstrip("\x00"))
            self.notes.append(text)
            log.info("autopilot: %s", text)

    def _on_target(self, msg: Any) -> None:
        """FOLLOW_TARGET: keep the position if it carries one (``est_capabilities`` bit 0)."""
        lat, lon = e7_to_deg(msg.lat), e7_to_deg(msg.lon)
        if not (msg.est_capabilities & 1 and -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            self.counts["FOLLOW_TARGET_ignored"] += 1
            return
        self.counts["FOLLOW_TARGET"] += 1
        seq = self._target.seq + 1 if self._target is not None else 1
        self._target = TargetReport(seq, self.clock.now(time.monotonic()), lat, lon)

    def target(self) -> TargetReport | None:
        """Latest FOLLOW_TARGET position report."""
        return self._target

    def _heartbeat(self, force: bool = False) -> None:
        """Our heartbeat: 1 Hz in vehicle time and at least 1 Hz in wall time."""
        if self.conn is None:
            return
        wall = time.monotonic()
        boot = self.clock.boot_now(wall)
        if force or boot >= self._next_hb_boot or wall - self._last_hb_wall >= 1.0:
            m = self.mavlink
            self.conn.mav.heartbeat_send(
                m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE
            )
            self._next_hb_boot = boot + 1.0
            self._last_hb_wall = wall

    # -------------------------------------------------------- commands (acks)
    def _command_name(self, command: int) -> str:
        cmds = self.mavlink.enums["MAV_CMD"]
        return str(cmds[command].name) if command in cmds else str(command)

    def _send_command(
        self, command: int, params: Sequence[float], name: str = "", blocking: bool = False
    ) -> _Pending:
        """Send COMMAND_LONG now and track its acknowledgement (replaces a pending one)."""
        p = _Pending(command, name or self._command_name(command), tuple(params), blocking)
        self._pending[command] = p
        self._transmit(p)
        return p

    def _transmit(self, p: _Pending) -> None:
        if self.conn is not None:
            with contextlib.suppress(OSError):
                self.conn.mav.command_long_send(
                    self.target_system, self.target_component, p.command, p.attempts, *p.params
                )
        p.attempts += 1
        p.next_send = time.monotonic() + COMMAND_RETRY_S

    def _on_ack(self, command: int, result: int) -> None:
        p = self._pending.get(command)
        if p is None:
            return
        m = self.mavlink
        if result == m.MAV_RESULT_IN_PROGRESS:
            p.next_send = time.monotonic() + COMMAND_RETRY_S  # keep waiting, do not resend
            return
        p.result = result
        if result == m.MAV_RESULT_ACCEPTED:
            self._finish(p, "accepted")
        else:
            text = m.enums["MAV_RESULT"][result].name if result in m.enums["MAV_RESULT"] else result
            note = f" ({self.notes[-1]})" if self.notes else ""
            self._finish(p, "refused", f"{text}{note}")

    def _finish(self, p: _Pending, outcome: str, detail: str = "") -> None:
        p.outcome, p.detail = outcome, detail
        self._pending.pop(p.command, None)
        if not p.blocking:
            self._events.append(CommandEvent(p.name, outcome, detail))
            if outcome != "accepted":
                log.warning("autopilot command %s: %s %s", p.name, outcome, detail)

    def _serve_commands(self) -> None:
        """Resend commands without an ack; after the last attempt the ack is missing."""
        if not self._pending:
            return
        wall = time.monotonic()
        for p in list(self._pending.values()):
            if wall < p.next_send:
                continue
            if p.attempts < COMMAND_ATTEMPTS:
                self._transmit(p)
            else:
                self._finish(p, "no_ack", f"no COMMAND_ACK after {p.attempts} attempts")

    def command_events(self) -> list[CommandEvent]:
        """Outcomes of the commands sent without waiting since the last call."""
        out, self._events = self._events, []
        return out

    def pending_commands(self) -> int:
        """Commands sent without waiting whose acknowledgement has not come yet."""
        return sum(1 for p in self._pending.values() if not p.blocking)

    def _command(
        self, command: int, params: Sequence[float], deadline: float | None = None
    ) -> None:
        """COMMAND_LONG, waiting (with retries) for its COMMAND_ACK.

        Raises:
            DriverError: refused (with the result) or no ACK.
        """
        name = self._command_name(command)
        if self.conn is None or not self._connected:
            raise DriverError(name, "not connected")
        p = self._send_command(command, params, name, blocking=True)
        while not p.outcome:
            self._heartbeat()
            self._pump(0.05)
            self._serve_commands()
            if deadline is not None and time.monotonic() > deadline and not p.outcome:
                self._finish(p, "no_ack", "deadline")
        if p.outcome == "refused":
            raise DriverError(name, f"refused: {p.detail}")
        if p.outcome != "accepted":
            raise DriverError(name, "no COMMAND_ACK")

    def _confirm(self, what: str, ok: Any, timeout_s: float) -> None:
        t_end = time.monotonic() + timeout_s
        while not ok():
            self._heartbeat()
            self._pump(0.05)
            if time.monotonic() > t_end:
                raise DriverError(what, "not confirmed by the vehicle's heartbeat")

    def _mode_params(self, mode: str) -> tuple[float, ...]:
        number = rover_mode_number(mode)
        return (self.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number, 0, 0, 0, 0, 0)

    def set_mode(self, mode: str, timeout_s: float = 5.0) -> None:
        """DO_SET_MODE (custom mode), waiting for the ack and the HEARTBEAT that confirms it.

        Raises:
            DriverError: refused or not confirmed.
        """
        params = self._mode_params(mode)
        self._command(self.mavlink.MAV_CMD_DO_SET_MODE, params, time.monotonic() + timeout_s)
        self._confirm(f"set_mode({mode})", lambda: self._st["mode"] == mode.upper(), timeout_s)

    def arm(self, arm: bool = True, timeout_s: float = 5.0) -> None:
        """COMPONENT_ARM_DISARM, waiting for the ack and the HEARTBEAT that confirms it.

        Raises:
            DriverError: refused (e.g. pre-arm check failed) or not confirmed.
        """
        m = self.mavlink
        params = (1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)
        self._command(m.MAV_CMD_COMPONENT_ARM_DISARM, params, time.monotonic() + timeout_s)
        self._confirm("arm" if arm else "disarm", lambda: self._st["armed"] == arm, timeout_s)

    def request_mode(self, mode: str) -> None:
        """DO_SET_MODE without waiting (outcome in :meth:`command_events`)."""
        if self.conn is None or not self._connected:
            return
        params = self._mode_params(mode)
        self._send_command(self.mavlink.MAV_CMD_DO_SET_MODE, params, f"set_mode({mode.upper()})")

    def request_arm(self, arm: bool) -> None:
        """COMPONENT_ARM_DISARM without waiting (outcome in :meth:`command_events`)."""
        if self.conn is None or not self._connected:
            return
        m = self.mavlink
        params = (1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)
        name = "arm" if arm else "disarm"
        self._send_command(m.MAV_CMD_COMPONENT_ARM_DISARM, params, name)

    # -------------------------------------------------------------- commands
    def _boot_ms(self) -> int:
        return int(self.clock.boot_now(time.monotonic()) * 1000.0) & 0xFFFFFFFF

    def send_velocity(self, vx: float, vy: float, heading: float) -> None:
        """SET_POSITION_TARGET_GLOBAL_INT, velocity + yaw (see the module docstring).

        Non-finite values are never sent (counted in :attr:`refused_commands`).
        """
        if self.conn is None:
            return
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(heading)):
            self.refused_commands += 1
            log.error("non-finite setpoint (%r, %r, %r) not sent", vx, vy, heading)
            return
        v_north, v_east = enu_to_ned_velocity(vx, vy)
        yaw = math.atan2(v_east, v_north) if math.hypot(vx, vy) > 0.001 else enu_yaw_to_ned(heading)
        m = self.mavlink
        self.conn.mav.set_position_target_global_int_send(
            self._boot_ms(),
            self.target_system,
            self.target_component,
            m.MAV_FRAME_GLOBAL_INT,
            TYPE_MASK_VELOCITY_YAW,
            0,
            0,
            0.0,
            v_north,
            v_east,
            0.0,
            0.0,
            0.0,
            0.0,
            yaw,
            0.0,
        )

    def send_actuators(self, cmd: ActuatorCommand) -> None:
        """MANUAL_CONTROL or RC_CHANNELS_OVERRIDE with throttle and steering."""
        if self.conn is None:
            return
        thr, steer = throttle_steering(cmd, RUDDER_MAX)
        if not (math.isfinite(thr) and math.isfinite(steer)):
            self.refused_commands += 1
            log.error("non-finite actuator command %s not sent", cmd)
            return
        self._send_sticks(thr, steer)

    def _send_sticks(self, thr: float, steer: float) -> None:
        if self.command_mode is CommandMode.RC_OVERRIDE:
            ch1 = round(1500 + 500 * steer)
            ch3 = round(1500 + 500 * thr)
            ign = _UINT16_MAX
            self.conn.mav.rc_channels_override_send(
                self.target_system, self.target_component, ch1, ign, ch3, ign, ign, ign, ign, ign
            )
        else:
            self.conn.mav.manual_control_send(
                self.target_system, 0, round(1000 * steer), round(1000 * thr), 0, 0
            )

    def stop(self) -> None:
        """Zero command, a HOLD request, release the override; never waits, never raises."""
        if self.conn is None or not self._connected:
            return
        try:
            if self.command_mode is CommandMode.SETPOINT:
                yaw = self._st["yaw_ned"]
                psi = math.pi / 2.0 - yaw if math.isfinite(yaw) else 0.0
                self.send_velocity(0.0, 0.0, psi)
            else:
                self._send_sticks(0.0, 0.0)
            self.request_mode("HOLD")
        except (DriverError, OSError) as exc:
            log.error("stop: %s", exc)
        finally:
            if self.command_mode is CommandMode.RC_OVERRIDE:
                with contextlib.suppress(OSError):
                    self.conn.mav.rc_channels_override_send(
                        self.target_system, self.target_component, 0, 0, 0, 0, 0, 0, 0, 0
                    )

    # --------------------------------------------------------------- reading
    def state(self) -> VehicleState:
        """Latest telemetry."""
        c = self.clock
        return VehicleState(
            time_s=self.now() if c.ready else math.nan,
            position_time_s=c.to_unix(self._boot_pos) if c.ready else -math.inf,
            attitude_time_s=c.to_unix(self._boot_att) if c.ready else -math.inf,
            **self._st,
        )

    def health(self) -> Health:
        """Connection health."""
        wall = time.monotonic()
        now = self.clock.now(wall)
        st = self._st
        since = max(st["gps_fix_time_s"], self._t_open)  # the age of the last 3D fix sample
        lost = max(now - since, 0.0)
        rate = self.clock.rate
        age = (wall - self._wall_rx) * rate if self._connected else math.inf
        return Health(
            connected=self._connected,
            link_age_s=age,
            clock_rate=rate,
            gps_lost_s=lost if math.isfinite(lost) else 0.0,
            messages=self.messages,
            rejected=self.rejected,
            notes=tuple(list(self.notes)[-3:]),
            rejected_by=dict(self.rejects.totals),
        )
