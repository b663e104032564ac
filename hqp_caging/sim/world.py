"""The physical world: hulls, couplings between them, environment, fixed-step integration.

:class:`World` advances every vessel (and every :class:`Coupling`, e.g. a
rope with its own states) by one fixed step ``dt`` [s] of a registered
integrator (:mod:`hqp_caging.sim.integrators`). Without couplings each hull
is integrated on its own (same result, fewer list operations); with couplings
all states are stacked and integrated together, so that interaction forces
are evaluated at every stage on consistent states of all bodies (this is how
the lumped-mass rope and the floating object will be stepped with the hulls).

Time is counted in whole steps (t = t_start + k dt), so it does not drift.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Protocol

from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.hull import STERN_ATTACHMENT
from hqp_caging.sim.environment import Environment
from hqp_caging.sim.integrators import Integrator, get_integrator
from hqp_caging.sim.vessel import NO_LOAD, Vessel, held_wrench, point_force_to_body

__all__ = [
    "DEFAULT_DT",
    "Coupling",
    "ElasticTether",
    "PreStep",
    "World",
    "check_time_step",
]

#: Default dynamics step [s]: RK4 at 10 Hz, one step per 10 Hz control period.
#: The fastest hull mode is the sway-yaw mode at about 1.9 /s at top speed
#: (|lambda dt| = 0.19, far inside RK4's stability limit of 2.8); the motor
#: lag (0.2 s) and the rudder servo (0.1 s, rate-limited) are evaluated in
#: closed form, so they impose no step limit (the convergence test in
#: tests/sim checks fourth order against a fine-step reference). A stiff
#: coupling may need a smaller step: ``dt`` is configurable.
DEFAULT_DT = 0.1


def check_time_step(dt: float, field: str = "dt") -> float:
    """Validate a time step [s].

    Raises:
        ConfigError: naming ``field`` unless ``dt`` is a finite number > 0.
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
        raise ConfigError(field, dt, "must be a finite time step > 0 [s]")
    return float(dt)


#: ``pre_step(t0, vessels)``: called at the start of every world step, before any hull
#: moves (t0 [s], the vessels with their start-of-step states); it may set each
#: vessel's :attr:`~hqp_caging.sim.vessel.Vessel.held_load` for the step.
PreStep = Callable[[float, Sequence[Vessel]], None]


class Coupling(Protocol):
    """Something that acts on several vessels at once and may have its own states.

    A coupling is evaluated at every integrator stage with the stage states of
    all vessels (``[x, y, psi, u, v, r]`` each, in the world's vessel order) and
    its own stage state; it adds the body-frame wrench (X, Y, N) it exerts on
    each vessel into ``wrenches[i]`` and returns the time derivative of its own
    state. A massless link has ``n_states == 0``.
    """

    @property
    def n_states(self) -> int:
        """Number of own states."""
        ...

    def initial_state(self) -> list[float]:
        """Own state at the start."""
        ...

    def evaluate(
        self,
        t: float,
        vessel_states: Sequence[Sequence[float]],
        state: Sequence[float],
        wrenches: list[list[float]],
    ) -> list[float]:
        """Add the wrench on each vessel into ``wrenches`` and return d(state)/dt."""
        ...

    def commit(self, state: Sequence[float]) -> None:
        """Receive the own state at the end of a step."""
        ...


