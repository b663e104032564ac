"""Boat-to-boat link over UDP: a versioned, authenticated binary state message.

Each node sends its state to its peer at ``link.rate_hz`` (and at once when
its supervisor changes phase). One datagram carries one message, version 2,
60 bytes, big-endian (network order):

======  ====  =========  ==================================================
offset  size  type       field
======  ====  =========  ==================================================
0       2     bytes      magic ``b"HC"``
2       1     uint8      version = 2
3       1     uint8      kind = 1 (vessel state)
4       1     uint8      sender: 0 = port, 1 = starboard
5       1     uint8      supervisor phase (:class:`hqp_caging.mission.supervisor.Phase` value)
6       1     uint8      flags: bit 0 ready, bit 1 safety stop (boat stopped, do not follow),
                         bits 2-7 capture attempt mod 64 (version 2)
7       1     uint8      stop code (:data:`STOP_CODES`), 0 when no stop
8       4     uint32     session: random, drawn when the node starts
12      4     uint32     sequence number, +1 per datagram within a session
16      8     float64    timestamp: sender's vehicle clock, Unix time [s] (GPS time)
24      4     int32      latitude [1e-7 deg]
28      4     int32      longitude [1e-7 deg]
32      4     float32    velocity north [m/s]
36      4     float32    velocity east [m/s]
40      4     float32    heading [deg, clockwise from north]
44      16    bytes      tag: HMAC-SHA256(link key, bytes 0..43), first 16 bytes
======  ====  =========  ==================================================

Positions, velocities and headings are in the MAVLink conventions (geodetic,
NED, compass), so the two boats need not share a local origin; the receiver
converts to its local ENU frame with its own :class:`~hqp_caging.interfaces.geodesy.GeoOrigin`.
The link key is derived from the shared key file (:func:`boats.keys.link_key`).

A receiver (:class:`LinkReceiver`) checks, in this order, and drops and counts
a datagram that fails a check, without raising:

1. length: shorter than 60 bytes -> ``truncated``, longer -> ``oversized``;
2. magic, version and kind -> ``malformed``;
3. the tag (constant-time compare) -> ``forged``;
4. the fields: known phase and sender, finite numbers, latitude/longitude in
   range, a compass heading in [0, 360] deg -> ``malformed``; a packet from
   its own role (a reflection) -> ``wrong_sender``;
5. freshness against the receiver's clock: older than ``max_age_s`` ->
   ``stale``, more than ``max_future_s`` ahead -> ``future``;
6. replay: within a session the sequence number must increase, else
   ``replayed`` (a duplicate and a late, reordered datagram are both counted
   here); a new session is accepted only with a timestamp later than the last
   accepted one, so a restarted peer is heard again while a replay of an
   older session is not;
7. plausibility (with :class:`PeerLimits`, not for safety-stop datagrams): a
   speed above ``max_speed_mps`` -> ``too_fast``; a position further than
   ``area_radius_m`` from the local origin (the mission area) ->
   ``out_of_area``; a position further from the last accepted one of the same
   session than the peer could have gone (``max_speed_mps`` x the time
   between the two stamps + ``max_jump_m``) -> ``jumped``. An authentic
   message may still carry nonsense (a fault on the sender); these keep it
   from dragging the formation.

Rejections are counted by reason (:attr:`LinkStats.rejected`) and reported
in one WARNING line with the counts at most once per second
(:class:`~boats.rejects.RejectLog`). :meth:`PeerLink.receive` handles at most
``max_batch`` datagrams and ``max_batch_s`` of work per call and leaves the
rest for the next call, so no input rate can stretch a control period.

Datagrams with the safety-stop flag are authentic but are not handed to the
supervisor (counted as ``peer_stopped``): the peer then falls silent for the
supervisor, which holds after ``peer_timeout_s`` exactly as when the peer is
lost, and the node logs the peer's stop code.

Loss, latency and reordering are otherwise left to
:class:`~hqp_caging.mission.peer.PeerTracker`, as in the simulator.
"""

from __future__ import annotations

import errno
import hashlib
import hmac
import logging
import math
import secrets
import socket
import struct
import time
from collections import Counter
from dataclasses import dataclass, field

from boats.errors import PacketError
from boats.frames import deg_to_e7, e7_to_deg, enu_to_ned_velocity, ned_to_enu_velocity
from boats.rejects import RejectLog
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geodesy import GeoOrigin
from hqp_caging.interfaces.geometry import compass_deg_to_yaw, yaw_to_compass_deg
from hqp_caging.interfaces.peer import PeerMessage
from hqp_caging.interfaces.phase import Phase

