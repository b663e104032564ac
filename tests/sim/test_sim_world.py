"""World stepping: validation, several hulls, couplings, environment models."""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np
import pytest

from hqp_caging.errors import ConfigError
from hqp_caging.sim import (
    ElasticTether,
    Environment,
    GustyWind,
    VaryingCurrent,
    Vessel,
    World,
    get_integrator,
    wind_velocity_from,
)


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf])
def test_bad_time_step_is_a_config_error(dt: float) -> None:
    """A zero, negative or non-finite step raises ConfigError naming dt."""
    with pytest.raises(ConfigError, match="dt") as info:
        World([Vessel("a")], dt=dt)
    assert info.value.field == "dt"


def test_unknown_integrator_is_a_config_error() -> None:
    """An unknown integrator name raises ConfigError naming the field and listing the choices."""
    with pytest.raises(ConfigError, match="integrator") as info:
        World([Vessel("a")], integrator="rk45")
    assert "rk4" in str(info.value)
    with pytest.raises(ConfigError, match="integrator"):
        get_integrator("leapfrog")


def test_duplicate_vessel_names_are_rejected() -> None:
    """Two vessels with the same name raise ConfigError."""
    with pytest.raises(ConfigError, match="duplicate"):
        World([Vessel("a"), Vessel("a")])


def test_time_counts_whole_steps() -> None:
    """After 1000 steps of 0.1 s the world time is exactly 100 s (no accumulated rounding)."""
    world = World([Vessel("a")], dt=0.1)
    for _ in range(1000):
        world.step()
    assert world.t == 100.0


def test_two_hulls_step_independently_without_couplings() -> None:
    """Two hulls stepped together evolve exactly as each stepped alone."""
    a, b = Vessel("a"), Vessel("b", eta=(0.0, 20.0, 1.0))
    world = World([a, b])
    lone = Vessel("b", eta=(0.0, 20.0, 1.0))
    world_lone = World([lone])
    for v in (a, b, lone):
        v.set_actuators(0.8, 1.0, 0.2)
    a.set_actuators(1.0, -1.0, 0.0)
    for _ in range(300):
        world.step()
        world_lone.step()
    assert b.state == lone.state
    assert a.state != b.state


def test_slack_tether_leaves_the_hulls_alone() -> None:
    """The joint (coupled) integration with a slack tether gives the uncoupled trajectories."""
    coupled = [Vessel("a"), Vessel("b", eta=(0.0, 10.0, 0.5))]
    free = [Vessel("a"), Vessel("b", eta=(0.0, 10.0, 0.5))]
    w1 = World(coupled, couplings=[ElasticTether(0, 1, rest_length=50.0, stiffness=200.0)])
    w2 = World(free)
    for v in (*coupled, *free):
        v.set_actuators(0.9, 0.8, 0.1)
    for _ in range(200):
        w1.step()
        w2.step()
    for c, f in zip(coupled, free, strict=True):
        assert c.state == pytest.approx(f.state, abs=1e-12)


def test_taut_tether_tows_the_other_hull() -> None:
    """A taut tether lets one hull tow the other.

    A hull at full thrust tows a passive hull by an 18 m line from its stern to the other's
    bow: the pair settles at a common speed below 1.5 m/s (the tug now overcomes two hulls'
    drag), the line stretches by tension / k, and the tension equals the towed hull's drag.
    """
    tug = Vessel("tug", eta=(20.0, 0.0, 0.0))
    tow = Vessel("tow", eta=(0.0, 0.0, 0.0))
    tether = ElasticTether(
        0, 1, rest_length=18.0, stiffness=500.0, damping=100.0, point_j=(1.05, 0.0)
    )
    world = World([tug, tow], couplings=[tether])
    tug.set_actuators(1.0, 1.0, 0.0)
    for _ in range(1500):
        world.step()
    u_tug = tug.velocity_world()[0]
    u_tow = tow.velocity_world()[0]
    assert 0.5 < u_tug < 1.4
    assert u_tow == pytest.approx(u_tug, abs=1e-3)
    sep = math.hypot(tug.eta[0] - tow.eta[0], tug.eta[1] - tow.eta[1]) - 2 * 1.05
    assert 2.0 * tug.params.thrust_forward == pytest.approx(
        tug.params.surge_drag(u_tug) + tether.tension, rel=0.01
    )
    assert sep == pytest.approx(18.0 + tether.tension / 500.0, abs=0.01)
    assert tether.tension == pytest.approx(tow.params.surge_drag(u_tow), rel=0.01)