class ElasticTether:
    """Massless, tension-only spring-damper between a point on each of two vessels.

    A placeholder for the rope in tests and studies that need a tow line (the
    lumped-mass rope is a separate model). Tension
    T = max(0, k (d - L0) + c d_dot) when d > L0, else 0, along the line
    between the two points.

    Args:
        i: index of the first vessel in the world.
        j: index of the second vessel.
        rest_length: L0 [m].
        stiffness: k [N/m].
        damping: c [N s/m].
        point_i: body point of the first vessel [m] (default: its stern, :data:`STERN_ATTACHMENT`).
        point_j: body point of the second vessel [m].
    """

    n_states = 0

    def __init__(
        self,
        i: int,
        j: int,
        rest_length: float,
        stiffness: float,
        damping: float = 0.0,
        point_i: tuple[float, float] = STERN_ATTACHMENT,
        point_j: tuple[float, float] = STERN_ATTACHMENT,
    ) -> None:
        if i == j:
            raise ConfigError("tether.j", j, "must differ from i")
        for name, value in (("rest_length", rest_length), ("stiffness", stiffness)):
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"tether.{name}", value, "must be a finite number > 0")
        if not (math.isfinite(damping) and damping >= 0.0):
            raise ConfigError("tether.damping", damping, "must be a finite number >= 0")
        self.i, self.j = i, j
        self.rest_length = rest_length
        self.stiffness = stiffness
        self.damping = damping
        self.point_i = point_i
        self.point_j = point_j
        self.tension = 0.0

    def initial_state(self) -> list[float]:
        """No own state."""
        return []

    @staticmethod
    def _point(s: Sequence[float], p: tuple[float, float]) -> tuple[float, float, float, float]:
        _, _, psi, u, v, r = s
        c = math.cos(psi)
        sn = math.sin(psi)
        px, py = p
        bu = u - r * py
        bv = v + r * px
        return s[0] + c * px - sn * py, s[1] + sn * px + c * py, c * bu - sn * bv, sn * bu + c * bv

    def evaluate(
        self,
        t: float,
        vessel_states: Sequence[Sequence[float]],
        state: Sequence[float],
        wrenches: list[list[float]],
    ) -> list[float]:
        """Add the tension on both vessels; no own derivative."""
        si = vessel_states[self.i]
        sj = vessel_states[self.j]
        xi, yi, vxi, vyi = self._point(si, self.point_i)
        xj, yj, vxj, vyj = self._point(sj, self.point_j)
        dx, dy = xj - xi, yj - yi
        d = math.hypot(dx, dy)
        tension = 0.0
        if d > self.rest_length:
            ex, ey = dx / d, dy / d
            d_dot = (vxj - vxi) * ex + (vyj - vyi) * ey
            tension = max(0.0, self.stiffness * (d - self.rest_length) + self.damping * d_dot)
            if tension > 0.0:
                wi = point_force_to_body(si[2], tension * ex, tension * ey, *self.point_i)
                wj = point_force_to_body(sj[2], -tension * ex, -tension * ey, *self.point_j)
                for k in range(3):
                    wrenches[self.i][k] += wi[k]
                    wrenches[self.j][k] += wj[k]
        self.tension = tension
        return []

    def commit(self, state: Sequence[float]) -> None:
        """Nothing to store."""


