"""Attack tools for the boat tests: forged packets and a vehicle simulator that floods its clients.

Run as a process (``python -m tests.boats.attacktools ...``) it is a MAVLink
vehicle simulator (both boats, 127.0.0.1, ephemeral ports) which, from
``--flood-after`` wall seconds after its first client, sends bad datagrams
at ``--rate`` per second for ``--flood-s`` seconds: to its MAVLink clients
from the vehicle's own socket (``--target mavlink``: frames signed with a
wrong key, which pass the connected socket's address filter and the CRC and
fail the signature), or to a peer-link address (``--target link:HOST:PORT``:
60-byte datagrams with a valid header and a wrong tag). It prints JSON
lines: ``ready`` (ports), ``flood`` (started, stopped, sent).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

from boats.link import MAGIC, PACKET_SIZE, VERSION
from boats.signing import setup_signing

__all__ = ["bad_link_datagrams", "bad_signature_frames", "forged_frame", "main", "mavlink"]

os.environ["MAVLINK20"] = "1"


def mavlink() -> Any:
    """The pymavlink MAVLink 2 ``ardupilotmega`` dialect module."""
    from pymavlink.dialects.v20 import ardupilotmega

    return ardupilotmega


def forged_frame(
    timestamp: int, key: bytes | None = None, sysid: int = 1, link_id: int = 0
) -> bytes:
    """A HEARTBEAT from ``sysid`` (component 1) signed with ``key`` (random: a forgery)."""
    m = mavlink()
    mav = m.MAVLink(None, srcSystem=sysid, srcComponent=1)
    setup_signing(mav, key or os.urandom(32), link_id=link_id, timestamp=timestamp)
    msg = mav.heartbeat_encode(m.MAV_TYPE_SURFACE_BOAT, m.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4, 3)
    return bytes(msg.pack(mav))


def bad_signature_frames(n: int, sysid: int = 1) -> list[bytes]:
    """``n`` GLOBAL_POSITION_INT frames from ``sysid`` signed with a random key."""
    m = mavlink()
    mav = m.MAVLink(None, srcSystem=sysid, srcComponent=1)
    setup_signing(mav, os.urandom(32))
    return [
        bytes(mav.global_position_int_encode(i, 340728000, -1182608000, 0, 0, 0, 0, 0, 0).pack(mav))
        for i in range(n)
    ]


def bad_link_datagrams(n: int) -> list[bytes]:
    """``n`` peer-link datagrams with a valid header and length and a random tag (forged)."""
    return [MAGIC + bytes([VERSION, 1]) + os.urandom(PACKET_SIZE - 4) for _ in range(n)]


def _flood(
    sock: socket.socket,
    targets: Any,
    frames: Sequence[bytes],
    rate: float,
    seconds: float,
    stop: threading.Event,
) -> int:
    """Send ``frames`` cyclically to ``targets()`` at ``rate`` per second; returns how many."""
    sent = 0
    t0 = time.monotonic()
    batch = 50
    k = 0
    while not stop.is_set() and time.monotonic() - t0 < seconds:
        addrs = targets()
        for _ in range(batch):
            data = frames[k % len(frames)]
            k += 1
            for addr in addrs:
                try:
                    sock.sendto(data, addr)
                    sent += 1
                except OSError:
                    pass
        ahead = sent / rate - (time.monotonic() - t0)
        if ahead > 0:
            time.sleep(ahead)
    return sent


def main(argv: Sequence[str] | None = None) -> int:
    """Vehicle simulator + flood (see the module docstring).

    The flood runs in a forked child process (its own interpreter lock, so
    the simulator keeps its pace) that shares the vehicle's socket.
    """
    from boats.keys import load_key
    from boats.vehicle_sim import VehicleSimulator
    from hqp_caging.app.scenario import default_scenario

    p = argparse.ArgumentParser(prog="python -m tests.boats.attacktools")
    p.add_argument("--signing-key", type=Path, required=True)
    p.add_argument("--speedup", type=float, default=1.0)
    p.add_argument("--target", default="mavlink", help="'mavlink' or 'link:HOST:PORT'")
    p.add_argument("--rate", type=float, default=30000.0, help="datagrams per second")
    p.add_argument("--flood-after", type=float, default=1.0, help="wall s after the first client")
    p.add_argument("--flood-s", type=float, default=8.0, help="flood duration [s, wall]")
    args = p.parse_args(argv)
    vsim = VehicleSimulator(
        default_scenario().without_rope(),
        speedup=args.speedup,
        signing_key=load_key(args.signing_key, "--signing-key"),
        wait_for_clients=False,
        status=sys.stdout,
    )
    ep = vsim.endpoints["port"]
    sys.stdout.flush()
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the flooder
        os.close(w)
        line = os.fdopen(r).readline().strip()  # the node's MAVLink address, once connected
        if line:
            if args.target == "mavlink":
                host, port = line.rsplit(":", 1)
                sock, frames = ep.sock, bad_signature_frames(500)
            else:
                _, host, port = args.target.split(":")
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                frames = bad_link_datagrams(500)
            time.sleep(args.flood_after)
            print(json.dumps({"event": "flood", "state": "started"}), flush=True)
            dest = [(host, int(port))]
            sent = _flood(sock, lambda: dest, frames, args.rate, args.flood_s, threading.Event())
            print(json.dumps({"event": "flood", "state": "stopped", "sent": sent}), flush=True)
        os._exit(0)
    os.close(r)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        vsim.stop()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    def announce() -> None:
        while not ep.clients:
            time.sleep(0.01)
        host, port = next(iter(ep.clients))
        os.write(w, f"{host}:{port}\n".encode())
        os.close(w)

    threading.Thread(target=announce, daemon=True).start()
    try:
        vsim.run()
    finally:
        vsim.close()
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
