"""Boat-to-boat link: wire format, authentication, replay/stale rejection, fuzzing, UDP."""

from __future__ import annotations

import math
import socket
import time
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boats.errors import PacketError
from boats.keys import generate_key, link_key, load_key
from boats.link import (
    PACKET_SIZE,
    REJECT_REASONS,
    LinkReceiver,
    PeerLink,
    WireState,
    decode,
    encode,
    parse_address,
)
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geodesy import ECHO_PARK_LAKE
from hqp_caging.interfaces.peer import PeerMessage
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.peer import PeerTracker

KEY = link_key(b"k" * 32)
NOW = 1_800_000_000.0


def state(seq: int = 1, stamp: float = NOW, sender: str = "starboard", **kw: object) -> WireState:
    base = WireState(
        sender=sender,
        phase=Phase.APPROACH,
        ready=True,
        stopped=False,
        stop_code=0,
        session=7,
        seq=seq,
        stamp=stamp,
        lat=34.0728,
        lon=-118.2608,
        v_north=1.25,
        v_east=-0.5,
        heading_deg=12.5,
    )
    return replace(base, **kw)  # type: ignore[arg-type]


def test_round_trip() -> None:
    """Encode then decode gives the message back (degE7 and float32 quantisation)."""
    msg = state()
    data = encode(msg, KEY)
    assert len(data) == PACKET_SIZE == 60
    back = decode(data, KEY)
    assert back.sender == "starboard" and back.phase is Phase.APPROACH
    assert back.seq == 1 and back.session == 7 and back.stamp == NOW
    assert back.lat == pytest.approx(msg.lat, abs=1e-7)
    assert back.v_north == pytest.approx(1.25) and back.heading_deg == pytest.approx(12.5)


def test_rejects_and_counts_each_kind() -> None:
    """Forged, replayed, truncated and oversized packets are dropped and counted separately."""
    rx = LinkReceiver("port", KEY)
    good = encode(state(seq=1), KEY)
    assert rx.accept(good, NOW) is not None
    forged = bytearray(encode(state(seq=2), KEY))
    forged[30] ^= 0x01  # change the latitude, keep the tag
    assert rx.accept(bytes(forged), NOW) is None
    other_key = encode(state(seq=3), link_key(b"x" * 32))
    assert rx.accept(other_key, NOW) is None
    assert rx.accept(good, NOW) is None  # replayed
    assert rx.accept(good[:-1], NOW) is None  # truncated
    assert rx.accept(good + b"\x00", NOW) is None  # oversized
    assert rx.accept(b"\x00" * 70_000, NOW) is None  # far too big
    counts = rx.stats.as_dict()["rejected"]
    assert counts == {
        **dict.fromkeys(REJECT_REASONS, 0),
        "forged": 2,
        "replayed": 1,
        "truncated": 1,
        "oversized": 2,
    }
    assert rx.stats.received == 7


def test_stale_future_wrong_sender_malformed() -> None:
    """Old, future-dated, reflected and nonsense-but-authentic packets are rejected."""
    rx = LinkReceiver("port", KEY, max_age_s=2.0, max_future_s=1.0)
    assert rx.accept(encode(state(seq=1, stamp=NOW - 2.5), KEY), NOW) is None
    assert rx.accept(encode(state(seq=2, stamp=NOW + 1.5), KEY), NOW) is None
    assert rx.accept(encode(state(seq=3, sender="port"), KEY), NOW) is None
    assert rx.accept(encode(state(seq=4, v_east=math.nan), KEY), NOW) is None
    bad_magic = b"XX" + encode(state(seq=5), KEY)[2:]
    assert rx.accept(bad_magic, NOW) is None
    bad_version = bytearray(encode(state(seq=6), KEY))
    bad_version[2] = 9
    assert rx.accept(bytes(bad_version), NOW) is None
    r = rx.stats.rejected
    assert (r["stale"], r["future"], r["wrong_sender"], r["malformed"]) == (1, 1, 1, 3)
    assert rx.accept(encode(state(seq=7), KEY), NOW) is not None


def test_reordered_is_dropped_and_new_session_accepted() -> None:
    """A late datagram counts as a replay; a restarted peer (new session, newer stamp) is heard."""
    rx = LinkReceiver("port", KEY)
    assert rx.accept(encode(state(seq=5, stamp=NOW), KEY), NOW) is not None
    assert rx.accept(encode(state(seq=4, stamp=NOW - 0.1), KEY), NOW) is None
    restarted = state(seq=1, stamp=NOW + 0.5, session=99)
    w = rx.accept(encode(restarted, KEY), NOW + 0.5)
    assert w is not None and rx.stats.sessions == 2
    assert rx.delivered_seq(w) > (1 << 32)  # stays increasing for the PeerTracker
    old_session = state(seq=6, stamp=NOW + 0.2, session=7)
    assert rx.accept(encode(old_session, KEY), NOW + 0.6) is None  # replay of the old session


def test_stop_flag_is_authentic_but_not_followed() -> None:
    """A safety-stopped peer's datagrams are counted, not handed on, and carry the reason."""
    rx = LinkReceiver("port", KEY)
    w = rx.accept(encode(state(stopped=True, stop_code=2), KEY), NOW)
    assert w is not None and w.stopped and w.stop_reason == "GPS fix lost"
    assert rx.stats.peer_stopped == 1