__all__ = [
    "MAGIC",
    "PACKET_SIZE",
    "REJECT_REASONS",
    "STOP_CODES",
    "VERSION",
    "LinkReceiver",
    "LinkStats",
    "PeerLimits",
    "PeerLink",
    "WireState",
    "check_position",
    "decode",
    "encode",
    "parse_address",
]

log = logging.getLogger(__name__)

MAGIC = b"HC"
VERSION = 2
KIND_STATE = 1
_BODY = struct.Struct("!2sBBBBBBIIdiifff")
TAG_SIZE = 16
#: Size of a datagram [bytes].
PACKET_SIZE = _BODY.size + TAG_SIZE
_ROLES = ("port", "starboard")
_PHASES = {int(p): p for p in Phase}
FLAG_READY = 0x01
FLAG_STOP = 0x02
ATTEMPT_SHIFT = 2
ATTEMPT_MASK = 0x3F

#: Stop codes carried with the safety-stop flag.
STOP_CODES: dict[int, str] = {
    0: "none",
    1: "autopilot link lost",
    2: "GPS fix lost",
    3: "geofence",
    4: "operator stop",
    5: "autopilot fault",
    6: "invalid command",
    7: "node fault",
    8: "peer never heard",
}
_STOP_NUMBERS = {v: k for k, v in STOP_CODES.items()}

#: Counters of rejected datagrams (see the module docstring).
REJECT_REASONS = (
    "truncated",
    "oversized",
    "malformed",
    "forged",
    "wrong_sender",
    "stale",
    "future",
    "replayed",
    "too_fast",
    "out_of_area",
    "jumped",
)
#: Datagrams handled per :meth:`PeerLink.receive` call, at most.
MAX_BATCH = 256
#: Work per :meth:`PeerLink.receive` call, at most [s, wall].
MAX_BATCH_S = 0.005


@dataclass(frozen=True)
class PeerLimits:
    """Plausibility bounds of an authentic peer message (step 7 of the module docstring).

    Attributes:
        max_speed_mps: fastest credible peer speed [m/s] (the hull's top speed with margin).
        max_jump_m: position change allowed on top of ``max_speed_mps`` x elapsed time [m]
            (GPS jumps, the sender's latency compensation).
        area_radius_m: the mission area, a circle about the local origin [m].
    """

    max_speed_mps: float = 5.0
    max_jump_m: float = 25.0
    area_radius_m: float = 1000.0


def check_position(
    limits: PeerLimits, x: float, y: float, stamp: float, anchor: tuple[float, float, float] | None
) -> None:
    """A reported local position (x, y) [m] at ``stamp`` [s] against ``limits``.

    Used for every position that arrives over a network (the peer's states,
    the object's FOLLOW_TARGET fixes): within ``area_radius_m`` of the local
    origin, and, after an accepted ``anchor`` (x [m], y [m], stamp [s]), no
    further from it than ``max_speed_mps`` x the time between the two stamps
    + ``max_jump_m``.

    Raises:
        PacketError: ``out_of_area`` or ``jumped``.
    """
    r = math.hypot(x, y)
    if not r <= limits.area_radius_m:
        raise PacketError("out_of_area", f"{r:.0f} m from the origin")
    if anchor is not None:
        x0, y0, t0 = anchor
        jump = math.hypot(x - x0, y - y0)
        allowed = limits.max_speed_mps * max(stamp - t0, 0.0) + limits.max_jump_m
        if not jump <= allowed:
            raise PacketError("jumped", f"{jump:.0f} m from the last report")


@dataclass(frozen=True)
class WireState:
    """A decoded, authenticated message.

    Attributes:
        sender: ``"port"`` or ``"starboard"``.
        phase: sender's supervisor phase.
        ready: sender's estimate is usable.
        stopped: sender has made a safety stop.
        stop_code: why (:data:`STOP_CODES`).
        session: sender's session number.
        seq: sequence number within the session.
        stamp: sender's clock, Unix time [s].
        lat: latitude [deg].
        lon: longitude [deg].
        v_north: velocity north [m/s].
        v_east: velocity east [m/s].
        heading_deg: compass heading [deg, clockwise from north].
        attempt: sender's capture attempt, mod 64.
    """

    sender: str
    phase: Phase
    ready: bool
    stopped: bool
    stop_code: int
    session: int
    seq: int
    stamp: float
    lat: float
    lon: float
    v_north: float
    v_east: float
    heading_deg: float
    attempt: int = 0

    @property
    def stop_reason(self) -> str:
        """The stop code as text."""
        return STOP_CODES.get(self.stop_code, f"code {self.stop_code}")


