"""Floating object: drag, drift, contact with a hull, and the active target's reports."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.errors import ConfigError
from hqp_caging.sim import ConstantCurrent, ConstantWind, Environment, Simulation, Vessel, World
from hqp_caging.sim.floating_object import (
    ActiveTarget,
    ActiveTargetConfig,
    HullShape,
    ObjectConfig,
    ObjectCoupling,
    TargetFix,
    free_drift,
    hull_contact,
    object_drag,
)

DT = 0.1


def test_default_object_floats_2_cm_deep_with_the_stated_drag() -> None:
    obj = ObjectConfig()
    assert obj.effective_draft == pytest.approx(10.0 / (998.0 * math.pi * 0.16), rel=1e-12)
    assert obj.effective_draft == pytest.approx(0.020, abs=1e-3)
    assert obj.water_drag == pytest.approx(9.0, rel=0.01)
    assert obj.effective_mass == pytest.approx(15.0)
    assert obj.damping == pytest.approx(math.sqrt(2000.0 * 15.0))


def test_drag_jacobian_matches_finite_differences() -> None:
    obj = ObjectConfig()
    cur, wind = (0.2, -0.1), (3.0, 4.0)
    v = (0.4, 0.7)
    fx, fy, dxx, dxy, dyy = object_drag(obj, *v, cur, wind)
    eps = 1e-7
    fxp, fyp, *_ = object_drag(obj, v[0] + eps, v[1], cur, wind)
    fxq, fyq, *_ = object_drag(obj, v[0], v[1] + eps, cur, wind)
    num = -np.array([[fxp - fx, fxq - fx], [fyp - fy, fyq - fy]]) / eps
    np.testing.assert_allclose(num, [[dxx, dxy], [dxy, dyy]], rtol=1e-5, atol=1e-6)
    assert dxx > 0.0
    assert dxx * dyy - dxy * dxy > 0.0


def _drift(env: Environment, seconds: float = 60.0) -> ObjectCoupling:
    world = World([Vessel("far", eta=(500.0, 500.0, 0.0))], env, dt=DT)
    obj = ObjectCoupling(world, ObjectConfig(), (0.0, 0.0), velocity=(0.0, 0.0))
    world.add_coupling(obj)
    for _ in range(round(seconds / DT)):
        world.step()
    return obj


def test_object_drifts_with_the_current() -> None:
    # still air holds it back a little: c_a |v|^2 = 2.7e-4 N needs |w| ~ 1.3 mm/s
    # through the water (slow to settle: quadratic drag, time constant ~80 s at 1 cm/s)
    obj = _drift(Environment(current=ConstantCurrent(0.1, -0.05)), seconds=600.0)
    assert obj.velocity == pytest.approx((0.1, -0.05), abs=3e-3)
    assert math.hypot(*obj.velocity) < math.hypot(0.1, -0.05)


def test_object_makes_leeway_downwind() -> None:
    obj = _drift(Environment(current=ConstantCurrent(0.0, 0.05), wind=ConstantWind(0.0, 5.0)))
    cfg = obj.config
    vx, vy = obj.velocity
    assert vx == pytest.approx(0.0, abs=1e-9)
    # balance: c_w (|w| + w0) w = c_a (|v_a| + w0) v_a, w = v - current, v_a = wind - v
    w = vy - 0.05
    water = cfg.water_drag * (abs(w) + cfg.drag_floor_speed) * w
    air = cfg.air_drag * (abs(5.0 - vy) + cfg.drag_floor_speed) * (5.0 - vy)
    assert water == pytest.approx(air, rel=1e-3)
    assert 0.2 < w < 0.4  # the default float is light and catches the wind


def test_free_drift_is_where_the_simulated_object_settles() -> None:
    """A cross wind (5 m/s east) over a current (0.05 m/s north): the object simulated for
    10 min drifts at :func:`free_drift`'s velocity, the drags balanced there."""
    current, wind = (0.0, 0.05), (5.0, 0.0)
    cfg = ObjectConfig()
    v = free_drift(cfg, current, wind)
    fx, fy, *_ = object_drag(cfg, v[0], v[1], current, wind)
    assert math.hypot(fx, fy) < 1e-9
    obj = _drift(Environment(current=ConstantCurrent(*current), wind=ConstantWind(*wind)), 600.0)
    assert obj.velocity == pytest.approx(v, abs=3e-3)
    assert v[0] > 0.2  # downwind, far more than the current
    assert free_drift(cfg, current, (0.0, 0.0)) == pytest.approx(current, abs=2e-3)


def test_hull_contact_geometry_of_a_capsule() -> None:
    shape = HullShape(0.7, 0.35)
    # hull at (10, 0) heading north; a disk of radius 0.4 east of it, abeam
    state = [10.0, 0.0, math.pi / 2, 1.0, 0.0, 0.5]
    c = hull_contact(10.8, 0.2, 0.4, state, shape)
    assert c.gap == pytest.approx(0.8 - 0.35 - 0.4)
    assert (c.nx, c.ny) == pytest.approx((1.0, 0.0))
    # body point: starboard side (y < 0), x = 0.2 forward
    assert (c.px, c.py) == pytest.approx((0.2, -0.35))
    # surface velocity: surge 1 m/s north plus r x arm, arm = (0.35, 0.2) world
    assert (c.vx, c.vy) == pytest.approx((-0.5 * 0.2, 1.0 + 0.5 * 0.35))
    # beyond the bow: distance from the end of the core
    c = hull_contact(10.0, 2.0, 0.4, state, shape)
    assert c.gap == pytest.approx(2.0 - 0.7 - 0.35 - 0.4)
    assert (c.px, c.py) == pytest.approx((0.7 + 0.35, 0.0))


