"""Builders shared by the simulated mission and the real boats: scenario -> layers.

Nothing here imports the simulator, so the on-board node (``boats.node``)
builds its supervisor, merger and low-level loop exactly as the simulator's
mission runner does, without loading it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hqp_caging.app.scenario import ControllerConfig, Scenario, guidance_setup
from hqp_caging.control.lowlevel import LowLevelConfig
from hqp_caging.control.merger import Merger
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.hull import STERN_ATTACHMENT
from hqp_caging.mission.supervisor import Supervisor
from hqp_caging.mission.supervisor.planning import INLINE, PlanRunner

__all__ = [
    "HOLD_ABORT_S",
    "MERGERS",
    "build_merger",
    "build_supervisor",
    "lowlevel_config",
    "mission_seeds",
]

#: A vessel holding (peer lost) for this long ends the mission [s].
HOLD_ABORT_S = 30.0


def _nsb(config: ControllerConfig, solver: str) -> Merger:
    from hqp_caging.control.nsb import NSBMerger

    return NSBMerger()


def _hqp(config: ControllerConfig, solver: str) -> Merger:
    from hqp_caging.control.hqp import HQPMerger

    return HQPMerger(
        backend=solver,
        polygon_sides=config.polygon_sides,
        speed_model=config.speed_model,
    )


#: Merger factories by controller name; each takes the scenario's
#: ``[controller]`` section (its merger-specific options) and the HQP backend.
MERGERS: dict[str, Callable[[ControllerConfig, str], Merger]] = {"nsb": _nsb, "hqp": _hqp}


def build_merger(
    config: ControllerConfig, controller: str | None = None, solver: str | None = None
) -> Merger:
    """The merger of the scenario's ``[controller]`` section ``config``.

    Args:
        config: the section (kind, HQP backend, the HQP's speed polygon).
        controller: ``"nsb"`` or ``"hqp"`` instead of ``config.kind``.
        solver: the HQP backend instead of ``config.solver``.

    Raises:
        ConfigError: for an unknown controller or solver.
    """
    kind = config.kind if controller is None else controller
    factory = MERGERS.get(kind)
    if factory is None:
        raise ConfigError("controller.kind", kind, f"must be one of {sorted(MERGERS)}")
    return factory(config, config.solver if solver is None else solver)


def build_supervisor(scenario: Scenario, role: str, planner: PlanRunner = INLINE) -> Supervisor:
    """Vessel ``role``'s supervisor for ``scenario`` (the simulator and the boats share it).

    ``planner`` runs planned guidance's path requests (default: in the tick).
    """
    sc = scenario.controller
    return Supervisor(
        role=role,  # type: ignore[arg-type]
        goal=scenario.local(scenario.goal),
        config=scenario.supervisor,
        gains=scenario.gains,
        v_max=sc.v_max,
        caging=scenario.rope.enabled,
        rope_length_m=scenario.rope.length_m,
        stern_offset_m=-STERN_ATTACHMENT[0],
        guidance=guidance_setup(scenario),
        planner=planner,
    )


def lowlevel_config(scenario: Scenario) -> LowLevelConfig:
    """The low-level loop's configuration for ``scenario``.

    A boat asked to creep (below ``mission.stop_speed_mps``) idles instead of
    pirouetting on the spot: an under-actuated hull that spins in place wraps
    the rope around itself.
    """
    return LowLevelConfig(stop_speed=scenario.mission.stop_speed_mps)


def mission_seeds(
    seed: int,
) -> tuple[np.random.SeedSequence, np.random.SeedSequence, np.random.SeedSequence]:
    """The (simulator, link, target) seed sequences of a run with ``seed``."""
    sim_seed, link_seed, target_seed = np.random.SeedSequence(seed).spawn(3)
    return sim_seed, link_seed, target_seed