def encode(state: WireState, key: bytes) -> bytes:
    """Pack ``state`` into a datagram authenticated with ``key``."""
    flags = (FLAG_READY if state.ready else 0) | (FLAG_STOP if state.stopped else 0)
    flags |= (state.attempt & ATTEMPT_MASK) << ATTEMPT_SHIFT
    body = _BODY.pack(
        MAGIC,
        VERSION,
        KIND_STATE,
        _ROLES.index(state.sender),
        int(state.phase),
        flags,
        state.stop_code,
        state.session & 0xFFFFFFFF,
        state.seq & 0xFFFFFFFF,
        state.stamp,
        deg_to_e7(state.lat),
        deg_to_e7(state.lon),
        state.v_north,
        state.v_east,
        state.heading_deg,
    )
    return body + hmac.new(key, body, hashlib.sha256).digest()[:TAG_SIZE]


def decode(data: bytes, key: bytes) -> WireState:
    """Check and unpack a datagram (steps 1 to 4 of the module docstring).

    Raises:
        PacketError: with the counter name as ``reason``.
    """
    n = len(data)
    if n < PACKET_SIZE:
        raise PacketError("truncated", f"{n} bytes < {PACKET_SIZE}")
    if n > PACKET_SIZE:
        raise PacketError("oversized", f"{n} bytes > {PACKET_SIZE}")
    if data[:2] != MAGIC:
        raise PacketError("malformed", "bad magic")
    if data[2] != VERSION:
        raise PacketError("malformed", f"unsupported version {data[2]}")
    if data[3] != KIND_STATE:
        raise PacketError("malformed", f"unknown kind {data[3]}")
    body, tag = data[: _BODY.size], data[_BODY.size :]
    if not hmac.compare_digest(hmac.new(key, body, hashlib.sha256).digest()[:TAG_SIZE], tag):
        raise PacketError("forged", "bad tag")
    (_, _, _, sender, phase, flags, code, session, seq, stamp, lat, lon, vn, ve, hdg) = (
        _BODY.unpack(body)
    )
    if sender >= len(_ROLES):
        raise PacketError("malformed", f"unknown sender {sender}")
    if phase not in _PHASES:
        raise PacketError("malformed", f"unknown phase {phase}")
    if code not in STOP_CODES:
        raise PacketError("malformed", f"bad stop code {code}")
    if not all(math.isfinite(v) for v in (stamp, vn, ve, hdg)):
        raise PacketError("malformed", "non-finite field")
    if not 0.0 <= hdg <= 360.0:  # senders send [0, 360); 360 after float32 rounding
        raise PacketError("malformed", "heading outside [0, 360] deg")
    lat_deg, lon_deg = e7_to_deg(lat), e7_to_deg(lon)
    if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
        raise PacketError("malformed", "latitude/longitude out of range")
    return WireState(
        sender=_ROLES[sender],
        phase=_PHASES[phase],
        ready=bool(flags & FLAG_READY),
        stopped=bool(flags & FLAG_STOP),
        stop_code=code,
        attempt=(flags >> ATTEMPT_SHIFT) & ATTEMPT_MASK,
        session=session,
        seq=seq,
        stamp=stamp,
        lat=lat_deg,
        lon=lon_deg,
        v_north=vn,
        v_east=ve,
        heading_deg=hdg,
    )


@dataclass
class LinkStats:
    """Link counters.

    Attributes:
        sent: datagrams sent.
        send_errors: datagrams the socket refused.
        received: datagrams received (all).
        accepted: datagrams handed to the supervisor.
        peer_stopped: authentic datagrams with the safety-stop flag.
        sessions: peer sessions seen.
        rejected: rejected datagrams by reason (:data:`REJECT_REASONS`).
    """

    sent: int = 0
    send_errors: int = 0
    received: int = 0
    accepted: int = 0
    peer_stopped: int = 0
    sessions: int = 0
    rejected: Counter[str] = field(default_factory=Counter)

    def as_dict(self) -> dict[str, object]:
        """The counters as plain data (every reject reason present)."""
        return {
            "sent": self.sent,
            "send_errors": self.send_errors,
            "received": self.received,
            "accepted": self.accepted,
            "peer_stopped": self.peer_stopped,
            "sessions": self.sessions,
            "rejected": {r: int(self.rejected.get(r, 0)) for r in REJECT_REASONS},
        }


