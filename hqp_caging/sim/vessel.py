"""Fossen 3-DOF manoeuvring model of one hull with its thrusters and rudder.

Frames: world ENU (x east, y north) [m], yaw psi [rad] counter-clockwise from
east; body frame x forward, y to port, z up, so r > 0 turns the bow to port.
Fossen names: eta = (x, y, psi), nu = (u, v, r) [m/s, m/s, rad/s],
tau = (X, Y, N) [N, N, N m] in the body frame.

Model (coefficients in :class:`hqp_caging.interfaces.hull.VesselParams`)::

    eta_dot = R(psi) nu
    M nu_dot = tau_act + tau_wind + tau_ext - C_RB(nu) nu - C_A(nu_r) nu_r
               - D(nu_r) nu_r + M_A nu_c_dot
    nu_r = nu - nu_c,  nu_c = (R(psi)^T V_c, 0)

with C_RB(nu) nu = (-m r v, m r u, 0) (centre of gravity at the origin),
C_A(nu_r) nu_r = (-a_v v_r r, a_u u_r r, (a_v - a_u) u_r v_r) (the Munk
moment is its yaw part), and nu_c_dot = r (v_c, -u_c, 0) + R^T dV_c/dt.
tau_act holds the two thrusters (surge force and differential yaw moment) and
the rudder (lift ~ u_r |u_r|, induced drag); tau_wind depends on the velocity
relative to the air. In a uniform current with the actuators off, nu = nu_c is
an equilibrium: the hull drifts with the water.

The state is the list ``[x, y, psi, u, v, r]``; psi is wrapped to (-pi, pi]
after every step. Actuator commands are held over a step and the actuator
states are evaluated in closed form at the integrator's stage times
(:mod:`hqp_caging.sim.actuators`). After each step the vessel keeps the slopes
at both ends, so :meth:`Vessel.dense` and :meth:`Vessel.imu_truth` give the
state at any time inside the last step (cubic Hermite): sensors faster than
the dynamics step sample from there.

External forces (the rope, a tow line, a collision) enter in three ways: a
*held load* (:attr:`Vessel.held_load`), a world-frame force system set before
a step and held over it (its body wrench is rotated with each stage's
heading; this is how the rope acts, see
:meth:`hqp_caging.sim.rope.RopeCoupling.install`); a per-vessel hook
``external_force(t, eta, nu) -> (X, Y, N)`` evaluated at every integrator
stage; or a :class:`hqp_caging.sim.world.Coupling` that sees all vessels at
once. :func:`point_force_to_body` turns a world-frame force at a body point
(e.g. the stern, (-L/2, 0)) into the body wrench.

Speed: :func:`hull_rhs` is the single definition of the physics, in plain
floats. A hull without a hook is stepped by :func:`step_hull`: the closed-form
actuator stages and the classical RK4 (:func:`rk4_hull`) of that same function,
compiled by numba; a hull
with a hook goes through the registry's generic
RK4 (:func:`hqp_caging.sim.integrators.rk4_step`) with the interpreted
:func:`hull_rhs`. A test checks that both give the same state to 1e-12.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence

from numba import njit

from hqp_caging._jit import light_cache_load
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.actuation import ActuatorCommand
from hqp_caging.interfaces.geometry import wrap_angle
from hqp_caging.interfaces.hull import VesselParams, qboat_params
from hqp_caging.sim.actuators import rudder_angle_after
from hqp_caging.sim.environment import Environment, HullEnv
from hqp_caging.sim.integrators import rk4_step
from hqp_caging.sim.jit import warm_up_once

__all__ = [
    "ExternalForce",
    "HeldLoad",
    "HullCoefficients",
    "Vessel",
    "hull_coefficients",
    "hull_rhs",
    "point_force_to_body",
    "rk4_hull",
]

logger = logging.getLogger(__name__)

#: ``external_force(t, eta, nu) -> (X, Y, N)``: body-frame wrench [N, N, N m] on the hull
#: at time t [s], pose eta = (x, y, psi) and velocity nu = (u, v, r).
ExternalForce = Callable[
    [float, tuple[float, float, float], tuple[float, float, float]], tuple[float, float, float]
]

#: World-frame force system held on a hull over a step: (Fx [N], Fy [N], A [N m], B [N m])
#: with Fx + i Fy the sum of the forces F_i at body points p_i, A = sum p_i x F_i and
#: B = sum p_i . F_i; at heading psi its body wrench is X + i Y = e^(-i psi) (Fx + i Fy),
#: N = cos(psi) A - sin(psi) B.
HeldLoad = tuple[float, float, float, float]
NO_LOAD: HeldLoad = (0.0, 0.0, 0.0, 0.0)

_TWO_PI = 2.0 * math.pi
#: Step fractions at or above this are the step's end (times rebuilt from integer ticks
#: may fall a rounding error short of it).
_END = 1.0 - 1e-9


def point_force_to_body(
    psi: float, fx: float, fy: float, px: float, py: float
) -> tuple[float, float, float]:
    """Body wrench of a world-frame force applied at a body point.

    Args:
        psi: hull yaw [rad].
        fx: east component of the force [N].
        fy: north component of the force [N].
        px: body x of the point of application [m] (stern: -L/2).
        py: body y of the point of application [m] (port > 0).

    Returns:
        (X, Y, N) in the body frame [N, N, N m], N = px Y - py X.
    """
    c = math.cos(psi)
    s = math.sin(psi)
    fxb = c * fx + s * fy
    fyb = -s * fx + c * fy
    return fxb, fyb, px * fyb - py * fxb


#: Coefficients of :func:`hull_rhs`, in its order (see :func:`hull_coefficients`).
HullCoefficients = tuple[float, ...]


def hull_coefficients(p: VesselParams) -> HullCoefficients:
    """Pack the coefficients :func:`hull_rhs` reads, in its order (all floats)."""
    coef = (
        p.mass,
        1.0 / p.m11,
        1.0 / p.m22,
        1.0 / p.m33,
        p.added_mass_surge,
        p.added_mass_sway,
        p.surge_linear,
        p.surge_quadratic,
        p.lift_vv,
        p.lift_vr,
        p.lift_rv,
        p.lift_rr,
        p.linear_floor_speed,
        p.sway_quadratic,
        p.yaw_quadratic,
        p.thruster_offset,
        p.rudder_lift_gain,
        p.rudder_x,
        0.5
        * p.rho_water
        * p.rudder_area
        * p.rudder_lift_slope**2
        / (math.pi * p.rudder_efficiency * p.rudder_aspect_ratio),
        0.5 * p.rho_air * p.wind_cx * p.wind_frontal_area,
        0.5 * p.rho_air * p.wind_cy * p.wind_lateral_area,
        p.rho_air * p.wind_cn * p.wind_lateral_area * p.length,
    )
    return tuple(float(c) for c in coef)


def hull_rhs(
    coef: HullCoefficients,
    env: HullEnv,
    psi: float,
    u: float,
    v: float,
    r: float,
    t_p: float,
    t_s: float,
    delta: float,
    x_ext: float,
    y_ext: float,
    n_ext: float,
) -> tuple[float, float, float, float, float, float]:
    """Right-hand side (x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot) of the 3-DOF model.

    The single definition of the hull physics (module docstring), in plain floats.

    Args:
        coef: :func:`hull_coefficients` of the hull.
        env: current and wind held over the step.
        psi: yaw [rad].
        u: surge velocity [m/s].
        v: sway velocity [m/s].
        r: yaw rate [rad/s].
        t_p: port thrust [N].
        t_s: starboard thrust [N].
        delta: rudder angle [rad].
        x_ext: external surge force [N].
        y_ext: external sway force [N].
        n_ext: external yaw moment [N m].
    """
    (
        m,
        i11,
        i22,
        i33,
        au,
        av,
        xu,
        xuu,
        dvv,
        dvr,
        drv,
        drr,
        u0,
        yvv,
        nrr,
        yt,
        k_lift,
        x_r,
        k_ind,
        k_wx,
        k_wy,
        k_wn,
    ) = coef
    cx, cy, dcx, dcy, wx, wy, current, windy = env
    c = math.cos(psi)
    sn = math.sin(psi)
    ucb = c * cx + sn * cy
    vcb = c * cy - sn * cx
    ur = u - ucb
    vr = v - vcb
    aur = ur if ur >= 0.0 else -ur
    ul = aur + u0
    x_f = t_p + t_s - (xu + xuu * aur) * ur + m * r * v + av * vr * r + x_ext
    y_f = (
        -ul * (dvv * vr + dvr * r)
        - yvv * (vr if vr >= 0.0 else -vr) * vr
        - m * r * u
        - au * ur * r
        + y_ext
    )
    n_f = (
        yt * (t_s - t_p)
        - ul * (drv * vr + drr * r)
        - nrr * (r if r >= 0.0 else -r) * r
        + (au - av) * ur * vr
        + n_ext
    )
    if current:
        # M_A nu_c_dot, nu_c_dot = r (v_c, -u_c) + R^T dV_c/dt
        x_f += au * (r * vcb + c * dcx + sn * dcy)
        y_f += av * (-r * ucb - sn * dcx + c * dcy)
    if delta != 0.0:
        q = ur * aur
        lift = k_lift * delta * q
        y_f -= lift
        n_f -= x_r * lift
        x_f -= k_ind * delta * delta * q
    if windy:
        uw = u - (c * wx + sn * wy)
        vw = v - (c * wy - sn * wx)
        speed = math.sqrt(uw * uw + vw * vw)
        x_f -= k_wx * uw * speed
        y_f -= k_wy * vw * speed
        n_f += k_wn * uw * vw
    return c * u - sn * v, sn * u + c * v, r, x_f * i11, y_f * i22, n_f * i33


_hull_rhs_compiled = njit(cache=True)(hull_rhs)

#: (x, y, psi, u, v, r) or its time derivative.
State6 = tuple[float, float, float, float, float, float]
#: One hull step: (new state, slope at the start, slope at the end).
HullStep = tuple[State6, State6, State6]


@njit(cache=True)
def _stage(  # pragma: no cover - compiled
    coef: HullCoefficients,
    env: HullEnv,
    psi: float,
    u: float,
    v: float,
    r: float,
    a: tuple[float, float, float],
    load: HeldLoad,
) -> State6:
    """:func:`hull_rhs` at one RK4 stage, the held load rotated to the stage heading."""
    fx, fy, la, lb = load
    c, s = math.cos(psi), math.sin(psi)
    x_e, y_e, n_e = c * fx + s * fy, c * fy - s * fx, c * la - s * lb
    return _hull_rhs_compiled(coef, env, psi, u, v, r, a[0], a[1], a[2], x_e, y_e, n_e)


@njit(cache=True)
def rk4_hull(  # pragma: no cover - compiled
    coef: HullCoefficients,
    env: HullEnv,
    x: float,
    y: float,
    psi: float,
    u: float,
    v: float,
    r: float,
    a0: tuple[float, float, float],
    a1: tuple[float, float, float],
    a2: tuple[float, float, float],
    h: float,
    load: HeldLoad,
) -> HullStep:
    """One classical RK4 step of :func:`hull_rhs` for a hull under a held load (compiled).

    Args:
        coef: :func:`hull_coefficients` of the hull.
        env: current and wind held over the step.
        x: east [m].
        y: north [m].
        psi: yaw [rad].
        u: surge velocity [m/s].
        v: sway velocity [m/s].
        r: yaw rate [rad/s].
        a0: (thrust_port [N], thrust_starboard [N], rudder [rad]) at the step's start.
        a1: the same half-way through the step.
        a2: the same at the step's end.
        h: step [s].
        load: :data:`HeldLoad`, rotated into the body frame at every stage.

    Returns:
        (new state, slope at the start, slope at the end), each (x, y, psi, u, v, r)
        or its time derivative; psi is not wrapped here.
    """
    h2 = 0.5 * h
    k1 = _stage(coef, env, psi, u, v, r, a0, load)
    k2 = _stage(
        coef, env, psi + h2 * k1[2], u + h2 * k1[3], v + h2 * k1[4], r + h2 * k1[5], a1, load
    )
    k3 = _stage(
        coef, env, psi + h2 * k2[2], u + h2 * k2[3], v + h2 * k2[4], r + h2 * k2[5], a1, load
    )
    k4 = _stage(coef, env, psi + h * k3[2], u + h * k3[3], v + h * k3[4], r + h * k3[5], a2, load)
    h6 = h / 6.0
    x_new = (
        x + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        y + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        psi + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
        u + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
        v + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
        r + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
    )
    return x_new, k1, k4


_rudder_compiled = njit(cache=True)(rudder_angle_after)


@njit(cache=True)
def actuator_stages(  # pragma: no cover - compiled
    n_p: float,
    n_s: float,
    d0: float,
    command: tuple[float, float, float],
    act: tuple[float, float, float, float, float, float],
    h: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
    """(thrust_port [N], thrust_starboard [N], rudder [rad]) at 0, h/2 and h into a step.

    The closed-form actuator evolution of :mod:`hqp_caging.sim.actuators` at the
    RK4 stage times (compiled; :meth:`Vessel._actuators_at` is the same for any time).

    Args:
        n_p: port motor speed at the step's start [-].
        n_s: starboard motor speed at the step's start [-].
        d0: rudder angle at the step's start [rad].
        command: held (port, starboard, rudder) command [-, -, rad].
        act: (T_fwd [N], T_rev [N], exp(-h / (2 tau_m)), exp(-h / tau_m), rudder rate
            [rad/s], rudder time constant [s]).
        h: step [s].
    """
    cp, cs, cd = command
    tf, tr, eh, ef, rate, tau = act
    p1 = cp + (n_p - cp) * eh
    s1 = cs + (n_s - cs) * eh
    p2 = cp + (n_p - cp) * ef
    s2 = cs + (n_s - cs) * ef
    if cd == d0:
        d1 = d0
        d2 = d0
    else:
        d1 = _rudder_compiled(d0, cd, rate, tau, 0.5 * h)
        d2 = _rudder_compiled(d0, cd, rate, tau, h)
    return (
        (
            (tf if n_p >= 0.0 else tr) * n_p * abs(n_p),
            (tf if n_s >= 0.0 else tr) * n_s * abs(n_s),
            d0,
        ),
        ((tf if p1 >= 0.0 else tr) * p1 * abs(p1), (tf if s1 >= 0.0 else tr) * s1 * abs(s1), d1),
        ((tf if p2 >= 0.0 else tr) * p2 * abs(p2), (tf if s2 >= 0.0 else tr) * s2 * abs(s2), d2),
    )


@njit(cache=True)
def step_hull(  # pragma: no cover - compiled
    coef: HullCoefficients,
    env: HullEnv,
    state: State6,
    actuators: tuple[float, float, float],
    command: tuple[float, float, float],
    act: tuple[float, float, float, float, float, float],
    h: float,
    load: HeldLoad,
) -> HullStep:
    """:func:`actuator_stages` then :func:`rk4_hull`, in one compiled call.

    Args:
        coef: :func:`hull_coefficients` of the hull.
        env: current and wind held over the step.
        state: (x, y, psi, u, v, r) at the step's start.
        actuators: (port motor, starboard motor, rudder [rad]) at the step's start.
        command: held (port, starboard, rudder) command.
        act: see :func:`actuator_stages`.
        h: step [s].
        load: :data:`HeldLoad`.
    """
    a0, a1, a2 = actuator_stages(actuators[0], actuators[1], actuators[2], command, act, h)
    x, y, psi, u, v, r = state
    return rk4_hull(coef, env, x, y, psi, u, v, r, a0, a1, a2, h, load)


light_cache_load(_hull_rhs_compiled, _stage, rk4_hull, _rudder_compiled, actuator_stages, step_hull)


def warm_up() -> None:
    """Load (after a fresh install: compile) :func:`step_hull` now (see :mod:`.jit`)."""
    warm_up_once("step_hull", _first_step)


def _first_step() -> None:
    """One :func:`step_hull` (and so :func:`rk4_hull`) call with the simulator's argument types."""
    coef = hull_coefficients(qboat_params())
    env = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, False)
    zero = (0.0, 0.0, 0.0)
    state = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    par = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    step_hull(coef, env, state, zero, ActuatorCommand(0.0, 0.0, 0.1), par, 0.1, NO_LOAD)
    rk4_hull(coef, env, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, zero, zero, zero, 0.1, NO_LOAD)


