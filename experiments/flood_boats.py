"""The node's loop period under a flood of bad datagrams, on the peer link and on MAVLink.

Each row runs one node (``boats.node.Node``, MAVLink driver, signed) against a
vehicle simulator at speed-up 1 that floods it (``tests/boats/attacktools.py``
as a separate process): 60-byte link datagrams with a valid header and a
wrong tag, or MAVLink frames signed with a wrong key sent from the
vehicle's own address, at the given rate, for the whole 10 s mission. It
prints the datagrams the node rejected, the largest number handled by one
receive call, and the period of the node's control-rate layer on its own
(vehicle) clock: median, 95th percentile, largest (nominal 100 ms), and why
the run ended.

Run: ``PYTHONPATH=. python experiments/flood_boats.py [--rates 0,10000,30000,60000]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from boats.config import BoatConfig, DriverConfig
from boats.keys import generate_key, link_key, load_key
from boats.link import PeerLink
from boats.mavlink_driver import MavlinkDriver
from boats.node import Node
from boats.rehearse import free_udp_port
from hqp_caging.app.scenario import default_scenario


def run(target: str, rate: float, tmp: Path) -> dict[str, Any]:
    """One node under one flood; its figures."""
    key = tmp / f"signing-{target}-{rate:g}.key"
    generate_key(key)
    scn = default_scenario().without_rope()
    scn = scn.model_copy(update={"mission": scn.mission.model_copy(update={"duration_s": 10.0})})
    listen = free_udp_port()
    tgt = "mavlink" if target == "mavlink" else f"link:127.0.0.1:{listen}"
    cmd = [sys.executable, "-m", "tests.boats.attacktools", "--signing-key", str(key)]
    cmd += ["--target", tgt, "--rate", str(max(rate, 1.0)), "--flood-after", "0.3"]
    cmd += ["--flood-s", "60" if rate > 0 else "0"]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout is not None
        ready = json.loads(proc.stdout.readline())
        drv = MavlinkDriver(
            f"udpout:127.0.0.1:{ready['ports']['port']}", DriverConfig(), load_key(key, "k")
        )
        link = PeerLink(
            "port",
            ("127.0.0.1", listen),
            ("127.0.0.1", free_udp_port()),
            link_key(b"flood" * 6 + b"xx"),
            scn.geo_origin,
        )
        node = Node("port", scn, drv, link, BoatConfig(), controller="nsb")
        batches: list[int] = []
        receive, pump = link.receive, drv._pump

        def counted_receive(t: float) -> Any:
            n0 = link.stats.received
            out = receive(t)
            batches.append(link.stats.received - n0)
            return out

        def counted_pump(timeout: float) -> int:
            n = pump(timeout)
            batches.append(n)
            return n

        link.receive = counted_receive  # type: ignore[method-assign]
        drv._pump = counted_pump  # type: ignore[method-assign]
        result = node.run()
    finally:
        proc.terminate()
        proc.communicate(timeout=20.0)
    dts = sorted(dt for _, dt in node.periods)
    rejected = sum(link.stats.rejected.values()) + drv.rejected
    return {
        "target": target,
        "rate": rate,
        "rejected": rejected,
        "max_batch": max(batches, default=0),
        "median_ms": 1e3 * statistics.median(dts),
        "p95_ms": 1e3 * dts[int(0.95 * (len(dts) - 1))],
        "max_ms": 1e3 * dts[-1],
        "periods": len(dts),
        "end": result.stop_reason,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rates", default="0,10000,30000,60000", help="datagrams per second")
    p.add_argument("--targets", default="link,mavlink")
    args = p.parse_args()
    rates = [float(x) for x in args.rates.split(",")]
    print(
        "| flood | rate [1/s] | rejected | max per call | median [ms] | p95 [ms] | max [ms] | end |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    with tempfile.TemporaryDirectory() as d:
        for target in args.targets.split(","):
            for rate in rates:
                r = run(target, rate, Path(d))
                print(
                    f"| {r['target']} | {r['rate']:.0f} | {r['rejected']} | {r['max_batch']} | "
                    f"{r['median_ms']:.1f} | {r['p95_ms']:.1f} | {r['max_ms']:.1f} | {r['end']} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
