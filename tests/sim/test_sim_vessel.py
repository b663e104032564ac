"""Hull dynamics: speed, drift, energy, actuators, external forces, convergence."""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
import pytest

from hqp_caging.errors import ConfigError
from hqp_caging.sim import (
    ConstantCurrent,
    ConstantWind,
    Environment,
    Scheduler,
    Vessel,
    World,
    point_force_to_body,
    qboat_params,
)
from hqp_caging.sim.integrators import rk4_step
from tests.sim.simtools import run_open_loop

P = qboat_params()


def test_full_symmetric_thrust_settles_at_top_speed() -> None:
    """Full symmetric thrust settles at 1.5 m/s +- 5 % in calm water.

    Full forward thrust on both motors in calm water settles at 1.5 m/s +- 5 % within 60 s,
    going straight (no sway, no yaw).
    """
    vessel = run_open_loop(1.0, 1.0, 0.0, 60.0)
    u, v, r = vessel.nu
    assert u == pytest.approx(1.5, rel=0.05)
    assert abs(v) < 1e-12
    assert abs(r) < 1e-12
    assert vessel.eta[2] == 0.0


def test_reverse_thrust_is_weaker_than_forward() -> None:
    """Full reverse settles at the speed where reverse thrust balances drag, slower than ahead."""
    vessel = run_open_loop(-1.0, -1.0, 0.0, 120.0)
    u = vessel.nu[0]
    assert u < 0.0
    assert -u < 1.5 * 0.9
    assert P.surge_drag(u) == pytest.approx(-2.0 * P.thrust_reverse, rel=1e-3)


def test_zero_thrust_drifts_with_the_current() -> None:
    """With zero thrust the hull drifts at the current's velocity.

    With the motors off, a hull at rest in a uniform current ends up moving with the water
    (ground velocity -> current velocity, within 1 % after 600 s).
    """
    env = Environment(current=ConstantCurrent(0.3, 0.2))
    vessel = run_open_loop(0.0, 0.0, 0.0, 600.0, environment=env)
    vx, vy = vessel.velocity_world()
    assert vx == pytest.approx(0.3, rel=0.01)
    assert vy == pytest.approx(0.2, rel=0.01)
    assert abs(vessel.nu[2]) < 1e-4


def test_moving_with_the_current_is_an_equilibrium() -> None:
    """A hull already moving with the current, motors off, keeps exactly that velocity."""
    env = Environment(current=ConstantCurrent(0.3, 0.2))
    psi = 0.4
    c, s = math.cos(psi), math.sin(psi)
    nu = (c * 0.3 + s * 0.2, -s * 0.3 + c * 0.2, 0.0)
    vessel = run_open_loop(0.0, 0.0, 0.0, 60.0, eta=(0.0, 0.0, psi), nu=nu, environment=env)
    vx, vy = vessel.velocity_world()
    assert vx == pytest.approx(0.3, abs=1e-12)
    assert vy == pytest.approx(0.2, abs=1e-12)
    assert vessel.eta[0] == pytest.approx(18.0, abs=1e-9)


def test_kinetic_energy_decays_with_thrust_off() -> None:
    """Kinetic energy decays monotonically with the thrust off.

    Motors off, rudder centred, calm water: the kinetic energy 1/2 nu^T M nu never increases
    (step to step) and falls below 1 % of its initial value within 120 s.
    """
    vessel = Vessel("hull", nu=(1.5, 0.3, 0.5))
    world = World([vessel])
    energy = [vessel.kinetic_energy()]
    for _ in range(1200):
        world.step()
        energy.append(vessel.kinetic_energy())
    e = np.array(energy)
    assert np.all(np.diff(e) <= 1e-12)
    assert e[-1] < 0.01 * e[0]


