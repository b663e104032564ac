"""MAVLink 2 signing with the signature checked before the timestamp is believed.

pymavlink's own check (``MAVLink.check_signature``) records a message's
signing timestamp for its stream *before* it verifies the signature, so one
forged packet with a timestamp far in the future (e.g. 2^48 - 1) makes every
later genuine message of that stream look like a replay and be dropped. A
single packet would then cut the node off from its autopilot.

:func:`setup_signing` configures a ``MAVLink`` object for signing and
replaces that check on the object by :func:`check_signature`, which:

1. verifies the 6-byte signature (SHA-256 of key and packet, constant-time
   compare) and rejects the packet on a mismatch, changing nothing;
2. only then applies the timestamp rules of the MAVLink 2 signing
   specification: per stream (link id, system id, component id) the
   timestamp must increase; a new stream is accepted if its timestamp is at
   most one minute behind the local one;
3. records the stream's timestamp and advances the local one.

Used by :class:`boats.mavlink_driver.MavlinkDriver` and the vehicle simulator
(:mod:`boats.vehicle_sim`).
"""

from __future__ import annotations

import hashlib
import hmac
import struct
import time
import types
from typing import Any

__all__ = ["NEW_STREAM_WINDOW", "check_signature", "setup_signing", "signing_timestamp"]

#: A new stream's timestamp may lag the local one by this much [10 us units] (1 minute).
NEW_STREAM_WINDOW = 6_000_000
_SIGNING_EPOCH = 1_420_070_400  # 2015-01-01T00:00:00Z
_TIMESTAMP = struct.Struct("<IH")


def signing_timestamp(unix_s: float | None = None) -> int:
    """MAVLink 2 signing timestamp: 10 us units since 2015-01-01 (default: now, wall clock)."""
    now = time.time() if unix_s is None else unix_s
    return int((max(now, _SIGNING_EPOCH) - _SIGNING_EPOCH) * 100_000)


def check_signature(mav: Any, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """Check a signed packet's signature, then its timestamp (see the module docstring).

    Args:
        mav: the pymavlink ``MAVLink`` object (its ``signing`` state).
        msgbuf: the whole packet, signature block included.
        src_system: sender's system id.
        src_component: sender's component id.

    Returns:
        True if the packet is authentic and not a replay; the signing state
        changes only then.
    """
    signing = mav.signing
    key = signing.secret_key
    if key is None or len(msgbuf) < 13:
        return False
    digest = hashlib.sha256(bytes(key) + bytes(msgbuf[:-6])).digest()[:6]
    if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
        return False
    tlow, thigh = _TIMESTAMP.unpack(bytes(msgbuf[-12:-6]))
    timestamp = tlow + (thigh << 32)
    stream = (msgbuf[-13], src_system, src_component)
    last = signing.stream_timestamps.get(stream)
    if last is not None:
        if timestamp <= last:
            return False
    elif timestamp + NEW_STREAM_WINDOW < signing.timestamp:
        return False
    signing.stream_timestamps[stream] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True


def setup_signing(
    mav: Any, key: bytes, sign_outgoing: bool = True, link_id: int = 0, timestamp: int | None = None
) -> None:
    """Sign ``mav``'s output with ``key`` and check its input with :func:`check_signature`.

    Unsigned and MAVLink 1 messages are rejected (no ``allow_unsigned_callback``);
    ``timestamp`` is the initial signing timestamp (default: now).
    """
    s = mav.signing
    s.secret_key = bytes(key)
    s.sign_outgoing = sign_outgoing
    s.allow_unsigned_callback = None
    s.link_id = link_id
    s.timestamp = signing_timestamp() if timestamp is None else timestamp
    mav.check_signature = types.MethodType(check_signature, mav)
