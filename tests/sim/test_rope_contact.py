"""The floating object against the rope: pushed, never passed through; caging by two boats."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.errors import ConfigError, StateError
from hqp_caging.interfaces.hull import qboat_params
from hqp_caging.sim import Simulation
from hqp_caging.sim.capture import cage_depth
from hqp_caging.sim.floating_object import HullShape, ObjectConfig
from hqp_caging.sim.rope import RopeConfig, RopeCoupling, RopeModel, rope_layout

DT = 0.1


def _signed_clearance(rope: RopeModel) -> float:
    """Smallest distance from the object centre to the rope, minus its radius [m].

    Signed with the side of the nearest segment: negative if the centre has crossed.
    """
    z = rope.nodes
    o = np.array(rope.object_position)
    a, b = z[:-1], z[1:]
    ab = b - a
    t = np.clip(((o - a) * ab).sum(1) / (ab * ab).sum(1), 0.0, 1.0)
    q = a + t[:, None] * ab
    dist = np.hypot(*(o - q).T)
    s = int(np.argmin(dist))
    side = np.sign(ab[s, 0] * (o - a[s])[1] - ab[s, 1] * (o - a[s])[0])
    assert rope.obj is not None
    return float(side * dist[s]) - rope.obj.radius


@pytest.mark.parametrize("x_obj", [7.5, 7.0, 5.2])  # mid-segment, at a node, off-centre
@pytest.mark.parametrize("v_obj", [0.0, -1.5])  # at rest, or coming at the rope
def test_rope_moving_at_1p5_pushes_the_object_and_never_lets_it_through(
    x_obj: float, v_obj: float
) -> None:
    # ends move north at 1.5 m/s; the rope bows back; the object starts ahead of it
    v = 1.5
    rope = RopeModel(
        RopeConfig(),
        rope_layout((0.0, 0.0), (15.0, 0.0), 20.0, 20, bulge=(0.0, -1.0)),
        obj=ObjectConfig(),
        object_state=(x_obj, 2.0, 0.0, v_obj),
    )
    worst = math.inf
    for k in range(600):
        t = k * DT
        rope.step(DT, (0.0, v * t, 0.0, v), (15.0, v * t, 0.0, v))
        worst = min(worst, _signed_clearance(rope))
    # pushed along at the rope's speed, on the side it started on
    assert rope.object_velocity[1] == pytest.approx(v, abs=0.02)
    assert rope.object_position[1] > rope.nodes[:, 1].min()
    # stated tolerance: penetration below 0.1 m (k_c = 2000 N/m), never through
    assert worst > -0.1
    assert rope.contact_force > 5.0


def test_fast_rope_with_a_heavy_object_still_does_not_tunnel() -> None:
    # 3 m/s relative impact on a 40 kg object: deepest case for the penalty contact
    obj = ObjectConfig(mass=40.0, radius=0.4)
    rope = RopeModel(
        RopeConfig(),
        rope_layout((0.0, 0.0), (15.0, 0.0), 20.0, 20, bulge=(0.0, -1.0)),
        obj=obj,
        object_state=(7.5, 3.0, 0.0, -1.5),
    )
    worst = math.inf
    for k in range(400):
        t = k * DT
        rope.step(DT, (0.0, 1.5 * t, 0.0, 1.5), (15.0, 1.5 * t, 0.0, 1.5))
        worst = min(worst, _signed_clearance(rope))
    assert -obj.radius < worst < 0.0
    assert rope.object_velocity[1] == pytest.approx(1.5, abs=0.05)


def test_object_contact_reaction_reaches_the_ends_as_extra_tension() -> None:
    rope_cfg = RopeConfig()
    ends = ((0.0, 0.0, 0.0, 0.5), (15.0, 0.0, 0.0, 0.5))
    pulls = []
    for obj in (None, ObjectConfig(mass=30.0)):
        rope = RopeModel(
            rope_cfg,
            rope_layout((0.0, 0.0), (15.0, 0.0), 20.0, 20, bulge=(0.0, -1.0)),
            obj=obj,
            object_state=(7.5, 1.0, 0.0, 0.0),
        )
        for k in range(600):
            t = k * DT
            (e0, e1) = ends
            loads = rope.step(DT, (e0[0], 0.5 * t, 0.0, 0.5), (e1[0], 0.5 * t, 0.0, 0.5))
        pulls.append(-(loads.end0[1] + loads.end1[1]))
        if obj is not None:
            # the rope carries the object's drag to the ends: 1/2 rho C A v^2
            drag = obj.water_drag * (0.5 + obj.drag_floor_speed) * 0.5
            assert pulls[1] - pulls[0] == pytest.approx(drag, rel=0.1)
            assert rope.object_velocity[1] == pytest.approx(0.5, abs=1e-3)


def test_object_bounces_off_a_hull_and_pushes_it() -> None:
    shape = HullShape.of(qboat_params())
    assert (shape.half_core, shape.radius) == pytest.approx((0.7, 0.35))
    # hull at the origin heading east, moving east at 1.5 m/s; object ahead of the bow
    rope = RopeModel(
        RopeConfig(),
        rope_layout((-30.0, -30.0), (-15.0, -30.0), 20.0, 20),
        obj=ObjectConfig(),
        object_state=(3.0, 0.0, 0.0, 0.0),
    )
    worst = math.inf
    pushes = []
    for k in range(100):
        t = k * DT
        hull = [1.5 * t, 0.0, 0.0, 1.5, 0.0, 0.0]
        loads = rope.step(
            DT, (-30.0, -30.0, 0.0, 0.0), (-15.0, -30.0, 0.0, 0.0), hulls=[(hull, shape)]
        )
        gap = rope.object_position[0] - (1.5 * (t + DT) + 0.7 + 0.35 + 0.4)
        worst = min(worst, gap)
        pushes += [fx for fx, _, _, _ in loads.hulls[0]]
    assert rope.object_position[0] > 1.5 * 10.0 + 1.45 - 0.1  # ahead of the bow
    assert worst > -0.15
    assert min(pushes) < -5.0  # the object pushes back on the hull (westwards)
    assert rope.object_velocity[0] == pytest.approx(1.5, abs=0.05)


def test_two_boats_cage_the_object_and_carry_it() -> None:
    # boats 10 m apart steaming north at 0.5 m/s; the object 8 m ahead between them
    sim = Simulation(dt=DT, seed=3)
    port = sim.add_boat(
        "port", (0.0, 0.0, math.pi / 2), perfect_state=True, controller=LowLevelController.factory()
    )
    stbd = sim.add_boat(
        "starboard",
        (10.0, 0.0, math.pi / 2),
        perfect_state=True,
        controller=LowLevelController.factory(),
    )
    obj = ObjectConfig()
    rope = RopeCoupling(
        sim.world, "port", "starboard", RopeConfig(), obj=obj, object_position=(5.0, 8.0)
    )
    sim.add_coupling(rope)

    def command(t: float) -> None:
        port.command(t, 0.0, 0.5)
        stbd.command(t, 0.0, 0.5)

    sim.add_layer("command", 1.0, command, record=False)
    depths = []
    for _ in range(90):
        sim.run(1.0)
        depths.append(cage_depth(rope.object_position, obj.radius, rope.nodes))
    assert depths[0] < 0.0  # ahead of the boats at first
    assert depths[-1] > 2.0  # then deep in the bight
    assert all(d >= 0.0 for d in depths[30:])  # and kept there
    assert rope.object_velocity[1] == pytest.approx(port.vessel.velocity_world()[1], abs=0.05)
    assert rope.object_position[1] > 20.0


def _caging_sim(hooks: bool) -> tuple[Simulation, RopeCoupling]:
    sim = Simulation(dt=DT, seed=5)
    port = sim.add_boat("port", (0.0, 0.0, math.pi / 2), controller=LowLevelController.factory())
    stbd = sim.add_boat(
        "starboard", (10.0, 0.0, math.pi / 2), controller=LowLevelController.factory()
    )
    rope = RopeCoupling(sim.world, obj=ObjectConfig(), object_position=(5.0, 6.0))
    if hooks:
        rope.install()
    else:
        sim.add_coupling(rope)

    def command(t: float) -> None:
        port.command(t, 0.1 * math.sin(t / 10.0), 0.6)
        stbd.command(t, 0.0, 0.6)

    sim.add_layer("command", 1.0, command, record=False)
    return sim, rope


def test_installing_as_hooks_gives_the_same_run_as_the_coupling() -> None:
    runs = [_caging_sim(hooks) for hooks in (False, True)]
    for sim, _ in runs:
        sim.run(60.0)
    (sim_c, rope_c), (sim_h, rope_h) = runs
    for name in ("port", "starboard"):
        np.testing.assert_allclose(
            sim_c.boats[name].vessel.state, sim_h.boats[name].vessel.state, rtol=0, atol=1e-9
        )
    np.testing.assert_allclose(rope_c.nodes, rope_h.nodes, rtol=0, atol=1e-9)
    assert rope_c.object_position == pytest.approx(rope_h.object_position, abs=1e-9)
    assert rope_c.peak_tension == pytest.approx(rope_h.peak_tension, rel=1e-9)
    assert rope_h.model.contact_force > 0.0  # the run did exercise the object


def test_a_rope_is_attached_once() -> None:
    sim, rope = _caging_sim(hooks=True)
    with pytest.raises(ConfigError):
        rope.install()
    sim.add_coupling(rope)
    with pytest.raises(StateError):
        sim.run(0.2)
    _, rope2 = _caging_sim(hooks=False)
    with pytest.raises(ConfigError):
        rope2.install()


def test_install_keeps_an_existing_hook() -> None:
    # a 3 N push on the port hull survives install(): with a slack rope the hull
    # accelerates almost as without it (the rope end drags a little)
    speeds = []
    for with_rope in (False, True):
        sim = Simulation(dt=DT, seed=0)
        a = sim.add_boat(
            "port",
            (0.0, 0.0, 0.0),
            perfect_state=True,
            external_force=lambda *_: (3.0, 0.0, 0.0),
            controller=LowLevelController.factory(),
        )
        sim.add_boat(
            "starboard",
            (0.0, 10.0, 0.0),
            perfect_state=True,
            controller=LowLevelController.factory(),
        )
        if with_rope:
            RopeCoupling(sim.world).install()
        sim.run(5.0)
        speeds.append(a.vessel.nu[0])
    assert speeds[0] > 0.2
    assert 0.9 * speeds[0] < speeds[1] < speeds[0]


class _ShearCurrent:
    """Current north only east of x = 5 m (not uniform: sampled per rope node)."""

    def sample(self, t: float, x: float, y: float) -> tuple[float, float, float, float]:
        return (0.0, 0.3 if x > 5.0 else 0.0, 0.0, 0.0)

    def advance(self, t: float, h: float) -> None:
        """Steady."""


def test_a_non_uniform_current_is_sampled_at_every_node() -> None:
    from hqp_caging.sim import Environment

    env = Environment(current=_ShearCurrent())
    assert not env.uniform
    sim = Simulation(dt=DT, environment=env, seed=0)
    sim.add_boat(
        "port", (0.0, 0.0, math.pi / 2), perfect_state=True, controller=LowLevelController.factory()
    )
    sim.add_boat(
        "starboard",
        (10.0, 0.0, math.pi / 2),
        perfect_state=True,
        controller=LowLevelController.factory(),
    )
    rope = RopeCoupling(sim.world).install()
    y0 = rope.nodes[:, 1].copy()
    sim.run(20.0)
    moved = rope.nodes[:, 1] - y0
    x = rope.nodes[:, 0]
    # the eastern half drifts north with the water, the western half much less
    assert moved[x > 7.0].mean() > 1.0
    assert moved[x < 3.0].mean() < 0.5 * moved[x > 7.0].mean()


def test_substeps_in_the_coupling_with_the_object_agree_with_one_step() -> None:
    results = []
    for sub in (1, 3):
        sim = Simulation(dt=DT, seed=2)
        port = sim.add_boat(
            "port",
            (0.0, 0.0, math.pi / 2),
            perfect_state=True,
            controller=LowLevelController.factory(),
        )
        stbd = sim.add_boat(
            "starboard",
            (10.0, 0.0, math.pi / 2),
            perfect_state=True,
            controller=LowLevelController.factory(),
        )
        rope = RopeCoupling(
            sim.world, config=RopeConfig(substeps=sub), obj=ObjectConfig(), object_position=(5, 6)
        ).install()

        def command(t: float, a: Any = port, b: Any = stbd) -> None:
            a.command(t, 0.0, 0.5)
            b.command(t, 0.0, 0.5)

        sim.add_layer("command", 1.0, command, record=False)
        sim.run(60.0)
        results.append((rope.object_position, port.vessel.eta, rope.peak_tension))
    (o1, p1, t1), (o3, p3, t3) = results
    assert o1 == pytest.approx(o3, abs=0.1)
    assert p1[:2] == pytest.approx(p3[:2], abs=0.05)
    assert t1 == pytest.approx(t3, rel=0.2)
    assert o1[1] > p1[1] - 15.0  # the object was caught and is carried