def test_differential_thrust_turns_in_place() -> None:
    """Port astern, starboard ahead: the hull yaws to port (r > 0) and hardly advances."""
    vessel = run_open_loop(-1.0, 1.0, 0.0, 30.0)
    u, _, r = vessel.nu
    assert r > 0.2
    assert 0.0 < u < 0.3  # reverse thrust is weaker: a little headway


def test_rudder_turns_to_port_with_positive_angle() -> None:
    """At full thrust a positive rudder angle turns the bow to port, a negative to starboard."""
    assert run_open_loop(1.0, 1.0, math.radians(20.0), 20.0).nu[2] > 0.1
    assert run_open_loop(1.0, 1.0, -math.radians(20.0), 20.0).nu[2] < -0.1


def test_rudder_moment_grows_with_speed_squared() -> None:
    """Yaw acceleration from the rudder alone (v = r = 0) scales with u^2: doubling u gives 4x."""
    world = World([])
    rates = []
    for u in (0.5, 1.0):
        vessel = Vessel("hull", nu=(u, 0.0, 0.0))
        vessel.rudder = math.radians(20.0)
        vessel.begin_step(0.0, world.dt, world.environment)
        rates.append(vessel.rates(0.0, vessel.state)[5])
    assert rates[0] > 0.0
    assert rates[1] / rates[0] == pytest.approx(4.0, rel=1e-12)


def test_motor_lag_is_first_order() -> None:
    """After one motor time constant the motor speed has covered 1 - 1/e of a step command."""
    tau = P.motor_time_constant
    vessel = run_open_loop(1.0, 0.5, 0.0, tau, dt=tau / 4)
    assert vessel.motor_port == pytest.approx(1.0 - math.exp(-1.0), rel=1e-12)
    assert vessel.motor_starboard == pytest.approx(0.5 * (1.0 - math.exp(-1.0)), rel=1e-12)


def test_rudder_angle_and_rate_limits() -> None:
    """A 90 deg rudder command is clipped to 30 deg and the servo moves at most 60 deg/s."""
    vessel = Vessel("hull")
    world = World([vessel], dt=0.1)
    vessel.set_actuators(0.0, 0.0, math.radians(90.0))
    assert vessel.command.rudder == pytest.approx(P.rudder_max_angle)
    world.step()
    assert vessel.rudder == pytest.approx(math.radians(6.0), rel=1e-9)
    for _ in range(20):
        world.step()
    assert vessel.rudder == pytest.approx(P.rudder_max_angle, rel=1e-6)
    assert vessel.rudder <= P.rudder_max_angle


def test_motor_command_saturates() -> None:
    """Motor commands beyond +-1 are clipped: full thrust is the most a motor gives."""
    vessel = run_open_loop(3.0, 3.0, 0.0, 5.0)
    assert vessel.command.port == 1.0
    assert max(vessel.thrusts()) <= P.thrust_forward