def test_varying_current_is_seeded_and_slow() -> None:
    """The varying current is seeded, slow, and has the stated derivative.

    The varying current is reproducible for a seed, stays near its mean with the requested
    spread, and its stated rate of change matches a finite difference.
    """
    c1 = VaryingCurrent(0.2, 0.0, sigma=0.05, seed=3)
    c2 = VaryingCurrent(0.2, 0.0, sigma=0.05, seed=3)
    ts = np.arange(0.0, 3600.0, 1.0)
    v1 = np.array([c1.sample(float(t), 0.0, 0.0)[:2] for t in ts])
    v2 = np.array([c2.sample(float(t), 0.0, 0.0)[:2] for t in ts])
    assert np.array_equal(v1, v2)
    assert v1[:, 0].mean() == pytest.approx(0.2, abs=0.03)
    assert 0.02 < v1[:, 1].std() < 0.08
    vx0, vy0, dvx, dvy = c1.sample(100.0, 0.0, 0.0)
    vx1, vy1, _, _ = c1.sample(100.001, 0.0, 0.0)
    assert dvx == pytest.approx((vx1 - vx0) / 0.001, rel=1e-3)
    assert dvy == pytest.approx((vy1 - vy0) / 0.001, rel=1e-3)


def test_gusts_have_the_requested_statistics() -> None:
    """Gusts are reproducible for a seed and have about the requested standard deviation."""
    w1 = GustyWind(5.0, 0.0, gust_sigma=1.0, gust_time_constant=5.0, seed=7)
    w2 = GustyWind(5.0, 0.0, gust_sigma=1.0, gust_time_constant=5.0, seed=7)
    xs = []
    for k in range(20000):
        w1.advance(k * 0.1, 0.1)
        w2.advance(k * 0.1, 0.1)
        a, b = w1.sample(0.0, 0.0, 0.0), w2.sample(0.0, 0.0, 0.0)
        assert a == b
        xs.append(a[0])
    x = np.array(xs)
    assert x.mean() == pytest.approx(5.0, abs=0.3)
    assert x.std() == pytest.approx(1.0, rel=0.2)


def test_wind_from_north_blows_south() -> None:
    """A wind from compass 0 deg (north) has a velocity toward -y; from 90 deg toward -x."""
    vx, vy = wind_velocity_from(5.0, 0.0)
    assert (vx, vy) == pytest.approx((0.0, -5.0), abs=1e-12)
    assert wind_velocity_from(2.0, 90.0) == pytest.approx((-2.0, 0.0), abs=1e-12)


def test_environment_defaults_to_calm() -> None:
    """Without arguments there is no current and no wind."""
    env = Environment()
    assert env.current_at(0.0, 1.0, 2.0) == (0.0, 0.0, 0.0, 0.0)
    assert env.wind_at(0.0, 1.0, 2.0) == (0.0, 0.0)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: VaryingCurrent(sigma=-1.0), "current.sigma"),
        (lambda: GustyWind(gust_time_constant=0.0), "wind.gust_time_constant"),
        (lambda: ElasticTether(0, 1, rest_length=-1.0, stiffness=1.0), "tether.rest_length"),
    ],
)
def test_invalid_environment_settings_name_the_field(
    make: Callable[[], object], field: str
) -> None:
    """Negative spread, zero gust time constant, negative tether length: ConfigError naming it."""
    with pytest.raises(ConfigError, match=re.escape(field)):
        make()