class LinkReceiver:
    """Authentication, freshness, replay and plausibility checks of one receiving node.

    Args:
        role: the receiver's own role (packets from it are reflections).
        key: the link key.
        max_age_s: datagrams older than this are stale [s].
        max_future_s: datagrams stamped further ahead are rejected [s] (clock skew bound).
        origin: local frame origin; with ``limits``, enables the plausibility checks.
        limits: plausibility bounds (None: no plausibility checks).
    """

    def __init__(
        self,
        role: str,
        key: bytes,
        max_age_s: float = 2.0,
        max_future_s: float = 1.0,
        origin: GeoOrigin | None = None,
        limits: PeerLimits | None = None,
    ) -> None:
        if role not in _ROLES:
            raise ConfigError("role", role, "must be 'port' or 'starboard'")
        self.role = role
        self.key = key
        self.max_age_s = max_age_s
        self.max_future_s = max_future_s
        self.origin = origin
        self.limits = limits if origin is not None else None
        self.rejects = RejectLog("peer link", log)
        self.stats = LinkStats(rejected=self.rejects.totals)
        self._anchor: tuple[float, float, float] | None = None  # last accepted x, y, stamp
        self._session: int | None = None
        self._seq = -1
        self._stamp = -math.inf
        self._epoch = 0  # local session counter, high bits of the delivered sequence number
        self.last_stop: WireState | None = None

    def accept(self, data: bytes, now_unix: float) -> WireState | None:
        """Check one datagram received at ``now_unix`` [s]; None if rejected (and counted)."""
        self.stats.received += 1
        try:
            msg = decode(data, self.key)
            if msg.sender == self.role:
                raise PacketError("wrong_sender", "own role")
            age = now_unix - msg.stamp
            if age > self.max_age_s:
                raise PacketError("stale", f"{age:.3f} s old")
            if -age > self.max_future_s:
                raise PacketError("future", f"{-age:.3f} s ahead")
            if msg.session == self._session:
                if msg.seq <= self._seq:
                    raise PacketError("replayed", f"seq {msg.seq} <= {self._seq}")
            elif msg.stamp <= self._stamp:
                raise PacketError("replayed", "old session")
            position = self._plausible(msg) if not msg.stopped else None
        except PacketError as exc:
            self.rejects.count(exc.reason)
            log.debug("peer datagram rejected: %s", exc)
            return None
        if msg.session != self._session:
            self._session = msg.session
            self._epoch += 1
            self.stats.sessions += 1
        self._seq = msg.seq
        self._stamp = msg.stamp
        if position is not None:
            self._anchor = (position[0], position[1], msg.stamp)
        if msg.stopped:
            self.stats.peer_stopped += 1
            self.last_stop = msg
        return msg

    def _plausible(self, msg: WireState) -> tuple[float, float] | None:
        """Step 7: the message's local position, or PacketError; None without limits."""
        lim, origin = self.limits, self.origin
        if lim is None or origin is None:
            return None
        speed = math.hypot(msg.v_north, msg.v_east)
        if speed > lim.max_speed_mps:
            raise PacketError("too_fast", f"{speed:.3g} m/s > {lim.max_speed_mps:g} m/s")
        x, y = origin.to_local(msg.lat, msg.lon)
        check_position(lim, x, y, msg.stamp, self._anchor if msg.session == self._session else None)
        return x, y

    def delivered_seq(self, msg: WireState) -> int:
        """Sequence number for :class:`PeerTracker`: increasing across peer sessions."""
        return (self._epoch << 32) | msg.seq


