"""What the mission layers cost on top of the simulator, measured in one process.

Runs the default mission (its scenario, controller and solver, as
``hqp-caging run`` does) and then the same world with a scripted 1 Hz command
in place of the supervisors and mergers: the same rope, floating object,
active target, sensors, estimators, low-level loops, peer link (each boat
still broadcasts its state and drains its inbox), capture monitor and
recording, for the same simulated time. Prints

* ``mission_over_sim``: mission loop wall time / simulator-only wall time
  (1.0 would mean the supervisors and mergers cost nothing), the best of
  ``--repeats`` alternating runs of each (the least disturbed by other load);
* ``tick_us``: median of one supervisor + merger tick (the mission's
  ``tick_us``), and ``merge_us``: median of the merge call alone (task
  evaluation and merger), ``supervisor_us``: median of the supervisor's step
  (its plan, with the task objects it builds);
* both loops' wall times and real-time factors;
* ``cpu_mission_over_sim``: the same ratio on the loops' CPU times
  (``time.process_time``, the best of the repeats): on a shared machine the
  wall times also count the time the process waits for a core, which moves
  with the other load; the CPU times do not (the caches' share remains).

Every number is a ratio or a median from this one process; absolute times
depend on the machine and its load.

Usage::

    PYTHONPATH=. python experiments/mission_overhead.py [--json FILE] [--repeats 3]
    PYTHONPATH=. python experiments/mission_overhead.py --controller nsb

This is a benchmark, not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

from hqp_caging.app import runner
from hqp_caging.app.builders import lowlevel_config, mission_seeds
from hqp_caging.app.runner import ObjectRig, run_mission, scenario_environment
from hqp_caging.app.scenario import Scenario, default_scenario
from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.interfaces.geometry import compass_deg_to_yaw
from hqp_caging.interfaces.peer import PeerMessage
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.supervisor import Supervisor
from hqp_caging.sim.link import SimLink
from hqp_caging.sim.scheduler import Priority
from hqp_caging.sim.sensors import CompassConfig, GpsConfig
from hqp_caging.sim.simulation import Boat, Simulation


@dataclass(frozen=True)
class Overhead:
    """One measurement (see module docstring)."""

    controller: str
    solver: str
    sim_time_s: float
    mission_wall_s: float
    sim_only_wall_s: float
    mission_over_sim: float
    ratios: tuple[float, ...]
    tick_us: float
    merge_us: float
    supervisor_us: float
    mission_realtime_factor: float
    sim_only_realtime_factor: float
    mission_cpu_s: float = math.nan
    sim_only_cpu_s: float = math.nan
    cpu_mission_over_sim: float = math.nan
    cpu_ratios: tuple[float, ...] = ()


def scripted_world(
    scenario: Scenario, seed: int, duration: float, cpu: list[float] | None = None
) -> float:
    """Run the mission's world for ``duration`` [s] with a scripted 1 Hz command.

    Returns the loop's wall time [s] (the same loop as :func:`run_mission`:
    1 s chunks of simulated time); its CPU time [s] is appended to ``cpu``.
    """
    mc = scenario.mission
    sim_seed, link_seed, target_seed = mission_seeds(seed)
    sim = Simulation(
        dt=mc.dt,
        environment=scenario_environment(scenario, seed),
        seed=int(sim_seed.generate_state(1)[0]),
        control_rate_hz=mc.control_rate_hz,
        estimator_rate_hz=mc.control_rate_hz,
    )
    sens = scenario.sensors
    gps = GpsConfig(
        sigma=sens.gps_noise_m, latency=sens.gps_latency_s, dropout_probability=sens.gps_dropout
    )
    compass = CompassConfig(sigma_deg=sens.compass_noise_deg)
    lk = scenario.link
    link = SimLink(
        lk.latency_s, lk.jitter_s, lk.loss, lk.silence_after_s, lk.silent_vessel, link_seed
    )
    goal = scenario.local(scenario.goal)
    target = scenario.local(scenario.target)
    boats: dict[str, Boat] = {}
    for role, pose in (("port", scenario.port), ("starboard", scenario.starboard)):
        x, y = scenario.local(pose)
        boats[role] = sim.add_boat(
            role,
            (x, y, compass_deg_to_yaw(pose.heading_deg)),
            gps=gps,
            compass=compass,
            controller=LowLevelController.factory(lowlevel_config(scenario)),
        )
    heard: list[tuple[float, float, float]] = []

    def hear(x: float, y: float, t: float) -> None:
        heard.append((x, y, t))

    if scenario.rope.enabled:
        ObjectRig(scenario, sim, target, target_seed, hear)
    seqs = {"port": 0, "starboard": 0}

    def broadcast(role: str, t: float) -> None:
        est = boats[role].estimate
        seqs[role] += 1
        link.send(
            t,
            PeerMessage(
                sender=role,
                seq=seqs[role],
                stamp=t,
                position=(est.x, est.y),
                velocity=(est.vx, est.vy),
                heading=est.psi,
                phase=Phase.APPROACH,
                ready=not est.stale,
                attempt=0,
            ),
        )

    def drain(role: str, t: float) -> None:
        link.receive(role, t)

    def command(t: float) -> tuple[float, float, float]:
        # Head for the target, then the goal, at a moderate speed, keeping the gap.
        port, stbd = boats["port"].estimate, boats["starboard"].estimate
        bx, by = 0.5 * (port.x + stbd.x), 0.5 * (port.y + stbd.y)
        aim = target if t < 0.4 * duration else goal
        heading = math.atan2(aim[1] - by, aim[0] - bx)
        vx, vy = 0.8 * math.cos(heading), 0.8 * math.sin(heading)
        gap = math.hypot(stbd.x - port.x, stbd.y - port.y) - 10.0
        nx, ny = math.sin(heading), -math.cos(heading)  # starboard side of the heading
        boats["port"].command(t, vx + 0.05 * gap * nx, vy + 0.05 * gap * ny)
        boats["starboard"].command(t, vx - 0.05 * gap * nx, vy - 0.05 * gap * ny)
        return t, vx, vy

    for role in boats:
        sim.add_layer(
            f"{role}.link_rx", 10.0, partial(drain, role), priority=Priority.PEER, record=False
        )
        sim.add_layer(
            f"{role}.link_tx",
            lk.rate_hz,
            partial(broadcast, role),
            priority=Priority.PEER,
            record=False,
        )
    sim.add_layer(
        "command",
        mc.merger_rate_hz,
        command,
        columns=("t", "vx", "vy"),
        priority=Priority.MISSION,
    )
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    while sim.t < duration - 1e-9:
        sim.run(min(1.0, duration - sim.t))
    if cpu is not None:
        cpu.append(time.process_time() - cpu0)
    return time.perf_counter() - wall0


def measure(controller: str | None = None, seed: int = 0, repeats: int = 3) -> Overhead:
    """Mission and scripted world, ``repeats`` times alternately, for the same simulated time.

    Wall times are the best of the repeats; tick medians are the last mission's.
    """
    scenario = default_scenario()
    steps: list[float] = []
    original = Supervisor.step

    def timed(self: Supervisor, belief: object) -> object:
        t0 = time.perf_counter()
        out = original(self, belief)  # type: ignore[arg-type]
        steps.append((time.perf_counter() - t0) * 1e6)
        return out

    loop = runner._run_loop
    cpus: list[float] = []

    def timed_loop(*args: Any) -> Any:
        cpu0 = time.process_time()
        try:
            return loop(*args)
        finally:
            cpus.append(time.process_time() - cpu0)

    walls: list[float] = []
    sim_walls: list[float] = []
    sim_cpus: list[float] = []
    for _ in range(repeats):
        steps.clear()
        Supervisor.step = timed  # type: ignore[assignment,method-assign]
        runner._run_loop = timed_loop  # type: ignore[assignment]
        try:
            result = run_mission(scenario, controller=controller, seed=seed, progress=None)
        finally:
            Supervisor.step = original  # type: ignore[method-assign]
            runner._run_loop = loop
        s = result.summary
        duration = float(s.duration_s)
        walls.append(float(s.wall_s))
        sim_walls.append(scripted_world(scenario, seed, duration, sim_cpus))
    mission_wall, sim_wall = min(walls), min(sim_walls)
    merges = [r.merge_us for r in result.ticks if not math.isnan(r.merge_us)]
    return Overhead(
        controller=str(s.controller),
        solver=str(s.solver),
        sim_time_s=duration,
        mission_wall_s=mission_wall,
        sim_only_wall_s=sim_wall,
        mission_over_sim=mission_wall / sim_wall,
        ratios=tuple(w / x for w, x in zip(walls, sim_walls, strict=True)),
        tick_us=float(s.tick_us),
        merge_us=statistics.median(merges) if merges else math.nan,
        supervisor_us=statistics.median(steps) if steps else math.nan,
        mission_realtime_factor=duration / mission_wall,
        sim_only_realtime_factor=duration / sim_wall,
        mission_cpu_s=min(cpus),
        sim_only_cpu_s=min(sim_cpus),
        cpu_mission_over_sim=min(cpus) / min(sim_cpus),
        cpu_ratios=tuple(c / x for c, x in zip(cpus, sim_cpus, strict=True)),
    )


def main() -> None:
    """Print the measurement (and write it as JSON with ``--json``)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--json", type=Path, default=None, help="write the numbers to FILE")
    parser.add_argument("--controller", choices=("nsb", "hqp"), default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs of each")
    args = parser.parse_args()
    m = measure(args.controller, args.seed, max(1, args.repeats))
    label = m.controller + (f"/{m.solver}" if m.controller == "hqp" else "")
    print(f"default mission ({label}), {m.sim_time_s:.0f} s simulated, seed {args.seed}")
    print(
        f"mission loop {m.mission_wall_s:.2f} s ({m.mission_realtime_factor:.0f}x real time), "
        f"simulator only {m.sim_only_wall_s:.2f} s ({m.sim_only_realtime_factor:.0f}x)"
    )
    each = ", ".join(f"{r:.2f}" for r in m.ratios)
    print(f"mission_over_sim = {m.mission_over_sim:.2f} (best walls; per repeat: {each})")
    each_cpu = ", ".join(f"{r:.2f}" for r in m.cpu_ratios)
    print(
        f"cpu_mission_over_sim = {m.cpu_mission_over_sim:.2f} (best CPU times "
        f"{m.mission_cpu_s:.2f} / {m.sim_only_cpu_s:.2f} s; per repeat: {each_cpu})"
    )
    print(
        f"tick (supervisor + merger) median {m.tick_us:.0f} us: supervisor step "
        f"{m.supervisor_us:.0f} us, merge {m.merge_us:.0f} us"
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(asdict(m), indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