def held_wrench(load: HeldLoad, psi: float) -> tuple[float, float, float]:
    """Body wrench (X [N], Y [N], N [N m]) of a :data:`HeldLoad` at heading ``psi`` [rad]."""
    fx, fy, la, lb = load
    c, s = math.cos(psi), math.sin(psi)
    return c * fx + s * fy, c * fy - s * fx, c * la - s * lb


def _check_pose(field: str, values: Sequence[float]) -> tuple[float, float, float]:
    if len(values) != 3 or not all(
        isinstance(v, (int, float)) and math.isfinite(v) for v in values
    ):
        raise ConfigError(field, values, "expected three finite numbers")
    return float(values[0]), float(values[1]), float(values[2])


class Vessel:
    """One hull: state, actuators, model right-hand side and dense output.

    Args:
        name: identifier, e.g. ``"port"``.
        params: model coefficients (QBoat-I by default).
        eta: initial pose (x [m], y [m], psi [rad]).
        nu: initial velocity (u [m/s], v [m/s], r [rad/s]).
        external_force: optional hook ``(t, eta, nu) -> (X, Y, N)`` [N, N, N m] in the
            body frame, evaluated at every integrator stage.

    Raises:
        ConfigError: for a non-finite initial pose or velocity.
    """

    def __init__(
        self,
        name: str,
        params: VesselParams | None = None,
        eta: Sequence[float] = (0.0, 0.0, 0.0),
        nu: Sequence[float] = (0.0, 0.0, 0.0),
        external_force: ExternalForce | None = None,
    ) -> None:
        self.name = name
        self.params = qboat_params() if params is None else params
        self.external_force = external_force
        p = self.params
        self._coef = hull_coefficients(p)
        self._t_fwd = p.thrust_forward
        self._t_rev = p.thrust_reverse
        self._inv_tau_m = 1.0 / p.motor_time_constant
        self._delta_max = p.rudder_max_angle
        self._delta_rate = p.rudder_rate
        self._delta_tau = p.rudder_time_constant
        self._decay_h = -1.0
        self._decay_half = 1.0
        self._decay_full = 1.0
        self._act = (0.0, 0.0, 1.0, 1.0, 0.0, 0.0)
        # actuator states and held commands
        self.motor_port = 0.0
        self.motor_starboard = 0.0
        self.rudder = 0.0
        self.command = ActuatorCommand(0.0, 0.0, 0.0)
        warm_up()
        #: World-frame load held over the next step (set by a coupling before it).
        self.held_load: HeldLoad = NO_LOAD
        self.state: list[float] = [0.0] * 6
        self.reset(eta, nu)

    # ------------------------------------------------------------------ state
    def reset(self, eta: Sequence[float], nu: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Place the hull at ``eta`` = (x, y, psi) [m, m, rad] with velocity ``nu`` (u, v, r).

        Raises:
            ConfigError: for a non-finite pose or velocity.
        """
        x, y, psi = _check_pose("eta", eta)
        u, v, r = _check_pose("nu", nu)
        self.state = [x, y, wrap_angle(psi), u, v, r]
        self._t0 = 0.0
        self._h = 0.0
        self._x0: list[float] = list(self.state)
        self._k0: Sequence[float] = (0.0,) * 6
        self._k1: Sequence[float] = (0.0,) * 6
        self._have_step = False
        self._env: HullEnv = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, False)
        self._stage_cache: dict[float, tuple[float, float, float]] = {}

    @property
    def eta(self) -> tuple[float, float, float]:
        """Pose (x [m], y [m], psi [rad], wrapped)."""
        s = self.state
        return s[0], s[1], s[2]

    @property
    def nu(self) -> tuple[float, float, float]:
        """Body velocity (u [m/s], v [m/s], r [rad/s])."""
        s = self.state
        return s[3], s[4], s[5]

    def velocity_world(self) -> tuple[float, float]:
        """Velocity over ground in the world frame (vx, vy) [m/s]."""
        _, _, psi, u, v, _ = self.state
        c = math.cos(psi)
        s = math.sin(psi)
        return c * u - s * v, s * u + c * v

    def thrusts(self) -> tuple[float, float]:
        """Current thrust of the (port, starboard) thrusters [N]."""
        tf, tr = self._t_fwd, self._t_rev
        n_p, n_s = self.motor_port, self.motor_starboard
        return (tf if n_p >= 0.0 else tr) * n_p * abs(n_p), (tf if n_s >= 0.0 else tr) * n_s * abs(
            n_s
        )

    def kinetic_energy(self) -> float:
        """Kinetic energy 1/2 nu^T M nu of hull and added mass, relative to the ground [J]."""
        p = self.params
        _, _, _, u, v, r = self.state
        return 0.5 * (p.m11 * u * u + p.m22 * v * v + p.m33 * r * r)

    # ------------------------------------------------------------- actuators
    def set_actuators(self, port: float, starboard: float, rudder: float) -> bool:
        """Hold new actuator commands until the next call.

        Args:
            port: port motor command, clipped to [-1, 1] [-].
            starboard: starboard motor command, clipped to [-1, 1] [-].
            rudder: rudder angle command, clipped to +-rudder_max_angle [rad].

        Returns:
            True if applied; False if a value was NaN or infinite, in which case the
            previous commands are kept and the reason is logged.
        """
        if not (math.isfinite(port) and math.isfinite(starboard) and math.isfinite(rudder)):
            logger.warning(
                "%s: actuator command (%r, %r, %r) is not finite; holding %r",
                self.name,
                port,
                starboard,
                rudder,
                self.command,
            )
            return False
        dm = self._delta_max
        self.command = ActuatorCommand(
            -1.0 if port < -1.0 else (1.0 if port > 1.0 else port),
            -1.0 if starboard < -1.0 else (1.0 if starboard > 1.0 else starboard),
            -dm if rudder < -dm else (dm if rudder > dm else rudder),
        )
        self._stage_cache.clear()
        return True

    def apply(self, command: ActuatorCommand) -> bool:
        """Hold an :class:`ActuatorCommand` (see :meth:`set_actuators`)."""
        port, starboard, rudder = command
        dm = self._delta_max
        if (
            -1.0 <= port <= 1.0 and -1.0 <= starboard <= 1.0 and -dm <= rudder <= dm
        ):  # finite and within limits (NaN fails every comparison): keep it as it is
            self.command = command
            self._stage_cache.clear()
            return True
        return self.set_actuators(port, starboard, rudder)

    def _actuators_at(self, tau: float) -> tuple[float, float, float]:
        """(thrust_port [N], thrust_starboard [N], rudder [rad]) at ``tau`` [s] into the step."""
        cache = self._stage_cache
        hit = cache.get(tau)
        if hit is not None:
            return hit
        cmd = self.command
        if tau <= 0.0:
            n_p = self.motor_port
            n_s = self.motor_starboard
            delta = self.rudder
        else:
            decay = math.exp(-tau * self._inv_tau_m)
            n_p = cmd.port + (self.motor_port - cmd.port) * decay
            n_s = cmd.starboard + (self.motor_starboard - cmd.starboard) * decay
            delta = rudder_angle_after(
                self.rudder, cmd.rudder, self._delta_rate, self._delta_tau, tau
            )
        tf, tr = self._t_fwd, self._t_rev
        act = (
            (tf if n_p >= 0.0 else tr) * n_p * abs(n_p),
            (tf if n_s >= 0.0 else tr) * n_s * abs(n_s),
            delta,
        )
        cache[tau] = act
        return act

    # ------------------------------------------------------------- dynamics
    def begin_step(self, t0: float, h: float, environment: Environment) -> None:
        """Prepare a step from ``t0`` of length ``h`` [s]: sample current and wind here and now."""
        self._t0 = t0
        self._h = h
        self._stage_cache.clear()
        s = self.state
        self._env = environment.hull_env(t0, s[0], s[1])
        if h != self._decay_h:
            self._decay_h = h
            self._decay_half = math.exp(-0.5 * h * self._inv_tau_m)
            self._decay_full = self._decay_half * self._decay_half
            self._act = (
                float(self._t_fwd),
                float(self._t_rev),
                self._decay_half,
                self._decay_full,
                float(self._delta_rate),
                float(self._delta_tau),
            )

    def rates(self, t: float, s: Sequence[float]) -> list[float]:
        """Right-hand side [eta_dot, nu_dot] at ``t`` [s] and state ``s``, held load and hook.

        Valid inside the step prepared by :meth:`begin_step`.
        """
        hook = self.external_force
        xe, ye, ne = held_wrench(self.held_load, s[2])
        if hook is not None:
            ext = hook(t, (s[0], s[1], s[2]), (s[3], s[4], s[5]))
            xe, ye, ne = xe + ext[0], ye + ext[1], ne + ext[2]
        return self.rates_with(t, s, xe, ye, ne)

    def rates_with(
        self, t: float, s: Sequence[float], x_ext: float, y_ext: float, n_ext: float
    ) -> list[float]:
        """Right-hand side with an explicit body-frame external wrench (X, Y, N) [N, N, N m].

        Neither the hook nor the held load is added here (couplings call this directly).
        """
        t_p, t_s, delta = self._actuators_at(t - self._t0)
        return list(
            hull_rhs(
                self._coef, self._env, s[2], s[3], s[4], s[5], t_p, t_s, delta, x_ext, y_ext, n_ext
            )
        )

    def step_rk4(self, h: float) -> None:
        """One classical RK4 step of ``h`` [s] of this hull alone (after :meth:`begin_step`).

        Without a hook: the compiled :func:`rk4_hull` with the :attr:`held_load`
        (the simulator's hot path); with a hook: the registry's generic RK4 on
        :meth:`rates`. Both are the same arithmetic on the same :func:`hull_rhs`.
        """
        if self.external_force is not None:
            self.end_step(*rk4_step(self.rates, self._t0, self.state, h))
            return
        if h == self._decay_h:
            s = self.state
            x_new, k1, k4 = step_hull(
                self._coef,
                self._env,
                (s[0], s[1], s[2], s[3], s[4], s[5]),
                (self.motor_port, self.motor_starboard, self.rudder),
                self.command,
                self._act,
                h,
                self.held_load,
            )
        else:
            a0, a1, a2 = self._actuators_at(0.0), self._actuators_at(0.5 * h), self._actuators_at(h)
            x, y, psi, u, v, r = self.state
            x_new, k1, k4 = rk4_hull(
                self._coef, self._env, x, y, psi, u, v, r, a0, a1, a2, h, self.held_load
            )
        self.end_step(x_new, k1, k4)

    def end_step(
        self, x_new: Sequence[float], k_start: Sequence[float], k_end: Sequence[float]
    ) -> None:
        """Commit a step: new state, actuator states at the step's end, dense-output data."""
        h = self._h
        self._x0 = self.state
        self._k0 = k_start
        self._k1 = k_end
        cmd = self.command
        decay = self._decay_full if h == self._decay_h else math.exp(-h * self._inv_tau_m)
        self.motor_port = cmd.port + (self.motor_port - cmd.port) * decay
        self.motor_starboard = cmd.starboard + (self.motor_starboard - cmd.starboard) * decay
        if cmd.rudder != self.rudder:
            self.rudder = rudder_angle_after(
                self.rudder, cmd.rudder, self._delta_rate, self._delta_tau, h
            )
        psi = x_new[2]
        if psi > math.pi or psi <= -math.pi:
            psi = wrap_angle(psi)
        self.state = [x_new[0], x_new[1], psi, x_new[3], x_new[4], x_new[5]]
        self._have_step = True
        self._stage_cache.clear()

    # ---------------------------------------------------------- dense output
    def dense(self, t: float) -> tuple[float, float, float, float, float, float]:
        """State (x, y, psi, u, v, r) at time ``t`` [s] inside the last step (cubic Hermite).

        Before the first step, or outside the last step, the nearest end is returned.
        """
        if not self._have_step:
            s = self.state
            return s[0], s[1], s[2], s[3], s[4], s[5]
        h = self._h
        sf = (t - self._t0) / h
        if sf >= _END:
            s = self.state
            return s[0], s[1], s[2], s[3], s[4], s[5]
        x0, x1, k0, k1 = self._x0, self.state, self._k0, self._k1
        if sf <= 0.0:
            return x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]
        s2 = sf * sf
        s3 = s2 * sf
        h00 = 2.0 * s3 - 3.0 * s2 + 1.0
        h01 = 1.0 - h00
        h10 = (s3 - 2.0 * s2 + sf) * h
        h11 = (s3 - s2) * h
        out = [h00 * x0[i] + h01 * x1[i] + h10 * k0[i] + h11 * k1[i] for i in range(6)]
        # psi: interpolate across the +-pi seam on the unwrapped end value
        d = x1[2] - x0[2]
        if d > math.pi or d < -math.pi:
            out[2] += h01 * (wrap_angle(d) - d)
        psi = out[2]
        if psi > math.pi or psi <= -math.pi:
            psi = wrap_angle(psi)
        return out[0], out[1], psi, out[3], out[4], out[5]

    def dense_pose(self, t: float) -> tuple[float, float, float]:
        """Pose (x, y, psi) at time ``t`` [s] inside the last step (see :meth:`dense`)."""
        if not self._have_step:
            s = self.state
            return s[0], s[1], s[2]
        sf = (t - self._t0) / self._h
        x0, x1 = self._x0, self.state
        if sf >= _END:
            return x1[0], x1[1], x1[2]
        if sf <= 0.0:
            return x0[0], x0[1], x0[2]
        k0, k1, h = self._k0, self._k1, self._h
        s2 = sf * sf
        s3 = s2 * sf
        h00 = 2.0 * s3 - 3.0 * s2 + 1.0
        h01 = 1.0 - h00
        h10 = (s3 - 2.0 * s2 + sf) * h
        h11 = (s3 - s2) * h
        d = x1[2] - x0[2]
        p1 = x1[2] if -math.pi <= d <= math.pi else x0[2] + wrap_angle(d)
        psi = h00 * x0[2] + h01 * p1 + h10 * k0[2] + h11 * k1[2]
        if psi > math.pi or psi <= -math.pi:
            psi = wrap_angle(psi)
        return (
            h00 * x0[0] + h01 * x1[0] + h10 * k0[0] + h11 * k1[0],
            h00 * x0[1] + h01 * x1[1] + h10 * k0[1] + h11 * k1[1],
            psi,
        )

    def step_data(
        self,
    ) -> tuple[float, float, list[float], list[float], Sequence[float], Sequence[float]]:
        """Dense-output data of the last step: (t0 [s], h [s], x0, x1, k0, k1).

        x0, x1 are the states at t0 and t0 + h, k0, k1 the slopes there (see
        :meth:`dense`). Before the first step h = 0, x0 = x1 = the state and the
        slopes are zero.
        """
        if not self._have_step:
            return self._t0, 0.0, self.state, self.state, [0.0] * 6, [0.0] * 6
        return self._t0, self._h, self._x0, self.state, self._k0, self._k1

    def imu_truth(self, t: float) -> tuple[float, float, float]:
        """True yaw rate [rad/s] and body specific force (a_x, a_y) [m/s^2] at time ``t`` [s].

        a_x = u_dot - r v and a_y = v_dot + r u are the accelerations of the centre
        of gravity in the body axes (the IMU is taken there). Inside the last step
        r, u, v are cubic-Hermite interpolated and u_dot, v_dot linearly between
        the step's end slopes; before the first step u_dot = v_dot = 0.
        """
        if not self._have_step:
            _, _, _, u, v, r = self.state
            return r, -r * v, r * u
        h = self._h
        sf = (t - self._t0) / h
        sf = 0.0 if sf < 0.0 else (1.0 if sf > 1.0 else sf)
        x0, x1, k0, k1 = self._x0, self.state, self._k0, self._k1
        s2 = sf * sf
        s3 = s2 * sf
        h00 = 2.0 * s3 - 3.0 * s2 + 1.0
        h01 = 1.0 - h00
        h10 = (s3 - 2.0 * s2 + sf) * h
        h11 = (s3 - s2) * h
        u = h00 * x0[3] + h01 * x1[3] + h10 * k0[3] + h11 * k1[3]
        v = h00 * x0[4] + h01 * x1[4] + h10 * k0[4] + h11 * k1[4]
        r = h00 * x0[5] + h01 * x1[5] + h10 * k0[5] + h11 * k1[5]
        w = 1.0 - sf
        return r, w * k0[3] + sf * k1[3] - r * v, w * k0[4] + sf * k1[4] + r * u
