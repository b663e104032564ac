"""Real-time factor of the simulator: two boats, sensors, estimators, low-level loops.

Runs 600 simulated seconds (default) of two QBoat-I hulls with everything the
mission will run around them: GPS 2 Hz, compass 5 Hz, IMU 100 Hz, estimator
and low-level controller 10 Hz, a scripted 1 Hz "merger" layer that sends
velocity commands, a varying current and gusty wind, and every layer's time
series recorded. Prints the real-time factor (simulated time / elapsed time)
for wall-clock time and for the process's CPU time (the honest per-core
figure on a shared machine), best and median of several repeats, and with
``--profile`` the share of each layer.

Usage::

    PYTHONPATH=. python experiments/sim_realtime.py            # default step 0.1 s
    PYTHONPATH=. python experiments/sim_realtime.py --dt 0.05 0.02 0.01 --repeats 3
    PYTHONPATH=. python experiments/sim_realtime.py --profile

This is a benchmark, not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Sequence

from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.sim import Environment, GustyWind, Priority, Simulation, VaryingCurrent


def build(
    dt: float, *, perfect: bool = False, calm: bool = False, profile: bool = False, seed: int = 0
) -> Simulation:
    """Two boats 10 m apart with sensors, estimators, controllers and a scripted 1 Hz layer."""
    env = (
        Environment()
        if calm
        else Environment(
            current=VaryingCurrent(0.05, 0.03, sigma=0.02, seed=seed),
            wind=GustyWind(1.5, -1.0, gust_sigma=0.5, seed=seed + 1),
        )
    )
    sim = Simulation(dt=dt, environment=env, seed=seed, profile=profile)
    port = sim.add_boat(
        "port",
        (0.0, 0.0, math.pi / 2),
        perfect_state=perfect,
        controller=LowLevelController.factory(),
    )
    stbd = sim.add_boat(
        "starboard",
        (10.0, 0.0, math.pi / 2),
        perfect_state=perfect,
        controller=LowLevelController.factory(),
    )

    def merger(t: float) -> tuple[float, float, float, float, float]:
        # advance north, weave every 40 s, slow down and speed up
        heading = math.pi / 2 + 0.6 * math.sin(2.0 * math.pi * t / 80.0)
        speed = 0.8 + 0.5 * math.sin(2.0 * math.pi * t / 150.0)
        vx, vy = speed * math.cos(heading), speed * math.sin(heading)
        for boat in (port, stbd):
            est = boat.estimate
            # a little formation keeping on the estimates, as a merger would
            gap = (stbd.estimate.x - port.estimate.x) - 10.0
            push = 0.05 * gap if boat is port else -0.05 * gap
            boat.command(t, vx + push, vy)
            _ = est.stale
        return t, vx, vy, port.estimate.x, stbd.estimate.x

    sim.add_layer(
        "merger",
        1.0,
        merger,
        columns=("t", "vx", "vy", "x_port", "x_starboard"),
        priority=Priority.MISSION,
    )
    return sim


def measure(
    dt: float, duration: float, repeats: int, perfect: bool, calm: bool
) -> tuple[list[float], list[float]]:
    """Wall and CPU real-time factors of ``repeats`` fresh runs."""
    walls: list[float] = []
    cpus: list[float] = []
    for k in range(repeats):
        sim = build(dt, perfect=perfect, calm=calm, seed=k)
        w0, c0 = time.perf_counter(), time.process_time()
        sim.run(duration)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        walls.append(duration / wall)
        cpus.append(duration / cpu)
    return walls, cpus


def profile(dt: float, duration: float) -> None:
    """Per-layer wall time of one run (timing every call adds overhead)."""
    sim = build(dt, profile=True)
    w0 = time.perf_counter()
    sim.run(duration)
    wall = time.perf_counter() - w0
    stats = sim.scheduler.stats()
    total = sum(s.seconds for s in stats)
    print(f"\nprofile, dt = {dt} s, {duration:.0f} s simulated, {wall:.3f} s wall (with timers)")
    print(f"{'layer':24s} {'calls':>8s} {'seconds':>8s} {'us/call':>8s} {'share':>6s}")
    for s in sorted(stats, key=lambda s: -s.seconds):
        per = 1e6 * s.seconds / max(s.calls, 1)
        print(f"{s.name:24s} {s.calls:8d} {s.seconds:8.3f} {per:8.2f} {s.seconds / total:6.1%}")
    print(f"{'scheduler and glue':24s} {'':8s} {wall - total:8.3f}")


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dt", type=float, nargs="+", default=[0.1], help="dynamics steps [s]")
    parser.add_argument("--duration", type=float, default=600.0, help="simulated time [s]")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--perfect", action="store_true", help="no sensors/estimators")
    parser.add_argument("--calm", action="store_true", help="no current, no wind")
    parser.add_argument("--profile", action="store_true", help="per-layer breakdown")
    args = parser.parse_args(argv)
    what = "perfect state" if args.perfect else "sensors + estimators"
    where = "calm water" if args.calm else "current + gusty wind"
    print(
        f"two boats, {what}, {where}, low-level 10 Hz, merger 1 Hz, RK4, "
        f"{args.duration:.0f} s simulated, {args.repeats} repeats"
    )
    print(
        f"{'dt [s]':>7s} {'RT wall best':>13s} {'median':>8s} {'RT CPU best':>12s} {'median':>8s}"
    )
    for dt in args.dt:
        walls, cpus = measure(dt, args.duration, args.repeats, args.perfect, args.calm)
        print(
            f"{dt:7.3f} {max(walls):12.0f}x {statistics.median(walls):7.0f}x "
            f"{max(cpus):11.0f}x {statistics.median(cpus):7.0f}x"
        )
    if args.profile:
        profile(args.dt[0], args.duration)


if __name__ == "__main__":
    main()