class World:
    """Vessels, couplings and environment advanced together by fixed steps.

    Args:
        vessels: the hulls (names must be unique).
        environment: current and wind (calm by default).
        dt: dynamics step [s] (default :data:`DEFAULT_DT`).
        integrator: registered integrator name (``"rk4"``, ``"heun"``, ``"euler"``).
        couplings: interactions between vessels, integrated jointly with them.
        t0: start time [s].

    Raises:
        ConfigError: for a time step that is not > 0, an unknown integrator or a
            duplicate vessel name.
    """

    def __init__(
        self,
        vessels: Iterable[Vessel] = (),
        environment: Environment | None = None,
        *,
        dt: float = DEFAULT_DT,
        integrator: str = "rk4",
        couplings: Iterable[Coupling] = (),
        t0: float = 0.0,
    ) -> None:
        self.dt = check_time_step(dt)
        self.integrator: Integrator = get_integrator(integrator)
        self.environment = Environment() if environment is None else environment
        if not math.isfinite(t0):
            raise ConfigError("t0", t0, "must be finite [s]")
        self.t_start = float(t0)
        self.steps = 0
        self.t = self.t_start
        self.vessels: list[Vessel] = []
        self.couplings: list[Coupling] = []
        self._coupling_states: list[list[float]] = []
        self._pre_steps: list[PreStep] = []
        for vessel in vessels:
            self.add_vessel(vessel)
        for coupling in couplings:
            self.add_coupling(coupling)

    def add_vessel(self, vessel: Vessel) -> Vessel:
        """Add a hull; returns it.

        Raises:
            ConfigError: if a vessel of the same name is already in the world.
        """
        if any(v.name == vessel.name for v in self.vessels):
            raise ConfigError("vessel.name", vessel.name, "duplicate vessel name")
        self.vessels.append(vessel)
        return vessel

    def add_coupling(self, coupling: Coupling) -> Coupling:
        """Add an interaction integrated jointly with the vessels; returns it."""
        self.couplings.append(coupling)
        self._coupling_states.append(list(coupling.initial_state()))
        return coupling

    def add_pre_step(self, fn: PreStep) -> None:
        """Call ``fn(t0, vessels)`` at the start of every step, in the order added.

        For interactions stepped outside the integrator that act on the hulls as
        a load held over the step (the rope: :meth:`RopeCoupling.install`).
        """
        self._pre_steps.append(fn)

    def vessel(self, name: str) -> Vessel:
        """The vessel called ``name``.

        Raises:
            ConfigError: if there is none.
        """
        for v in self.vessels:
            if v.name == name:
                return v
        raise ConfigError("vessel", name, f"no such vessel; have {[v.name for v in self.vessels]}")

    def coupling_state(self, index: int) -> list[float]:
        """Own state of coupling ``index`` (a copy)."""
        return list(self._coupling_states[index])

    def step(self) -> None:
        """Advance every vessel and coupling by one step ``dt``."""
        t0 = self.t
        h = self.dt
        env = self.environment
        step = self.integrator.step
        for v in self.vessels:
            v.begin_step(t0, h, env)
        for fn in self._pre_steps:
            fn(t0, self.vessels)
        if not self.couplings:
            if self.integrator.name == "rk4":
                for v in self.vessels:
                    v.step_rk4(h)
            else:
                for v in self.vessels:
                    x_new, k_start, k_end = step(v.rates, t0, v.state, h)
                    v.end_step(x_new, k_start, k_end)
        else:
            x0: list[float] = []
            for v in self.vessels:
                x0.extend(v.state)
            for cs in self._coupling_states:
                x0.extend(cs)
            x_new, k_start, k_end = step(self._joint_rates, t0, x0, h)
            off = 0
            for v in self.vessels:
                sl = slice(off, off + 6)
                v.end_step(x_new[sl], k_start[sl], k_end[sl])
                off += 6
            for i, c in enumerate(self.couplings):
                n = len(self._coupling_states[i])
                self._coupling_states[i] = x_new[off : off + n]
                c.commit(self._coupling_states[i])
                off += n
        env.advance(t0, h)
        self.steps += 1
        self.t = self.t_start + self.steps * h

    def _joint_rates(self, t: float, x: Sequence[float]) -> list[float]:
        """Stacked right-hand side of all vessels and couplings."""
        vessels = self.vessels
        n = len(vessels)
        states = [x[6 * i : 6 * i + 6] for i in range(n)]
        wrenches = [[0.0, 0.0, 0.0] for _ in range(n)]
        own: list[float] = []
        off = 6 * n
        for c, cs in zip(self.couplings, self._coupling_states, strict=True):
            k = len(cs)
            own.extend(c.evaluate(t, states, x[off : off + k], wrenches))
            off += k
        out: list[float] = []
        for v, s, w in zip(vessels, states, wrenches, strict=True):
            if v.held_load is not NO_LOAD:
                e = held_wrench(v.held_load, s[2])
                w[0] += e[0]
                w[1] += e[1]
                w[2] += e[2]
            hook = v.external_force
            if hook is not None:
                e = hook(t, (s[0], s[1], s[2]), (s[3], s[4], s[5]))
                w[0] += e[0]
                w[1] += e[1]
                w[2] += e[2]
            out.extend(v.rates_with(t, s, w[0], w[1], w[2]))
        out.extend(own)
        return out