def test_backward_pull_at_the_stern_slows_the_hull_without_turning() -> None:
    """A 2 N pull aft at the stern: full thrust now balances drag + 2 N; no yaw, no sway."""

    def tow(
        t: float, eta: tuple[float, float, float], nu: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        psi = eta[2]
        return point_force_to_body(psi, -2.0 * math.cos(psi), -2.0 * math.sin(psi), -1.05, 0.0)

    vessel = Vessel("hull", external_force=tow)
    world = World([vessel])
    vessel.set_actuators(1.0, 1.0, 0.0)
    for _ in range(900):
        world.step()
    u, v, r = vessel.nu
    assert P.surge_drag(u) == pytest.approx(2.0 * P.thrust_forward - 2.0, rel=1e-6)
    assert abs(v) < 1e-12
    assert abs(r) < 1e-12


def test_lateral_pull_at_the_stern_turns_the_bow_the_other_way() -> None:
    """Pulling the stern to port (+y) yaws the bow to starboard (N < 0, r < 0)."""
    x_f, y_f, n_f = point_force_to_body(0.0, 0.0, 1.0, -1.05, 0.0)
    assert (x_f, y_f) == (0.0, 1.0)
    assert n_f == pytest.approx(-1.05)
    vessel = Vessel("hull", external_force=lambda t, eta, nu: (x_f, y_f, n_f))
    world = World([vessel])
    for _ in range(20):
        world.step()
    assert vessel.nu[2] < 0.0


def test_beam_wind_pushes_the_hull_downwind() -> None:
    """A 5 m/s wind blowing toward -y on a hull heading east drifts it toward -y."""
    env = Environment(wind=ConstantWind(0.0, -5.0))
    vessel = run_open_loop(0.0, 0.0, 0.0, 60.0, environment=env)
    vx, vy = vessel.velocity_world()
    assert vy < -0.1
    assert abs(vx) < abs(vy)


def test_heading_stays_wrapped() -> None:
    """A hull spinning for a minute keeps psi in (-pi, pi]."""
    vessel = Vessel("hull", nu=(0.0, 0.0, 0.0))
    world = World([vessel])
    vessel.set_actuators(-1.0, 1.0, 0.0)
    seen = []
    for _ in range(600):
        world.step()
        seen.append(vessel.eta[2])
    assert all(-math.pi < p <= math.pi for p in seen)
    assert max(seen) > 3.0
    assert min(seen) < -3.0


def _manoeuvre(dt: float, integrator: str = "rk4") -> list[float]:
    """60 s open-loop manoeuvre with thrust and rudder changing at 10 Hz; final state."""
    vessel = Vessel("hull")
    world = World([vessel], dt=dt, integrator=integrator)
    sched = Scheduler(world)

    def actuate(t: float) -> None:
        vessel.set_actuators(
            0.9 + 0.1 * math.sin(0.3 * t),
            0.7 + 0.3 * math.cos(0.2 * t),
            math.radians(25.0) * math.sin(0.25 * t),
        )

    sched.add_layer("actuate", 10.0, actuate)
    sched.run(60.0)
    return vessel.state


def test_rk4_converges_when_halving_the_step() -> None:
    """RK4 converges: halving the step barely changes a 60 s trajectory.

    Halving the default step (0.1 s -> 0.05 s) changes a 60 s manoeuvre's end position by
    less than 1 mm and the heading by less than 0.01 deg; the error falls ~16x per halving.
    """
    a, b, c = _manoeuvre(0.1), _manoeuvre(0.05), _manoeuvre(0.025)
    d_ab = math.hypot(a[0] - b[0], a[1] - b[1])
    d_bc = math.hypot(b[0] - c[0], b[1] - c[1])
    assert d_ab < 1e-3
    assert abs(math.degrees(math.remainder(a[2] - b[2], 2 * math.pi))) < 0.01
    assert d_ab / d_bc > 10.0


def test_lower_order_integrators_converge_more_slowly() -> None:
    """Euler and Heun at 0.1 s are farther from a fine RK4 solution than RK4 at 0.1 s."""
    ref = _manoeuvre(0.0125)
    err = {
        name: math.hypot(s[0] - ref[0], s[1] - ref[1])
        for name, s in ((n, _manoeuvre(0.1, n)) for n in ("euler", "heun", "rk4"))
    }
    assert err["rk4"] < err["heun"] < err["euler"]
    assert err["rk4"] < 1e-3 < err["heun"]


def test_compiled_rk4_matches_the_generic_rk4() -> None:
    """The compiled hot-path RK4 (held load) gives the generic RK4's state (interpreted physics).

    Hull ``a`` carries a world-frame load held over each step (what the rope sets) and
    is stepped by the compiled kernel; hull ``b`` gets the same load as a hook
    (rotated with each stage's heading) and is stepped by the registry's generic
    RK4 on the interpreted :func:`hull_rhs`, in current and wind, with the
    actuators moving.
    """
    env = Environment(current=ConstantCurrent(0.2, -0.1), wind=ConstantWind(3.0, 1.0))
    a = Vessel("a", eta=(1.0, 2.0, 3.0), nu=(0.8, 0.1, 0.2))
    load = [0.0, 0.0, 0.0, 0.0]

    def hook(
        t: float, eta: tuple[float, float, float], nu: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        c, s = math.cos(eta[2]), math.sin(eta[2])
        fx, fy, la, lb = load
        return c * fx + s * fy, c * fy - s * fx, c * la - s * lb

    b = Vessel("b", eta=(1.0, 2.0, 3.0), nu=(0.8, 0.1, 0.2), external_force=hook)
    t = 0.0
    for k in range(50):
        cmd = (0.7, -0.4, 0.3) if k < 25 else (-0.5, 1.0, -0.2)
        for v in (a, b):
            v.set_actuators(*cmd)
        load[:] = (3.0 * math.sin(t), -2.0, 0.5 * math.cos(t), 1.5)
        a.held_load = (load[0], load[1], load[2], load[3])
        a.begin_step(t, 0.1, env)
        a.step_rk4(0.1)
        b.begin_step(t, 0.1, env)
        b.end_step(*rk4_step(b.rates, t, b.state, 0.1))
        t += 0.1
    assert math.hypot(a.state[0] - 1.0, a.state[1] - 2.0) > 1.0  # it went somewhere
    assert a.state == pytest.approx(b.state, abs=1e-12)
    assert a.rudder == pytest.approx(b.rudder, abs=1e-15)
    assert a.step_data()[4] == pytest.approx(b.step_data()[4], abs=1e-12)  # start slopes


def test_dense_output_interpolates_inside_a_step() -> None:
    """The dense output interpolates the state inside a step.

    Half-way through a 0.1 s step the dense output is within 2e-5 (SI) of a 0.05 s
    integration (cubic Hermite on the step's end slopes), and equals the state at the step's
    end.
    """
    coarse = Vessel("c", nu=(1.0, 0.0, 0.0))
    fine = Vessel("f", nu=(1.0, 0.0, 0.0))
    wc, wf = World([coarse], dt=0.1), World([fine], dt=0.05)
    for v in (coarse, fine):
        v.set_actuators(1.0, 0.6, math.radians(15.0))
    for _ in range(30):
        wc.step()
        wf.step()
        wf.step()
    wc.step()
    wf.step()
    mid = coarse.dense(wc.t - 0.05)
    assert mid == pytest.approx(tuple(fine.state), abs=2e-5)
    assert coarse.dense(wc.t) == pytest.approx(tuple(coarse.state), abs=0.0)


def test_non_finite_actuator_command_is_held_and_logged(caplog: pytest.LogCaptureFixture) -> None:
    """A NaN motor command is rejected with a logged reason and the previous command is kept."""
    vessel = Vessel("hull")
    vessel.set_actuators(0.5, 0.5, 0.1)
    with caplog.at_level(logging.WARNING):
        assert vessel.set_actuators(math.nan, 0.5, 0.0) is False
    assert vessel.command == (0.5, 0.5, 0.1)
    assert "not finite" in caplog.text


@pytest.mark.parametrize(
    ("field", "value"),
    [("mass", -48.0), ("inertia_z", 0.0), ("thrust_forward", math.nan), ("rudder_rate", -1.0)],
)
def test_invalid_vessel_parameters_name_the_field(field: str, value: float) -> None:
    """Negative mass, zero inertia, NaN thrust or a negative rate: ConfigError naming the field."""
    with pytest.raises(ConfigError, match=field) as info:
        dataclasses.replace(P, **{field: value})
    assert info.value.field == field


def test_non_finite_initial_pose_is_a_config_error() -> None:
    """A NaN initial pose is rejected with ConfigError naming eta."""
    with pytest.raises(ConfigError, match="eta"):
        Vessel("hull", eta=(0.0, math.nan, 0.0))
