"""Small helpers shared by the simulator tests (not a test module)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.control.lowlevel import LowLevelConfig, LowLevelController
from hqp_caging.sim import Environment, Simulation, Vessel, World
from hqp_caging.sim.scheduler import Priority

#: Velocity command as a function of time: t [s] -> (vx, vy) [m/s].
CommandFn = Callable[[float], tuple[float, float]]


def run_open_loop(
    port: float,
    starboard: float,
    rudder: float,
    duration: float,
    *,
    eta: Sequence[float] = (0.0, 0.0, 0.0),
    nu: Sequence[float] = (0.0, 0.0, 0.0),
    environment: Environment | None = None,
    dt: float = 0.1,
) -> Vessel:
    """One hull with held actuator commands for ``duration`` [s]; returns the vessel."""
    vessel = Vessel("hull", eta=eta, nu=nu)
    world = World([vessel], environment, dt=dt)
    vessel.set_actuators(port, starboard, rudder)
    for _ in range(round(duration / dt)):
        world.step()
    return vessel


def run_closed_loop(
    command: CommandFn,
    duration: float,
    *,
    eta: Sequence[float] = (0.0, 0.0, 0.0),
    nu: Sequence[float] = (0.0, 0.0, 0.0),
    perfect_state: bool = True,
    controller: LowLevelConfig | None = None,
    environment: Environment | None = None,
    seed: int = 0,
) -> Simulation:
    """One boat with its low-level controller, fed ``command`` by a 1 Hz layer."""
    sim = Simulation(environment=environment, seed=seed)
    boat = sim.add_boat(
        "boat",
        eta,
        nu=nu,
        perfect_state=perfect_state,
        controller=LowLevelController.factory(controller),
    )

    def merger(t: float) -> tuple[float, float, float]:
        vx, vy = command(t)
        boat.command(t, vx, vy)
        return t, vx, vy

    sim.add_layer("merger", 1.0, merger, columns=("t", "vx", "vy"), priority=Priority.MISSION)
    sim.run(duration)
    return sim


def heading_error_deg(psi: FloatArray, target: float) -> FloatArray:
    """Wrapped heading error target - psi [deg] for an array of headings [rad]."""
    out: FloatArray = np.degrees(np.array([math.remainder(target - p, 2.0 * math.pi) for p in psi]))
    return out


def settling_time(t: FloatArray, error: FloatArray, band: float) -> float:
    """First time after which |error| stays within ``band`` [s] (inf if never)."""
    outside = np.nonzero(np.abs(error) > band)[0]
    if outside.size == 0:
        return float(t[0])
    if outside[-1] + 1 >= t.size:
        return math.inf
    return float(t[outside[-1] + 1])
