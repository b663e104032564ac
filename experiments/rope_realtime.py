"""Real-time factor of the simulator with the rope and the floating object.

Two QBoat-I hulls with everything the mission runs around them (GPS 2 Hz,
compass 5 Hz, IMU 100 Hz, estimator and low-level controller 10 Hz, a
scripted 1 Hz "merger" layer sending velocity commands, varying current and
gusty wind, every layer recorded), joined by the 20 m floating rope
(:class:`hqp_caging.sim.rope.RopeCoupling`, 20 segments) with the floating
object placed ahead between them, so that the rope sweeps it up and pushes it
for most of the run. Also runs the capture monitor and the active target
(1 Hz) as the mission would, and records the rope at 10 Hz.

Prints, for each configuration, the real-time factor (simulated / elapsed
time) for wall-clock and for the process's CPU time (the honest per-core
figure on a shared machine), best and median of several repeats, and what
happened physically (capture, peak tension, contact share, active-set
iterations per step). ``--no-rope`` gives the same stack without the rope; ``--attach`` compares
``rope.install()`` (held loads on the hulls, the world keeps its fast RK4
path) with ``sim.add_coupling(rope)`` (the world's joint integration).

Usage::

    PYTHONPATH=. python experiments/rope_realtime.py
    PYTHONPATH=. python experiments/rope_realtime.py --segments 10 20 40 --repeats 3
    PYTHONPATH=. python experiments/rope_realtime.py --no-rope

This is a benchmark, not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass

from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.sim import Environment, GustyWind, Priority, Simulation, VaryingCurrent
from hqp_caging.sim.capture import CaptureMonitor, cage_depth
from hqp_caging.sim.floating_object import ActiveTarget, ObjectConfig
from hqp_caging.sim.rope import RopeConfig, RopeCoupling


@dataclass
class Run:
    """One built simulation and the pieces to report on."""

    sim: Simulation
    rope: RopeCoupling | None
    monitor: CaptureMonitor
    contact_steps: list[int]


def build(segments: int | None, seed: int = 0, substeps: int = 1, hooks: bool = True) -> Run:
    """Two boats 10 m apart heading north; rope astern; the object 12 m ahead between them."""
    env = Environment(
        current=VaryingCurrent(0.05, 0.03, sigma=0.02, seed=seed),
        wind=GustyWind(1.5, -1.0, gust_sigma=0.5, seed=seed + 1),
    )
    sim = Simulation(dt=0.1, environment=env, seed=seed)
    port = sim.add_boat("port", (0.0, 0.0, math.pi / 2), controller=LowLevelController.factory())
    stbd = sim.add_boat(
        "starboard", (10.0, 0.0, math.pi / 2), controller=LowLevelController.factory()
    )
    rope: RopeCoupling | None = None
    obj = ObjectConfig()
    monitor = CaptureMonitor()
    contact_steps = [0]
    if segments is not None:
        rope = RopeCoupling(
            sim.world,
            "port",
            "starboard",
            RopeConfig(segments=segments, substeps=substeps),
            obj=obj,
            object_position=(5.0, 12.0),
        )
        if hooks:
            rope.install()  # same forces, keeps the world's fast (compiled) per-hull RK4
        else:
            sim.add_coupling(rope)
        r = rope
        sim.add_layer("rope", 10.0, r.record, columns=RopeCoupling.columns, sampling=True)
        target = ActiveTarget(lambda: r.object_position, seed=seed + 2)
        sim.add_layer("target", 1.0, target, columns=ActiveTarget.columns, sampling=True)

        def watch(t: float) -> tuple[float, float]:
            depth = cage_depth(r.object_position, obj.radius, r.nodes)
            monitor.update(t, depth)
            if r.model.contact_force > 0.0:
                contact_steps[0] += 1
            return t, depth

        sim.add_layer("capture", 1.0, watch, columns=("t", "depth"), priority=Priority.MISSION)

    def merger(t: float) -> tuple[float, float, float, float, float]:
        # advance north, weave gently, slow down and speed up
        heading = math.pi / 2 + 0.3 * math.sin(2.0 * math.pi * t / 120.0)
        speed = 0.6 + 0.3 * math.sin(2.0 * math.pi * t / 150.0)
        vx, vy = speed * math.cos(heading), speed * math.sin(heading)
        gap = (stbd.estimate.x - port.estimate.x) - 10.0
        port.command(t, vx + 0.05 * gap, vy)
        stbd.command(t, vx - 0.05 * gap, vy)
        return t, vx, vy, port.estimate.x, stbd.estimate.x

    sim.add_layer(
        "merger",
        1.0,
        merger,
        columns=("t", "vx", "vy", "x_port", "x_starboard"),
        priority=Priority.MISSION,
    )
    return Run(sim, rope, monitor, contact_steps)


def measure(
    segments: int | None, duration: float, repeats: int, substeps: int, hooks: bool
) -> tuple[list[float], list[float], Run]:
    """Wall and CPU real-time factors of ``repeats`` fresh runs; the last run."""
    walls: list[float] = []
    cpus: list[float] = []
    run: Run | None = None
    for k in range(repeats):
        run = build(segments, seed=k, substeps=substeps, hooks=hooks)
        w0, c0 = time.perf_counter(), time.process_time()
        run.sim.run(duration)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        walls.append(duration / wall)
        cpus.append(duration / cpu)
    assert run is not None
    return walls, cpus, run


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--segments", type=int, nargs="+", default=[20], help="rope segments")
    parser.add_argument("--substeps", type=int, default=1, help="rope sub-steps per step")
    parser.add_argument("--duration", type=float, default=600.0, help="simulated time [s]")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-rope", action="store_true", help="the same stack without the rope")
    parser.add_argument(
        "--attach",
        choices=("install", "coupling", "both"),
        default="both",
        help="RopeCoupling.install() (held loads) or sim.add_coupling(rope)",
    )
    args = parser.parse_args(argv)
    print(
        "two boats with sensors, estimators, low-level 10 Hz, merger 1 Hz, current + gusty wind, "
        f"RK4 dt = 0.1 s, {args.duration:.0f} s simulated, {args.repeats} repeats"
    )
    segs: list[int | None] = [None] if args.no_rope else list(args.segments)
    modes = [True, False] if args.attach == "both" else [args.attach == "install"]
    configs = [(seg, hooks) for seg in segs for hooks in (modes if seg is not None else [True])]
    print(
        f"{'rope':>24s} {'RT wall best':>13s} {'median':>8s} {'RT CPU best':>12s} {'median':>8s}"
        f"  {'captured':>8s} {'T_peak [N]':>10s} {'contact':>8s} {'iter/step':>9s}"
    )
    for seg, hooks in configs:
        walls, cpus, run = measure(seg, args.duration, args.repeats, args.substeps, hooks)
        how = "install" if hooks else "coupling"
        label = "none" if seg is None else f"{seg} segments, {how}"
        extra = ""
        if run.rope is not None:
            m = run.rope.model
            mon = run.monitor
            cap = f"{mon.t_captured:.0f} s" if mon.captured else "no"
            if mon.lost:
                cap += " lost"
            share = run.contact_steps[0] / max(1.0, args.duration)
            extra = (
                f"  {cap:>8s} {m.peak_tension:10.1f} {share:8.0%} "
                f"{m.iterations / max(1, m.steps):9.2f}"
            )
        print(
            f"{label:>24s} {max(walls):12.0f}x {statistics.median(walls):7.0f}x "
            f"{max(cpus):11.0f}x {statistics.median(cpus):7.0f}x{extra}"
        )


if __name__ == "__main__":
    main()
