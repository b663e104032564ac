"""Two boats wired together: external mission layer, estimates, couplings, recording."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.errors import ConfigError
from hqp_caging.sim import ElasticTether, Priority, Simulation


def test_two_boats_follow_an_external_one_hertz_layer() -> None:
    """Two boats follow an external 1 Hz mission layer.

    A mission layer registered from outside at 1 Hz reads both estimates and commands both
    boats; each boat's own layers run at their Figure 7 rates; both boats end heading north.
    """
    sim = Simulation(seed=3)
    port = sim.add_boat("port", (0.0, 0.0, 0.0), controller=LowLevelController.factory())
    stbd = sim.add_boat("starboard", (10.0, 0.0, 0.0), controller=LowLevelController.factory())
    seen: list[tuple[float, bool, bool]] = []

    def mission(t: float) -> tuple[float, float, float]:
        seen.append((t, port.estimate.stale, stbd.estimate.stale))
        port.command(t, 0.0, 1.0)
        stbd.command(t, 0.0, 1.0)
        return t, port.estimate.x, stbd.estimate.x

    sim.add_layer("mission", 1.0, mission, columns=("t", "x_p", "x_s"), priority=Priority.MISSION)
    sim.run(60.0)
    assert len(sim.series("mission")) == 60
    assert len(sim.series("port.lowlevel")) == 600
    assert len(sim.series("port.estimator")) == 600
    assert len(sim.series("port.gps")) == 121
    assert len(sim.series("port.compass")) == 301
    assert len(sim.series("starboard.imu")) == 6001
    for boat in (port, stbd):
        assert math.degrees(boat.vessel.eta[2]) == pytest.approx(90.0, abs=5.0)
        assert boat.vessel.eta[1] > 30.0
    assert seen[0][1]  # at t = 0 no fix has arrived yet (0.2 s latency)
    assert not any(p or s for _, p, s in seen[1:])


def test_runs_are_reproducible() -> None:
    """Same seed, same commands: identical truth trajectories and estimates."""

    def run() -> tuple[np.ndarray, np.ndarray]:
        sim = Simulation(seed=11)
        boat = sim.add_boat("a", (0.0, 0.0, 0.3), controller=LowLevelController.factory())
        sim.add_layer("m", 1.0, lambda t: (t,) if boat.command(t, 1.0, 0.5) else None)
        sim.run(30.0)
        return sim.series("a.truth").array(), sim.series("a.estimator").array()

    (a1, e1), (a2, e2) = run(), run()
    assert np.array_equal(a1, a2)
    assert np.array_equal(e1, e2)


def test_boats_pulled_by_a_tether_through_the_simulation() -> None:
    """A tether coupling acts during a scheduled two-boat run.

    A tether added as a coupling acts during a scheduled run: the boat commanded to stop is
    towed along at the leader's speed, and the leader needs more thrust than alone (its
    motor command for 1 m/s alone would be about 0.68).
    """
    sim = Simulation()
    lead = sim.add_boat(
        "lead", (15.0, 0.0, 0.0), perfect_state=True, controller=LowLevelController.factory()
    )
    towed = sim.add_boat(
        "towed", (0.0, 0.0, 0.0), perfect_state=True, controller=LowLevelController.factory()
    )
    sim.add_coupling(ElasticTether(0, 1, rest_length=12.0, stiffness=300.0, damping=50.0))
    sim.add_layer(
        "m", 1.0, lambda t: (t,) if lead.command(t, 1.0, 0.0) and towed.command(t, 0, 0) else None
    )
    sim.run(60.0)
    assert towed.vessel.velocity_world()[0] == pytest.approx(
        lead.vessel.velocity_world()[0], abs=0.05
    )
    assert towed.vessel.eta[0] > 30.0
    assert lead.vessel.command.port > 0.85


def test_duplicate_boat_names_are_rejected() -> None:
    """Adding two boats with the same name raises ConfigError."""
    sim = Simulation()
    sim.add_boat("a", controller=LowLevelController.factory())
    with pytest.raises(ConfigError, match="duplicate"):
        sim.add_boat("a", controller=LowLevelController.factory())


def test_control_rate_must_fit_the_dynamics_step() -> None:
    """A 3 Hz controller on a 0.1 s dynamics step is rejected naming the layer's rate."""
    sim = Simulation(control_rate_hz=3.0)
    with pytest.raises(ConfigError, match=r"lowlevel\.rate_hz"):
        sim.add_boat("a", controller=LowLevelController.factory())
