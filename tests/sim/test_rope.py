"""Lumped-mass floating rope: length, energy, stiffness, implicit step, coupling to the hulls."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

from hqp_caging._types import FloatArray
from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.errors import ConfigError
from hqp_caging.sim import Boat, ElasticTether, Simulation, Vessel, World
from hqp_caging.sim.floating_object import ObjectConfig
from hqp_caging.sim.rope import RopeConfig, RopeCoupling, RopeModel, rope_layout

DT = 0.1
#: A rope without drag or internal damping (only the integrator dissipates).
LOSSLESS = RopeConfig(drag_normal=0.0, drag_tangential=0.0, axial_damping=0.0, drag_floor_speed=0.0)


def _seg_lengths(nodes: FloatArray) -> FloatArray:
    d = np.diff(nodes, axis=0)
    out: FloatArray = np.hypot(d[:, 0], d[:, 1])
    return out


# --------------------------------------------------------------------------- layout
@pytest.mark.parametrize("chord", [0.0, 3.0, 10.0, 15.0, 19.9])
def test_arc_layout_puts_every_segment_at_rest_length(chord: float) -> None:
    nodes = rope_layout((1.0, 2.0), (1.0 + chord, 2.0), 20.0, 20, bulge=(0.0, -1.0))
    assert nodes.shape == (21, 2)
    np.testing.assert_allclose(_seg_lengths(nodes), 1.0, rtol=1e-9)
    np.testing.assert_allclose(nodes[0], (1.0, 2.0))
    np.testing.assert_allclose(nodes[-1], (1.0 + chord, 2.0), atol=1e-9)
    if chord > 0.0:
        assert nodes[1:-1, 1].max() < 2.0  # bulges to the requested side


def test_layout_is_straight_when_the_ends_are_a_rope_length_apart() -> None:
    nodes = rope_layout((0.0, 0.0), (20.4, 0.0), 20.0, 10)
    np.testing.assert_allclose(nodes[:, 1], 0.0)
    np.testing.assert_allclose(_seg_lengths(nodes), 2.04)


# --------------------------------------------------------------------- length at rest
def test_rope_at_rest_in_calm_water_keeps_its_shape_and_length_for_600_s() -> None:
    nodes = rope_layout((0.0, 0.0), (15.0, 0.0), 20.0, 20)
    rope = RopeModel(RopeConfig(), nodes)
    for _ in range(6000):
        rope.step(DT, (0.0, 0.0, 0.0, 0.0), (15.0, 0.0, 0.0, 0.0))
    assert rope.polyline_length == pytest.approx(20.0, abs=1e-9)
    np.testing.assert_allclose(rope.nodes, nodes, atol=1e-9)
    assert rope.max_tension < 1e-9


def test_rope_held_across_a_current_stretches_only_by_its_tension() -> None:
    # ends a rope length apart: the current bows the rope and tensions it; the
    # polyline length must follow L (1 + T / EA) (stated tolerance: 1e-4 relative)
    cfg = RopeConfig()
    rope = RopeModel(cfg, rope_layout((0.0, 0.0), (20.0, 0.0), 20.0, 20))
    worst = 0.0
    t_max = 0.0
    for _ in range(6000):
        rope.step(DT, (0.0, 0.0, 0.0, 0.0), (20.0, 0.0, 0.0, 0.0), current=(0.0, 0.3))
        expected = cfg.length * (1.0 + rope.max_tension / cfg.axial_stiffness)
        worst = max(worst, abs(rope.polyline_length / expected - 1.0))
        t_max = max(t_max, rope.max_tension)
    assert worst < 1e-4
    assert 10.0 < t_max < 40.0  # drag 2.9 N s^2/m^3 * 0.09 m^2/s^2 * 20 m, bowed
    assert rope.polyline_length == pytest.approx(20.0 * (1 + t_max / 1e4), rel=1e-4)
    # steady: the rope drifts no further downstream
    y_mid = rope.nodes[10, 1]
    for _ in range(100):
        rope.step(DT, (0.0, 0.0, 0.0, 0.0), (20.0, 0.0, 0.0, 0.0), current=(0.0, 0.3))
    assert rope.nodes[10, 1] == pytest.approx(y_mid, abs=1e-4)


def test_slack_rope_in_a_current_never_exceeds_its_length() -> None:
    cfg = RopeConfig()
    rope = RopeModel(cfg, rope_layout((0.0, 0.0), (15.0, 0.0), 20.0, 20, bulge=(0.0, -1.0)))
    for _ in range(3000):
        rope.step(DT, (0.0, 0.0, 0.0, 0.0), (15.0, 0.0, 0.0, 0.0), current=(0.0, 0.3))
        limit = cfg.length * (1.0 + rope.max_tension / cfg.axial_stiffness) * (1.0 + 1e-4)
        assert rope.polyline_length <= limit
        assert np.all(_seg_lengths(rope.nodes) <= cfg.segment_length * (1 + 1e-2))


# ----------------------------------------------------------------------------- energy
HEAVY_LINE = RopeConfig(diameter=0.008, mass_per_length=0.03)


def _plucked(cfg: RopeConfig, chord: float) -> RopeModel:
    """A rope stretched to ``chord`` [m] and plucked sideways at up to 2 m/s."""
    nodes = rope_layout((0.0, 0.0), (chord, 0.0), 20.0, 20)
    s = np.linspace(0.0, 1.0, 21)
    vel = np.zeros((21, 2))
    vel[:, 1] = 2.0 * np.sin(np.pi * s)
    return RopeModel(cfg, nodes, vel)


@pytest.mark.parametrize(
    "cfg",
    [RopeConfig(substeps=2), HEAVY_LINE, LOSSLESS],
    ids=["mission-line-2-substeps", "heavy-line", "lossless"],
)
def test_rope_between_fixed_points_never_gains_energy_over_600_s(cfg: RopeConfig) -> None:
    # stretched by 0.1 m and plucked sideways: kinetic + elastic energy may only fall
    chord = 20.1
    rope = _plucked(cfg, chord)
    e0 = rope.kinetic_energy() + rope.elastic_energy()
    prev = e0
    for _ in range(6000):
        rope.step(DT, (0.0, 0.0, 0.0, 0.0), (chord, 0.0, 0.0, 0.0))
        e = rope.kinetic_energy() + rope.elastic_energy()
        assert e <= prev + 1e-9 * e0
        prev = e
    static = 0.5 * cfg.axial_stiffness / cfg.length * 0.1**2  # the stretch stays
    assert prev == pytest.approx(static, rel=1e-6)
    assert rope.kinetic_energy() < 1e-12


def test_mission_line_single_step_energy_gain_is_bounded_and_transient() -> None:
    """The light mission line at one step per 0.1 s may gain a little energy in a
    violent pluck (the linearised step's second-order stretch of a turning taut
    segment): at most 1e-3 of the initial energy in any step, never above the
    initial energy, and it still settles to the static stretch."""
    chord = 20.1
    cfg = RopeConfig()
    rope = _plucked(cfg, chord)
    e0 = rope.kinetic_energy() + rope.elastic_energy()
    prev = e0
    for _ in range(6000):
        rope.step(DT, (0.0, 0.0, 0.0, 0.0), (chord, 0.0, 0.0, 0.0))
        e = rope.kinetic_energy() + rope.elastic_energy()
        assert e - prev <= 1e-3 * e0
        assert e <= e0
        prev = e
    static = 0.5 * cfg.axial_stiffness / cfg.length * 0.1**2
    assert prev == pytest.approx(static, rel=1e-6)


# -------------------------------------------------------------------------- stiffness
@pytest.mark.parametrize(("ea", "stretch"), [(1e4, 0.2), (1e4, 0.01), (2e3, 0.5), (5e4, 0.05)])
def test_stretched_rope_pulls_the_ends_together_with_ea_over_l(ea: float, stretch: float) -> None:
    cfg = RopeConfig(axial_stiffness=ea, segments=10)
    chord = cfg.length + stretch
    rope = RopeModel(cfg, rope_layout((0.0, 0.0), (chord, 0.0), cfg.length, 10))
    loads = rope.step(DT, (0.0, 0.0, 0.0, 0.0), (chord, 0.0, 0.0, 0.0))
    expected = ea * stretch / cfg.length
    assert loads.end0[0] == pytest.approx(expected, rel=1e-9)
    assert loads.end1[0] == pytest.approx(-expected, rel=1e-9)
    assert loads.end0[1] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(rope.tensions, expected, rtol=1e-9)


def test_rope_shorter_than_its_length_pushes_nothing() -> None:
    # tension only: a straight rope between ends closer than L carries no force
    rope = RopeModel(RopeConfig(), rope_layout((0.0, 0.0), (20.0, 0.0), 20.0, 20) * 0.9)
    loads = rope.step(DT, (0.0, 0.0, 0.0, 0.0), (18.0, 0.0, 0.0, 0.0))
    assert loads.end0 == (0.0, 0.0)
    assert loads.end1 == (0.0, 0.0)


def test_moving_end_is_resisted_by_the_damping_of_the_taut_rope() -> None:
    cfg = RopeConfig(drag_normal=0.0, drag_tangential=0.0, drag_floor_speed=0.0)
    rope = RopeModel(cfg, rope_layout((0.0, 0.0), (20.0, 0.0), 20.0, 20))
    loads = rope.step(DT, (0.0, 0.0, 0.0, 0.0), (20.0, 0.0, 0.1, 0.0))
    # quasi-static: T = EA (h v) / L + C v / L at the end of the step; the line's
    # inertia (1.2 kg with added mass) has to be accelerated too and takes ~3 %
    expected = (cfg.axial_stiffness * DT * 0.1 + cfg.axial_damping * 0.1) / cfg.length
    assert loads.end0[0] == pytest.approx(expected, rel=0.05)
    assert loads.end0[0] < expected


# ------------------------------------------------------------------ implicit step
def _forces(cfg: RopeConfig, x: FloatArray, v: FloatArray, cur: FloatArray) -> FloatArray:
    """Independent reference: forces on all nodes of an all-taut rope, (N+1, 2)."""
    n = cfg.segments
    l0 = cfg.segment_length
    k = cfg.axial_stiffness / l0
    c = cfg.axial_damping / l0
    f = np.zeros_like(x)
    tang = np.zeros_like(x)
    for s in range(n):
        d = x[s + 1] - x[s]
        ln = float(np.hypot(*d))
        e = d / ln
        t = k * (ln - l0) + c * float(e @ (v[s + 1] - v[s]))
        f[s] += t * e
        f[s + 1] -= t * e
        tang[s] += e
        tang[s + 1] += e
    for i in range(1, n):
        t_hat = tang[i] / np.hypot(*tang[i])
        n_hat = np.array([-t_hat[1], t_hat[0]])
        w = v[i] - cur
        wt, wn = float(w @ t_hat), float(w @ n_hat)
        w0 = cfg.drag_floor_speed
        f[i] -= l0 * cfg.tangential_drag * (abs(wt) + w0) * wt * t_hat
        f[i] -= l0 * cfg.normal_drag * (abs(wn) + w0) * wn * n_hat
    return f


def test_implicit_step_solves_the_linearised_backward_euler_system() -> None:
    # Delta v = (M - h dF/dv - h^2 dF/dx)^-1 h (F + h dF/dx v), Jacobians by finite
    # differences of an independent force routine (tangent held fixed, as the model).
    # Without axial damping: the model's symmetric Jacobian leaves out how the
    # damping force turns with the segment (c (e . dv) e differentiated in e).
    cfg = RopeConfig(segments=8, axial_damping=0.0)
    n = cfg.segments
    rng = np.random.default_rng(3)
    x = rope_layout((0.0, 0.0), (20.3, 0.0), 20.0, n)
    x[1:-1] += rng.normal(0.0, 0.02, (n - 1, 2))
    v = rng.normal(0.0, 0.3, (n + 1, 2))
    v[0] = v[-1] = 0.0
    cur = np.array([0.1, -0.2])
    h = 0.1
    m = cfg.node_mass

    def f_int(xx: FloatArray, vv: FloatArray) -> FloatArray:
        return _forces(cfg, xx, vv, cur)[1:-1].ravel()

    nd = 2 * (n - 1)
    kx = np.zeros((nd, nd))
    cv = np.zeros((nd, nd))
    f0 = f_int(x, v)
    eps = 1e-7
    for col in range(nd):
        i, comp = divmod(col, 2)
        xp, vp = x.copy(), v.copy()
        xp[i + 1, comp] += eps
        vp[i + 1, comp] += eps
        # the model freezes the drag tangent; perturb velocity with positions fixed only
        kx[:, col] = (_forces(cfg, xp, v, cur)[1:-1].ravel() - f0) / eps
        cv[:, col] = (f_int(x, vp) - f0) / eps
    # the model's drag Jacobian ignores how the tangent turns with the positions:
    # drop that part from the reference by recomputing it with springs only
    springs = RopeConfig(
        segments=n, drag_normal=0.0, drag_tangential=0.0, drag_floor_speed=0.0, axial_damping=0.0
    )
    fs0 = _forces(springs, x, v, cur)[1:-1].ravel()
    for col in range(nd):
        i, comp = divmod(col, 2)
        xp = x.copy()
        xp[i + 1, comp] += eps
        kx[:, col] = (_forces(springs, xp, v, cur)[1:-1].ravel() - fs0) / eps
    # the model keeps only the positive part of the geometric stiffness; all taut here
    a = m * np.eye(nd) - h * cv - h * h * kx
    b = h * (f0 + h * kx @ v[1:-1].ravel())
    dv_ref = np.linalg.solve(a, b)
    rope = RopeModel(cfg, x, v)
    ends = [(float(x[i, 0]), float(x[i, 1]), 0.0, 0.0) for i in (0, -1)]
    rope.step(h, ends[0], ends[1], current=(0.1, -0.2))
    assert np.all(rope.tensions > 0.0)
    dv = (rope.velocities - v)[1:-1].ravel()
    np.testing.assert_allclose(dv, dv_ref, rtol=1e-5, atol=1e-6 * np.abs(dv_ref).max())


def test_substeps_converge_to_the_same_shape() -> None:
    shapes = []
    for sub in (1, 4):
        rope = RopeModel(RopeConfig(substeps=sub), rope_layout((0, 0), (15, 0), 20.0, 20))
        for k in range(300):
            t = k * DT
            rope.step(DT, (0.0, 0.5 * t, 0.0, 0.5), (15.0, 0.5 * t, 0.0, 0.5))
        shapes.append(rope.nodes)
    assert np.abs(shapes[0] - shapes[1]).max() < 0.05


# ------------------------------------------------------------------------ coupling
def _pulled_world(kind: str, stretch: float = 0.5) -> tuple[World, Any, Vessel, Vessel]:
    # sterns 20 m + stretch apart, bows pointing away from each other
    a = Vessel("port", eta=(0.0, 0.0, math.pi))
    b = Vessel("starboard", eta=(20.0 + 2.1 + stretch, 0.0, 0.0))
    world = World([a, b], dt=DT)
    cfg = RopeConfig(drag_normal=0.0, drag_tangential=0.0, drag_floor_speed=0.0)
    coupling: Any
    if kind == "rope":
        coupling = RopeCoupling(world, "port", "starboard", cfg)
    else:
        coupling = ElasticTether(
            0, 1, cfg.length, cfg.axial_stiffness / cfg.length, cfg.axial_damping / cfg.length
        )
    world.add_coupling(coupling)
    return world, coupling, a, b


def test_rope_coupling_puts_ea_over_l_on_both_sterns_like_a_tether() -> None:
    wrenches = {}
    for kind in ("rope", "tether"):
        _, coupling, a, b = _pulled_world(kind)
        w = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        coupling.evaluate(0.0, [a.state, b.state], [], w)
        wrenches[kind] = np.array(w)
    np.testing.assert_allclose(wrenches["rope"], wrenches["tether"], atol=1e-6)
    # 250 N towards the other boat: astern for both (bows point away)
    np.testing.assert_allclose(wrenches["rope"][:, 0], -250.0, rtol=1e-9)


def test_taut_rope_pulls_the_boats_together() -> None:
    world, rope, a, b = _pulled_world("rope")
    t_world, _, ta, tb = _pulled_world("tether")
    gap0 = b.state[0] - a.state[0]
    for _ in range(10):
        world.step()
        t_world.step()
    # 1 s later: both closed in; the rope (held end-of-step force) pulls a little
    # less than the massless tether integrated with RK4 (measured 21.00 vs 20.87 m)
    gap_rope = b.state[0] - a.state[0]
    gap_tether = tb.state[0] - ta.state[0]
    assert gap_rope < gap0 - 1.0
    assert gap_rope == pytest.approx(gap_tether, abs=0.2)
    assert rope.peak_tension == pytest.approx(250.0, rel=0.01)


def test_rope_coupling_validates_its_vessels_and_object() -> None:
    world = World([Vessel("port"), Vessel("starboard", eta=(10.0, 0.0, 0.0))])
    with pytest.raises(ConfigError) as err:
        RopeCoupling(world, "port", "nobody")
    assert err.value.field == "rope.starboard"
    with pytest.raises(ConfigError) as err:
        RopeCoupling(world, "port", "port")
    assert err.value.field == "rope.starboard"
    with pytest.raises(ConfigError) as err:
        RopeCoupling(world, 5, "starboard")
    assert err.value.field == "rope.port"
    with pytest.raises(ConfigError) as err:
        RopeCoupling(world, obj=ObjectConfig())
    assert err.value.field == "object.position"
    with pytest.raises(ConfigError) as err:
        RopeCoupling(world, nodes=np.zeros((3, 2)))
    assert err.value.field == "rope.nodes"


def test_boats_dragging_the_rope_through_the_water_run_stably() -> None:
    sim = Simulation(dt=DT, seed=1)
    port = sim.add_boat(
        "port", (0.0, 0.0, math.pi / 2), perfect_state=True, controller=LowLevelController.factory()
    )
    stbd = sim.add_boat(
        "starboard",
        (12.0, 0.0, math.pi / 2),
        perfect_state=True,
        controller=LowLevelController.factory(),
    )
    rope = RopeCoupling(sim.world, "port", "starboard")
    sim.add_coupling(rope)
    sim.add_layer("rope", 1.0, rope.record, columns=RopeCoupling.columns, sampling=True)
    sim.add_layer("command", 1.0, lambda t: _command(t, (port, stbd), 1.0), record=False)
    sim.run(120.0)
    series = sim.series("rope")
    tension = series["tension_max"]
    assert np.all(np.isfinite(series.array()))
    # the U-shaped rope drags: the boats slow below the 1 m/s they were asked for
    speed = port.vessel.velocity_world()[1]
    assert 0.3 < speed < 1.0
    assert 0.5 < tension[-1] < 20.0
    assert rope.nodes[10, 1] < port.vessel.eta[1] - 5.0  # the bight trails astern
    assert rope.config.length * 0.99 < rope.model.polyline_length < rope.config.length * 1.001


def _command(t: float, boats: Sequence[Boat], speed: float) -> None:
    for boat in boats:
        boat.command(t, 0.0, speed)


# ----------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"length": -1.0}, "rope.length"),
        ({"length": math.nan}, "rope.length"),
        ({"segments": 1}, "rope.segments"),
        ({"segments": 2.5}, "rope.segments"),
        ({"mass_per_length": 0.0}, "rope.mass_per_length"),
        ({"mass_per_length": 0.06}, "rope.mass_per_length"),  # would sink
        ({"diameter": 0.0}, "rope.diameter"),
        ({"axial_stiffness": 0.0}, "rope.axial_stiffness"),
        ({"axial_damping": -1.0}, "rope.axial_damping"),
        ({"drag_normal": -0.1}, "rope.drag_normal"),
        ({"drag_tangential": math.inf}, "rope.drag_tangential"),
        ({"attachment": (1.0,)}, "rope.attachment"),
        ({"substeps": 0}, "rope.substeps"),
        ({"max_iterations": 0}, "rope.max_iterations"),
    ],
)
def test_invalid_rope_settings_name_the_field(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ConfigError) as err:
        RopeConfig(**kwargs)
    assert err.value.field == field


def test_bad_node_arrays_are_rejected() -> None:
    with pytest.raises(ConfigError) as err:
        RopeModel(RopeConfig(segments=4), np.zeros((4, 2)))
    assert err.value.field == "rope.nodes"
    bad = rope_layout((0, 0), (10, 0), 20.0, 4)
    bad[2, 0] = math.nan
    with pytest.raises(ConfigError):
        RopeModel(RopeConfig(segments=4), bad)
    with pytest.raises(ConfigError) as err:
        RopeModel(RopeConfig(segments=4), velocities=np.zeros((2, 2)))
    assert err.value.field == "rope.velocities"