@pytest.mark.parametrize("offset", [0.0, 0.1, 0.5])
def test_hull_pushes_the_object_at_1p5_and_never_through(offset: float) -> None:
    sim = Simulation(dt=DT, seed=0)
    boat = sim.add_boat(
        "pusher",
        (0.0, 0.0, 0.0),
        nu=(1.5, 0.0, 0.0),
        perfect_state=True,
        controller=LowLevelController.factory(),
    )
    obj = ObjectCoupling(sim.world, ObjectConfig(), (4.0, offset))
    sim.add_coupling(obj)

    def command(t: float) -> None:
        boat.command(t, 1.5, 0.0)

    sim.add_layer("command", 1.0, command, record=False)
    shape = HullShape.of(boat.vessel.params)
    worst = math.inf
    slowest = math.inf
    for _ in range(200):
        sim.run(DT)
        c = hull_contact(*obj.position, obj.config.radius, boat.vessel.state, shape)
        worst = min(worst, c.gap)
        if obj.contact_force > 0.0:
            slowest = min(slowest, boat.vessel.velocity_world()[0])
    assert worst > -0.15  # penalty overlap below 15 cm at a 1.5 m/s impact
    assert slowest < 1.45  # the boat felt the 10 kg object
    assert obj.position[0] > 4.0 + 2.0  # pushed ahead
    if offset == 0.0:  # dead ahead: carried on the bow
        assert obj.position[0] > boat.vessel.eta[0] + 1.05
    else:  # off-centre: slid around the bow, never through the hull
        assert abs(obj.position[1]) > 0.35 + 0.4 - 0.15


def test_active_target_reports_at_its_rate_with_seeded_noise_and_latency() -> None:
    truth = [3.0, 4.0]
    cfg = ActiveTargetConfig(rate_hz=2.0, sigma=0.5, latency=0.3)
    a = ActiveTarget(lambda: (truth[0], truth[1]), cfg, seed=7)
    b = ActiveTarget(lambda: (truth[0], truth[1]), cfg, seed=7)
    fixes_a: list[TargetFix] = []
    fixes_b: list[TargetFix] = []
    for k in range(2001):
        t = k * 0.1
        fa = a.step(t)
        fb = b.step(t)
        if fa is not None:
            fixes_a.append(fa)
        if fb is not None:
            fixes_b.append(fb)
    assert fixes_a == fixes_b  # seeded
    assert a.sent == 401  # 2 Hz over 200 s, first at t = 0
    assert len(fixes_a) == 401 - 1  # the last one is still in flight
    assert all(f.t_avail == pytest.approx(f.t + 0.3) for f in fixes_a)
    xs = np.array([f.x for f in fixes_a])
    assert xs.mean() == pytest.approx(3.0, abs=0.1)
    assert xs.std() == pytest.approx(0.5, rel=0.15)
    other = ActiveTarget(lambda: (3.0, 4.0), cfg, seed=8)
    same = ActiveTarget(lambda: (3.0, 4.0), cfg, seed=7)
    assert other(0.0) != same(0.0)


def test_active_target_poll_returns_each_report_once_after_the_latency() -> None:
    target = ActiveTarget(lambda: (1.0, 2.0), ActiveTargetConfig(sigma=0.0, latency=0.5), seed=0)
    assert target(10.0) == (10.0, 1.0, 2.0, 1.0)
    assert target.poll(10.2) is None
    fix = target.poll(10.5)
    assert fix == TargetFix(10.0, 10.5, 1.0, 2.0)
    assert target.poll(11.0) is None
    assert target.latest == fix


def test_active_target_drops_reports() -> None:
    cfg = ActiveTargetConfig(rate_hz=1.0, dropout_probability=0.3, latency=0.0)
    target = ActiveTarget(lambda: (0.0, 0.0), cfg, seed=1)
    rows = [target(float(t)) for t in range(1000)]
    lost = sum(1 for r in rows if r[3] == 0.0)
    assert target.dropped == lost
    assert lost == pytest.approx(300, abs=60)
    assert all(math.isnan(r[1]) for r in rows if r[3] == 0.0)


@pytest.mark.parametrize(
    ("cls", "kwargs", "field"),
    [
        (ObjectConfig, {"radius": 0.0}, "object.radius"),
        (ObjectConfig, {"mass": -1.0}, "object.mass"),
        (ObjectConfig, {"draft": 0.0}, "object.draft"),
        (ObjectConfig, {"drag_coefficient": -1.0}, "object.drag_coefficient"),
        (ObjectConfig, {"contact_stiffness": math.nan}, "object.contact_stiffness"),
        (ObjectConfig, {"contact_damping": -5.0}, "object.contact_damping"),
        (ObjectConfig, {"freeboard": math.inf}, "object.freeboard"),
        (ActiveTargetConfig, {"rate_hz": 0.0}, "target.rate_hz"),
        (ActiveTargetConfig, {"sigma": -1.0}, "target.sigma"),
        (ActiveTargetConfig, {"latency": -0.1}, "target.latency"),
        (ActiveTargetConfig, {"dropout_probability": 1.5}, "target.dropout_probability"),
    ],
)
def test_invalid_object_settings_name_the_field(
    cls: Any, kwargs: dict[str, Any], field: str
) -> None:
    with pytest.raises(ConfigError) as err:
        cls(**kwargs)
    assert err.value.field == field


def test_object_coupling_validates_its_position() -> None:
    world = World([Vessel("a")])
    with pytest.raises(ConfigError) as err:
        ObjectCoupling(world, ObjectConfig(), (math.nan, 0.0))
    assert err.value.field == "object.x"
