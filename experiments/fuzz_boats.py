"""Fuzz the boat's two receive paths: the peer-link decoder and the MAVLink receive path.

Part 1, the peer link: :meth:`boats.link.LinkReceiver.accept` (length,
header, tag, fields, freshness, replay and plausibility checks) takes
random bytes, random datagrams with a valid header, bit flips, truncations
and extensions of authentic datagrams, and authentic datagrams with
arbitrary field values (NaN, infinities, huge speeds, any latitude and
longitude, unknown phases and senders).

Part 2, MAVLink: :class:`boats.mavlink_driver.MavlinkDriver`'s receive path
(pymavlink's parser with the project's signature check, then the driver's
message handling) is fed, through a stand-in for the connection, random
bytes, bit flips and truncations of validly signed frames of every message
the driver reads, validly signed frames with arbitrary field values,
frames signed with a wrong key and any timestamp (the largest one
included), unsigned and MAVLink 1 frames, and replays.

It prints, per part, the inputs, what was accepted, the rejections by
reason and the escapes (exceptions out of the receive path, which must be
0), and for MAVLink whether any forgery moved a stream's signing timestamp
past the genuine sender's ("poisoned", must be 0).

Not run in CI. Run: ``PYTHONPATH=. python experiments/fuzz_boats.py [--n 1000000]``
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import hmac
import logging
import math
import os
import random
import struct
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from typing import Any

from boats.keys import link_key
from boats.link import PACKET_SIZE, LinkReceiver, PeerLimits, WireState, encode
from boats.mavlink_driver import MavlinkDriver
from boats.signing import setup_signing, signing_timestamp
from hqp_caging.interfaces.geodesy import ECHO_PARK_LAKE
from hqp_caging.interfaces.phase import Phase

os.environ["MAVLINK20"] = "1"
NOW = 1_800_000_000.0


# ------------------------------------------------------------------ the link
def _link_inputs(rng: random.Random, n: int, key: bytes) -> Iterator[tuple[str, bytes, float]]:
    """(kind, datagram, receiver time) for ``n`` inputs."""
    lat0, lon0 = ECHO_PARK_LAKE.to_geodetic(5.0, 0.0)
    base = WireState(
        "starboard", Phase.APPROACH, True, False, 0, 7, 1, NOW, lat0, lon0, 0.5, 0.0, 0.0
    )
    seq = 1
    floats = [0.0, -0.0, 1.0, 0.5, 1e6, -1e6, 3.4e38, -3.4e38, math.inf, -math.inf, math.nan, 1e-45]
    for i in range(n):
        k = i % 6
        now = NOW + i * 0.2
        if k == 0:
            yield "random bytes", rng.randbytes(rng.choice((0, 1, 2, 44, 59, 60, 61, 120))), now
        elif k == 1:
            yield "valid header", b"HC\x02\x01" + rng.randbytes(PACKET_SIZE - 4), now
        elif k in (2, 3):
            seq += 1
            data = bytearray(encode(replace(base, seq=seq, stamp=now), key))
            if k == 2:
                bit = rng.randrange(PACKET_SIZE * 8)
                data[bit // 8] ^= 1 << (bit % 8)
                yield "bit flip", bytes(data), now
            else:
                cut = rng.randrange(PACKET_SIZE * 2)
                out = bytes(data[:cut]) if cut < PACKET_SIZE else bytes(data) + rng.randbytes(cut)
                yield "truncated/extended", out, now
        else:
            seq += 1
            msg = replace(
                base,
                seq=seq if rng.random() > 0.05 else rng.randrange(seq + 1),
                session=7 if rng.random() > 0.01 else rng.getrandbits(32),
                stamp=now + rng.choice((0.0, 0.0, 0.0, -5.0, 5.0, math.nan)),
                lat=rng.uniform(-100.0, 100.0) if rng.random() < 0.3 else lat0 + rng.gauss(0, 1e-4),
                lon=rng.uniform(-200.0, 200.0) if rng.random() < 0.3 else lon0 + rng.gauss(0, 1e-4),
                v_north=rng.choice(floats) if rng.random() < 0.5 else rng.uniform(-3, 3),
                v_east=rng.choice(floats) if rng.random() < 0.5 else rng.uniform(-3, 3),
                heading_deg=rng.choice(floats) if rng.random() < 0.3 else rng.uniform(0, 360),
                sender=rng.choice(("starboard", "starboard", "port")),
                stopped=rng.random() < 0.05,
                stop_code=rng.choice((0, 0, 1, 4, 7)),
            )
            try:
                packet = encode(msg, key)
            except (struct.error, ValueError, OverflowError):  # not packable: random bytes instead
                yield "random bytes", rng.randbytes(PACKET_SIZE), now
                continue
            body = bytearray(packet[:44])
            if rng.random() < 0.1:  # fields the sender would never pack: phase, sender, code
                body[rng.choice((4, 5, 7))] = rng.randrange(256)
                packet = bytes(body) + hmac.new(key, bytes(body), hashlib.sha256).digest()[:16]
            yield "authentic, any fields", packet, now


def fuzz_link(n: int, seed: int) -> dict[str, Any]:
    """Feed ``n`` inputs to one receiver; counts."""
    rng = random.Random(seed)
    key = link_key(b"fuzz" * 8)
    rx = LinkReceiver("port", key, origin=ECHO_PARK_LAKE, limits=PeerLimits())
    rx.rejects.period_s = math.inf  # no log lines
    kinds: collections.Counter[str] = collections.Counter()
    escapes: collections.Counter[str] = collections.Counter()
    accepted = 0
    count = 0
    for kind, data, now in _link_inputs(rng, n, key):
        kinds[kind] += 1
        count += 1
        try:
            if rx.accept(data, now) is not None:
                accepted += 1
        except Exception as exc:  # must never happen
            escapes[type(exc).__name__] += 1
    return {
        "inputs": count,
        "kinds": dict(kinds),
        "accepted": accepted,
        "rejected": dict(rx.stats.rejected),
        "escapes": dict(escapes),
    }


# --------------------------------------------------------------- MAVLink path
class _Conn:
    """Stands in for a pymavlink UDP connection: ``recv`` returns the next queued datagram."""

    def __init__(self, mav: Any) -> None:
        self.mav = mav
        self.queue: collections.deque[bytes] = collections.deque()
        self.fd = -1

    def recv(self) -> bytes | str:
        """The next datagram; "" when none is waiting (as pymavlink's UDP connection)."""
        return self.queue.popleft() if self.queue else ""

    def probably_vehicle_heartbeat(self, msg: Any) -> bool:
        return bool(msg.type != 6)  # not a GCS

    def close(self) -> None:
        """Nothing to close."""


def _encoders(m: Any, rng: random.Random) -> list[Callable[[Any, bool], Any]]:
    """Message builders ``(mav, wild) -> message``: the driver's inputs, sane or wild fields."""

    def i32(wild: bool, sane: int) -> int:
        return rng.randrange(-(2**31), 2**31) if wild else sane

    def u32(wild: bool, sane: int) -> int:
        return rng.randrange(2**32) if wild else sane

    def f(wild: bool, sane: float) -> float:
        return rng.choice((math.nan, math.inf, -math.inf, 3.4e38, -1e30)) if wild else sane

    def i16(wild: bool, sane: int) -> int:
        return rng.randrange(-(2**15), 2**15) if wild else sane

    boot = [1000]

    def t(wild: bool) -> int:
        boot[0] += 100
        return u32(wild, boot[0])

    return [
        lambda mav, w: mav.heartbeat_encode(10, 3, rng.randrange(256), u32(w, 15), 3),
        lambda mav, w: mav.global_position_int_encode(
            t(w), i32(w, 340728000), i32(w, -1182608000), 0, 0, i16(w, 30), i16(w, 0), 0, 0
        ),
        lambda mav, w: mav.attitude_encode(t(w), 0.0, 0.0, f(w, 0.3), 0.0, 0.0, f(w, 0.0)),
        lambda mav, w: mav.gps_raw_int_encode(
            u32(w, 0), rng.randrange(9), i32(w, 340728000), i32(w, -1182608000), 0, 100, 100,
            0, 0, 12,
        ),
        lambda mav, w: mav.system_time_encode(
            rng.randrange(2**64) if w else int(NOW * 1e6) + boot[0] * 1000, t(w)
        ),
        lambda mav, w: mav.vfr_hud_encode(f(w, 1.0), f(w, 1.0), 10, rng.randrange(101), 0.0, 0.0),
        lambda mav, w: mav.command_ack_encode(rng.randrange(2**16) if w else 176, rng.randrange(9)),
        lambda mav, w: mav.statustext_encode(rng.randrange(8), rng.randbytes(50) if w else b"ok"),
        lambda mav, w: mav.follow_target_encode(
            0, rng.randrange(256), i32(w, 340728000), i32(w, -1182608000), 0.0, [0.0] * 3,
            [0.0] * 3, [1.0, 0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3, 0,
        ),
    ]  # fmt: skip


def fuzz_mavlink(n: int, seed: int) -> dict[str, Any]:
    """Feed ``n`` datagrams through the driver's receive path; counts."""
    from pymavlink.dialects.v20 import ardupilotmega as m

    rng = random.Random(seed)
    key = bytes(rng.randbytes(32))
    driver = MavlinkDriver("udpout:127.0.0.1:9", signing_key=key)
    driver.rejects.period_s = math.inf
    parser = m.MAVLink(None, srcSystem=245, srcComponent=191)
    parser.robust_parsing = True
    setup_signing(parser, key, sign_outgoing=False)
    conn = _Conn(parser)
    driver.conn, driver.mavlink = conn, m
    driver.target_system, driver.target_component = 1, 1
    driver._connected = True
    sender = m.MAVLink(None, srcSystem=1, srcComponent=1)
    setup_signing(sender, key)
    wrong = m.MAVLink(None, srcSystem=1, srcComponent=1)
    setup_signing(wrong, bytes(rng.randbytes(32)))
    unsigned = m.MAVLink(None, srcSystem=1, srcComponent=1)
    builders = _encoders(m, rng)
    genuine_pool: list[bytes] = []
    kinds: collections.Counter[str] = collections.Counter()
    escapes: collections.Counter[str] = collections.Counter()
    max_genuine_ts = 0
    n_msgs0 = driver.messages

    def genuine(wild: bool = False) -> bytes:
        nonlocal max_genuine_ts
        msg = rng.choice(builders)(sender, wild)
        data = bytes(msg.pack(sender))
        max_genuine_ts = max(max_genuine_ts, sender.signing.timestamp)
        return data

    for _ in range(500):
        genuine_pool.append(genuine())
    conn.queue.extend(genuine_pool[:50])
    driver._pump(0.0)
    for i in range(n):
        k = i % 10
        if k == 0:
            kind, data = "random bytes", rng.randbytes(rng.randrange(0, 300))
        elif k in (1, 2):
            flipped = bytearray(rng.choice(genuine_pool))
            for _ in range(rng.randrange(1, 4)):
                bit = rng.randrange(len(flipped) * 8)
                flipped[bit // 8] ^= 1 << (bit % 8)
            kind, data = "bit flips of signed frames", bytes(flipped)
        elif k == 3:
            raw = rng.choice(genuine_pool)
            kind, data = "truncated signed frames", raw[: rng.randrange(len(raw))]
        elif k == 4:
            kind, data = "replays", rng.choice(genuine_pool)
        elif k == 5:
            wrong.signing.timestamp = rng.choice(
                (2**48 - 1, rng.randrange(2**48), signing_timestamp() + 10**9)
            )
            kind, data = (
                "forged (wrong key, any timestamp)",
                bytes(rng.choice(builders)(wrong, rng.random() < 0.5).pack(wrong)),
            )
        elif k == 6:
            msg = rng.choice(builders)(unsigned, rng.random() < 0.5)
            kind = "unsigned / MAVLink 1"
            data = bytes(msg.pack(unsigned, force_mavlink1=rng.random() < 0.5))
        elif k == 7:
            kind, data = "signed, wild fields", genuine(wild=True)
        else:
            kind, data = "signed, sane", genuine()
            if len(genuine_pool) < 5000:
                genuine_pool.append(data)
        kinds[kind] += 1
        conn.queue.append(data)
        try:
            driver._pump(0.0)
            driver.health()
            driver.state()
            driver.target()
        except Exception as exc:  # must never happen
            escapes[f"{kind}: {type(exc).__name__}"] += 1
            conn.queue.clear()
    streams = parser.signing.stream_timestamps
    poisoned = sum(1 for ts in streams.values() if ts > max_genuine_ts)
    return {
        "inputs": n,
        "kinds": dict(kinds),
        "accepted": driver.messages - n_msgs0 + driver.counts["FOLLOW_TARGET"],
        "follow_target": driver.counts["FOLLOW_TARGET"],
        "rejected": dict(driver.rejects.totals),
        "escapes": dict(escapes),
        "poisoned": poisoned,
    }


def _print(title: str, res: dict[str, Any], seconds: float) -> None:
    print(f"\n{title}: {res['inputs']} inputs in {seconds:.0f} s")
    print("| input kind | count |")
    print("|---|---:|")
    for k, v in res["kinds"].items():
        print(f"| {k} | {v} |")
    print(f"accepted: {res['accepted']}")
    if "follow_target" in res:
        print(f"  of which FOLLOW_TARGET object reports: {res['follow_target']}")
    print("| rejected as | count |")
    print("|---|---:|")
    for k, v in sorted(res["rejected"].items()):
        print(f"| {k} | {v} |")
    print(f"escapes: {sum(res['escapes'].values())} {res['escapes'] or ''}")
    if "poisoned" in res:
        print(f"streams poisoned by a forged timestamp: {res['poisoned']}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=1_000_000, help="inputs per part (default 1e6)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--part", choices=("link", "mavlink", "both"), default="both")
    args = p.parse_args()
    logging.disable(logging.WARNING)  # authentic nonsense makes the driver warn (clock jumps)
    if args.part in ("link", "both"):
        t0 = time.perf_counter()
        res = fuzz_link(args.n, args.seed)
        _print("peer link (LinkReceiver.accept)", res, time.perf_counter() - t0)
    if args.part in ("mavlink", "both"):
        t0 = time.perf_counter()
        res = fuzz_mavlink(args.n, args.seed)
        _print("MAVLink receive path (parser + MavlinkDriver)", res, time.perf_counter() - t0)


if __name__ == "__main__":
    main()