@settings(max_examples=400)
@given(st.binary(max_size=200))
def test_fuzz_random_bytes_never_raise(data: bytes) -> None:
    """The receiver never raises on arbitrary bytes; every datagram is accepted or counted."""
    rx = LinkReceiver("port", KEY)
    assert rx.accept(data, NOW) is None  # without the key nothing can pass
    assert sum(rx.stats.rejected.values()) == 1


@settings(max_examples=400)
@given(st.integers(0, PACKET_SIZE - 1), st.integers(1, 255))
def test_fuzz_bit_flips_are_forged_or_malformed(pos: int, flip: int) -> None:
    """Any changed byte of a valid packet is caught (malformed header or bad tag)."""
    data = bytearray(encode(state(), KEY))
    data[pos] ^= flip
    with pytest.raises(PacketError) as err:
        decode(bytes(data), KEY)
    assert err.value.reason in ("malformed", "forged")


@settings(max_examples=200)
@given(
    st.builds(
        state,
        seq=st.integers(0, 2**32 - 1),
        stamp=st.floats(allow_nan=True, allow_infinity=True),
        v_north=st.floats(width=32) | st.floats(-1e30, 1e30),
        heading_deg=st.floats(width=32, allow_nan=True),
    )
)
def test_fuzz_authentic_fields(msg: WireState) -> None:
    """Authentic packets with any field values decode or are rejected as malformed."""
    rx = LinkReceiver("port", KEY, max_age_s=math.inf, max_future_s=math.inf)
    back = rx.accept(encode(msg, KEY), msg.stamp if math.isfinite(msg.stamp) else NOW)
    if back is None:
        assert set(rx.stats.rejected) == {"malformed"}
    else:
        assert math.isfinite(back.stamp) and math.isfinite(back.v_north)
        assert 0.0 <= back.heading_deg <= 360.0  # a compass heading, as every sender sends


@pytest.mark.parametrize("heading", [-0.5, 360.5, 1e30, -3.4e38])
def test_authentic_heading_outside_the_compass_is_malformed(heading: float) -> None:
    """A heading a sender cannot send ([0, 360) deg, 360 after float32 rounding) is refused."""
    rx = LinkReceiver("port", KEY)
    assert rx.accept(encode(state(heading_deg=heading), KEY), NOW) is None
    assert rx.stats.rejected["malformed"] == 1
    assert rx.accept(encode(state(seq=2, heading_deg=359.99999), KEY), NOW) is not None


def test_key_files(tmp_path: object) -> None:
    """A generated key loads back; a passphrase becomes SHA-256; an empty file is an error."""
    import os
    from pathlib import Path

    d = Path(str(tmp_path))
    key = generate_key(d / "k")
    assert load_key(d / "k") == key and len(key) == 32
    (d / "p").write_text("correct horse battery staple\n")
    os.chmod(d / "p", 0o600)
    assert len(load_key(d / "p")) == 32
    (d / "e").write_text("\n")
    os.chmod(d / "e", 0o600)
    with pytest.raises(ConfigError, match="empty"):
        load_key(d / "e")
    with pytest.raises(ConfigError, match="--key"):
        load_key(d / "missing")


def test_parse_address() -> None:
    """HOST:PORT parses; anything else names the option."""
    assert parse_address("127.0.0.1:15001", "--peer") == ("127.0.0.1", 15001)
    with pytest.raises(ConfigError, match="--peer"):
        parse_address("127.0.0.1", "--peer")


def _drain(link: PeerLink, t: float, timeout: float = 2.0) -> list[PeerMessage]:
    deadline = time.monotonic() + timeout
    out: list[PeerMessage] = []
    while not out and time.monotonic() < deadline:
        out = link.receive(t)
        time.sleep(0.01)
    return out


def test_udp_pair_and_garbage() -> None:
    """Two links on loopback exchange states; garbage on the socket is counted, never raised."""
    a = PeerLink("port", ("127.0.0.1", 0), ("127.0.0.1", 9), KEY, ECHO_PARK_LAKE, epoch=NOW)
    b = PeerLink("starboard", ("127.0.0.1", 0), a.address, KEY, ECHO_PARK_LAKE, epoch=NOW)
    a.peer = b.address
    try:
        msg = PeerMessage("port", 1, 3.0, (12.0, -4.0), (0.5, 1.0), 0.3, Phase.OVERTAKE, True)
        a.send(3.0, msg)
        got = _drain(b, 3.05)
        assert len(got) == 1
        m = got[0]
        assert m.sender == "port" and m.phase is Phase.OVERTAKE and m.stamp == pytest.approx(3.0)
        assert m.position == pytest.approx((12.0, -4.0), abs=0.02)  # degE7 ~ 1 cm
        assert m.velocity == pytest.approx((0.5, 1.0), abs=1e-6)
        assert m.heading == pytest.approx(0.3, abs=1e-6)
        tracker = PeerTracker()
        assert tracker.receive(m, 3.05)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for junk in (b"", b"HC", b"\xff" * PACKET_SIZE, b"\x00" * 9000):
                s.sendto(junk, b.address)
        deadline = time.monotonic() + 2.0
        while b.stats.received < 5 and time.monotonic() < deadline:
            b.receive(3.1)
            time.sleep(0.01)
        assert b.stats.received == 5 and b.stats.accepted == 1
        assert sum(b.stats.rejected.values()) == 4
    finally:
        a.close()
        b.close()