def parse_address(text: str, field: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port).

    Raises:
        ConfigError: if malformed.
    """
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(field, text, "expected HOST:PORT, e.g. 127.0.0.1:15001")
    return host, int(port)


class PeerLink:
    """The node's UDP endpoint: sends its state to the peer, receives the peer's.

    Args:
        role: own role.
        listen: (host, port) to bind (port 0: ephemeral, see :attr:`address`).
        peer: (host, port) of the peer node.
        key: link key (:func:`boats.keys.link_key`).
        origin: local frame origin used to convert positions.
        epoch: Unix time of the node's t = 0 [s]; message stamps are ``epoch + t``.
        max_age_s: stale bound [s].
        max_future_s: clock-skew bound [s].
        limits: plausibility bounds of the peer's messages (None: not checked).
        max_batch: datagrams handled per :meth:`receive` call, at most.
        max_batch_s: work per :meth:`receive` call, at most [s, wall].
    """

    def __init__(
        self,
        role: str,
        listen: tuple[str, int],
        peer: tuple[str, int],
        key: bytes,
        origin: GeoOrigin,
        epoch: float = 0.0,
        max_age_s: float = 2.0,
        max_future_s: float = 1.0,
        limits: PeerLimits | None = None,
        max_batch: int = MAX_BATCH,
        max_batch_s: float = MAX_BATCH_S,
    ) -> None:
        self.role = role
        self.peer = peer
        self.key = key
        self.origin = origin
        self.epoch = epoch
        self.receiver = LinkReceiver(role, key, max_age_s, max_future_s, origin, limits)
        self.max_batch = max_batch
        self.max_batch_s = max_batch_s
        self.send_skipped = 0
        self.session = secrets.randbits(32)
        self._seq = 0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(listen)
        except OSError as exc:
            self.sock.close()
            raise ConfigError("--listen", f"{listen[0]}:{listen[1]}", str(exc)) from None
        self.sock.setblocking(False)

    @property
    def stats(self) -> LinkStats:
        """Counters."""
        return self.receiver.stats

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port)."""
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    def fileno(self) -> int:
        """Socket descriptor (for select)."""
        return self.sock.fileno()

    def send(self, t: float, msg: PeerMessage, stop_code: int = 0) -> None:
        """Send ``msg`` (made at node time ``t`` [s]); ``stop_code`` > 0 flags a safety stop.

        A message without a finite position, velocity and heading (no telemetry
        yet) is not sent, unless it flags a stop: then it goes with the origin's
        position, zero velocity and not ready (the peer reads only the stop code).
        """
        ready = msg.ready
        position, velocity, heading = msg.position, msg.velocity, msg.heading
        if not all(math.isfinite(v) for v in (*position, *velocity, heading, msg.stamp)):
            if stop_code == 0 or not math.isfinite(msg.stamp):
                self.send_skipped += 1
                return
            position, velocity, heading, ready = (0.0, 0.0), (0.0, 0.0), 0.0, False
        self._seq += 1
        lat, lon = self.origin.to_geodetic(*position)
        v_north, v_east = enu_to_ned_velocity(*velocity)
        wire = WireState(
            sender=self.role,
            phase=msg.phase,
            ready=ready,
            stopped=stop_code != 0,
            stop_code=stop_code,
            session=self.session,
            seq=self._seq,
            stamp=self.epoch + msg.stamp,
            lat=lat,
            lon=lon,
            v_north=v_north,
            v_east=v_east,
            heading_deg=yaw_to_compass_deg(heading),
            attempt=msg.attempt,
        )
        try:
            data = encode(wire, self.key)
        except (struct.error, ValueError, OverflowError) as exc:  # a value out of its field
            self.stats.send_errors += 1
            log.warning("peer message not encodable: %s", exc)
            return
        try:
            self.sock.sendto(data, self.peer)
            self.stats.sent += 1
        except OSError as exc:  # peer not up yet (ECONNREFUSED on loopback), no route
            self.stats.send_errors += 1
            log.debug("peer send failed: %s", exc)

    def receive(self, t: float) -> list[PeerMessage]:
        """Check the waiting datagrams; the accepted ones as :class:`PeerMessage` (node time).

        Handles at most :attr:`max_batch` datagrams and :attr:`max_batch_s` of
        wall time per call; the rest stay queued for the next call.
        """
        out: list[PeerMessage] = []
        now_unix = self.epoch + t
        deadline = time.perf_counter() + self.max_batch_s
        for _ in range(self.max_batch):
            try:
                data = self.sock.recv(PACKET_SIZE + 1)  # longer datagrams are oversized anyway
            except BlockingIOError:
                break
            except OSError as exc:
                if exc.errno in (errno.ECONNREFUSED, errno.EINTR):
                    continue
                log.warning("peer link receive failed: %s", exc)
                break
            wire = self.receiver.accept(data, now_unix)
            if wire is not None and not wire.stopped:
                self.stats.accepted += 1
                out.append(self._message(wire))
            if time.perf_counter() > deadline:
                break
        self.receiver.rejects.report()
        return out

    def _message(self, wire: WireState) -> PeerMessage:
        x, y = self.origin.to_local(wire.lat, wire.lon)
        vx, vy = ned_to_enu_velocity(wire.v_north, wire.v_east)
        return PeerMessage(
            sender=wire.sender,
            seq=self.receiver.delivered_seq(wire),
            stamp=wire.stamp - self.epoch,
            position=(x, y),
            velocity=(vx, vy),
            heading=compass_deg_to_yaw(wire.heading_deg),
            phase=wire.phase,
            ready=wire.ready,
            attempt=wire.attempt,
        )

    def stop_code(self, reason: str) -> int:
        """Stop code of a reason text (5, autopilot fault, if unknown)."""
        return _STOP_NUMBERS.get(reason, 5)

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
