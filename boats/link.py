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
   range -> ``malformed``; a packet from its own role (a reflection) ->
   ``wrong_sender``;
5. freshness against the receiver's clock: older than ``max_age_s`` ->
   ``stale``, more than ``max_future_s`` ahead -> ``future``;
6. replay: within a session the sequence number must increase, else
   ``replayed`` (a duplicate and a late, reordered datagram are both counted
   here); a new session is accepted only with a timestamp later than the last
   accepted one, so a restarted peer is heard again while a replay of an
   older session is not.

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
from collections import Counter
from dataclasses import dataclass, field

from boats.errors import PacketError
from boats.frames import deg_to_e7, e7_to_deg, enu_to_ned_velocity, ned_to_enu_velocity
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
    "PeerLink",
    "WireState",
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
)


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
    """Authentication, freshness and replay checks of one receiving node.

    Args:
        role: the receiver's own role (packets from it are reflections).
        key: the link key.
        max_age_s: datagrams older than this are stale [s].
        max_future_s: datagrams stamped further ahead are rejected [s] (clock skew bound).
    """

    def __init__(
        self, role: str, key: bytes, max_age_s: float = 2.0, max_future_s: float = 1.0
    ) -> None:
        if role not in _ROLES:
            raise ConfigError("role", role, "must be 'port' or 'starboard'")
        self.role = role
        self.key = key
        self.max_age_s = max_age_s
        self.max_future_s = max_future_s
        self.stats = LinkStats()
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
        except PacketError as exc:
            self.stats.rejected[exc.reason] += 1
            log.debug("peer datagram rejected: %s", exc)
            return None
        if msg.session != self._session:
            self._session = msg.session
            self._epoch += 1
            self.stats.sessions += 1
        self._seq = msg.seq
        self._stamp = msg.stamp
        if msg.stopped:
            self.stats.peer_stopped += 1
            self.last_stop = msg
        return msg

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
    ) -> None:
        self.role = role
        self.peer = peer
        self.key = key
        self.origin = origin
        self.epoch = epoch
        self.receiver = LinkReceiver(role, key, max_age_s, max_future_s)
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
        """Send ``msg`` (made at node time ``t`` [s]); ``stop_code`` > 0 flags a safety stop."""
        self._seq += 1
        lat, lon = self.origin.to_geodetic(*msg.position)
        v_north, v_east = enu_to_ned_velocity(*msg.velocity)
        wire = WireState(
            sender=self.role,
            phase=msg.phase,
            ready=msg.ready,
            stopped=stop_code != 0,
            stop_code=stop_code,
            session=self.session,
            seq=self._seq,
            stamp=self.epoch + msg.stamp,
            lat=lat,
            lon=lon,
            v_north=v_north,
            v_east=v_east,
            heading_deg=yaw_to_compass_deg(msg.heading),
            attempt=msg.attempt,
        )
        try:
            self.sock.sendto(encode(wire, self.key), self.peer)
            self.stats.sent += 1
        except OSError as exc:  # peer not up yet (ECONNREFUSED on loopback), no route
            self.stats.send_errors += 1
            log.debug("peer send failed: %s", exc)

    def receive(self, t: float) -> list[PeerMessage]:
        """Check every waiting datagram; the accepted ones as :class:`PeerMessage` (node time)."""
        out: list[PeerMessage] = []
        now_unix = self.epoch + t
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                break
            except OSError as exc:
                if exc.errno in (errno.ECONNREFUSED, errno.EINTR):
                    continue
                log.warning("peer link receive failed: %s", exc)
                break
            wire = self.receiver.accept(data, now_unix)
            if wire is None or wire.stopped:
                continue
            self.stats.accepted += 1
            x, y = self.origin.to_local(wire.lat, wire.lon)
            vx, vy = ned_to_enu_velocity(wire.v_north, wire.v_east)
            out.append(
                PeerMessage(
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
            )
        return out

    def stop_code(self, reason: str) -> int:
        """Stop code of a reason text (5, autopilot fault, if unknown)."""
        return _STOP_NUMBERS.get(reason, 5)

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
