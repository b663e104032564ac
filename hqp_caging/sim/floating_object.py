"""The floating object to be caged, its contact with the hulls, and the active target.

Object model: a floating disk (a round float, a buoy, a boom section) of
radius R, mass m and draft T, moving in the horizontal plane (no rotation: a
disk in contact with a rope or a hull is pushed through its centre). Forces:

* water drag relative to the current, quadratic with a small linear floor:
  F_w = -c_w (|w| + w0) w, w = v - v_current, with
  c_w = 1/2 rho_w (C_D 2 R T + C_f pi R^2) (form drag on the submerged
  frontal area plus skin friction on the bottom);
* wind drag on the part above water: F_a = c_a (|w_a| + w0) w_a,
  w_a = v_wind - v, c_a = 1/2 rho_a C_Da 2 R freeboard;
* contact with rope segments and hulls: penalty springs with damping along
  the contact normal, force lambda = max(0, -k_c g - c_c g_dot) for a gap g < 0.

The mass includes added mass: m_eff = m (1 + C_a). Defaults: R = 0.4 m, m = 10 kg
give T = m / (rho_w pi R^2) = 2.0 cm; at 1 m/s through the water the drag is
c_w = 1/2 998 (1.0 * 0.8 * 0.020 + 0.004 * 0.50) = 9.0 N s^2/m^2, and a 5 m/s
wind pushes with 1.2 N, so the object drifts downwind at about 0.35 m/s relative
to the water (a light, high-windage float; raise the draft for a heavier one).

Contact stiffness: the disk must neither pass through a rope moving at
1.5 m/s (relative speed up to 3 m/s when both move) nor make the hull coupling
stiff. Bound: an elastic impact at relative speed v_rel would store
1/2 m_eff v_rel^2 in the spring, 13 cm of overlap at 1.5 m/s with
k_c = 2000 N/m and m_eff = 15 kg (26 cm at 3 m/s), below R = 0.4 m; the
implicit step makes impacts nearly inelastic and the light rope yields, so the
overlaps stay far below that bound (tests/sim/test_rope_contact.py and
tests/sim/test_object.py bound them). The hull sees at most k_c in series
with the object's inertia over a step (m_eff / h^2 = 1500 N/m at
h = 0.1 s), far below the explicit-coupling limit 2 m_hull / h^2 (see :mod:`hqp_caging.sim.rope`).

The object is integrated implicitly (linearised backward Euler) either inside
the rope's solve (:class:`hqp_caging.sim.rope.RopeCoupling`, when there is a
rope) or by :class:`ObjectCoupling` (an object without a rope, contact with
the hulls only). Hull shape for contact: a capsule (a segment along the hull's
centre line of length L - B with radius B/2: 2.1 m x 0.7 m for the QBoat-I).

:class:`ActiveTarget` is the object's GPS beacon of the paper's section VI:
it broadcasts its own noisy position at a configurable rate, seeded.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from hqp_caging.errors import ConfigError
from hqp_caging.errors import require_finite as _finite
from hqp_caging.errors import require_nonnegative as _nonnegative
from hqp_caging.errors import require_positive as _positive
from hqp_caging.interfaces.hull import HullFigures, VesselParams
from hqp_caging.sim.noise import NoiseStream, make_rng
from hqp_caging.sim.vessel import point_force_to_body
from hqp_caging.sim.world import World

__all__ = [
    "ActiveTarget",
    "ActiveTargetConfig",
    "HullContact",
    "HullShape",
    "ObjectConfig",
    "ObjectCoupling",
    "TargetFix",
    "free_drift",
    "hull_contact",
    "object_drag",
]

_NAN = math.nan


@dataclass(frozen=True)
class ObjectConfig:
    """Floating disk: size, mass, drag and contact.

    Attributes:
        radius: R [m].
        mass: m [kg].
        draft: submerged depth T [m] (None: from flotation, m / (rho_w pi R^2)).
        freeboard: height above water that catches the wind [m].
        drag_coefficient: form drag C_D on the submerged frontal area 2 R T [-].
        skin_friction: C_f on the wetted bottom pi R^2 [-].
        wind_drag_coefficient: C_Da on the area above water 2 R freeboard [-].
        added_mass_coefficient: C_a, added mass / mass in the horizontal plane [-]
            (1 for a deep vertical cylinder; a shallow disk has less).
        rho_water: [kg/m^3].
        rho_air: [kg/m^3].
        contact_stiffness: k_c of the penalty contact with rope and hulls [N/m].
        contact_damping: c_c [N s/m] (None: damping ratio 0.5 on m_eff,
            c_c = sqrt(k_c m_eff)).
        drag_floor_speed: w0, linear floor of the quadratic drags [m/s].

    Raises:
        ConfigError: naming the field (``object.<name>``) for an invalid value.
    """

    radius: float = 0.4
    mass: float = 10.0
    draft: float | None = None
    freeboard: float = 0.05
    drag_coefficient: float = 1.0
    skin_friction: float = 0.004
    wind_drag_coefficient: float = 1.0
    added_mass_coefficient: float = 0.5
    rho_water: float = 998.0
    rho_air: float = 1.204
    contact_stiffness: float = 2000.0
    contact_damping: float | None = None
    drag_floor_speed: float = 0.02

    def __post_init__(self) -> None:
        for name in ("radius", "mass", "rho_water", "rho_air", "contact_stiffness"):
            _positive(f"object.{name}", getattr(self, name))
        for name in (
            "freeboard",
            "drag_coefficient",
            "skin_friction",
            "wind_drag_coefficient",
            "added_mass_coefficient",
            "drag_floor_speed",
        ):
            _nonnegative(f"object.{name}", getattr(self, name))
        if self.draft is not None:
            _positive("object.draft", self.draft)
        if self.contact_damping is not None:
            _nonnegative("object.contact_damping", self.contact_damping)

    @cached_property
    def effective_draft(self) -> float:
        """Draft T [m] (given, or from flotation)."""
        if self.draft is not None:
            return self.draft
        return self.mass / (self.rho_water * math.pi * self.radius**2)

    @cached_property
    def effective_mass(self) -> float:
        """Mass with added mass, m (1 + C_a) [kg]."""
        return self.mass * (1.0 + self.added_mass_coefficient)

    @cached_property
    def water_drag(self) -> float:
        """c_w [N s^2/m^2]: F = -c_w |w| w through the water."""
        r = self.radius
        return (
            0.5
            * self.rho_water
            * (
                self.drag_coefficient * 2.0 * r * self.effective_draft
                + self.skin_friction * math.pi * r * r
            )
        )

    @cached_property
    def air_drag(self) -> float:
        """c_a [N s^2/m^2]: F = c_a |w_a| w_a from the wind."""
        return 0.5 * self.rho_air * self.wind_drag_coefficient * 2.0 * self.radius * self.freeboard

    @cached_property
    def damping(self) -> float:
        """Contact damping c_c [N s/m]."""
        if self.contact_damping is not None:
            return self.contact_damping
        return math.sqrt(self.contact_stiffness * self.effective_mass)


def object_drag(
    cfg: ObjectConfig,
    vx: float,
    vy: float,
    current: tuple[float, float],
    wind: tuple[float, float],
) -> tuple[float, float, float, float, float]:
    """Water and wind drag on the object and their velocity Jacobian.

    Args:
        cfg: the object.
        vx: velocity east [m/s].
        vy: velocity north [m/s].
        current: water velocity (vx, vy) [m/s].
        wind: air velocity (vx, vy) [m/s].

    Returns:
        (Fx, Fy, Dxx, Dxy, Dyy): the force [N] and D = -dF/dv [N s/m] (symmetric,
        positive semi-definite).
    """
    w0 = cfg.drag_floor_speed
    fx = fy = dxx = dxy = dyy = 0.0
    for coef, wx, wy, sign in (
        (cfg.water_drag, vx - current[0], vy - current[1], -1.0),
        (cfg.air_drag, wind[0] - vx, wind[1] - vy, 1.0),
    ):
        if coef == 0.0:
            continue
        s = math.hypot(wx, wy)
        a = coef * (s + w0)
        fx += sign * a * wx
        fy += sign * a * wy
        # d(|w| w)/dw = |w| I + w w^T / |w|; dw/dv = -sign
        b = coef / s if s > 1e-12 else 0.0
        dxx += a + b * wx * wx
        dxy += b * wx * wy
        dyy += a + b * wy * wy
    return fx, fy, dxx, dxy, dyy


def free_drift(
    cfg: ObjectConfig,
    current: tuple[float, float],
    wind: tuple[float, float],
    tol_mps: float = 1e-9,
) -> tuple[float, float]:
    """The object's steady free drift over ground [m/s] in a uniform current and wind.

    The velocity where the water drag balances the wind's push
    (:func:`object_drag` zero), by Newton's method from the current
    (the drags are monotone in the velocity, so it converges).

    Args:
        cfg: the object.
        current: water velocity (vx, vy) [m/s].
        wind: air velocity (vx, vy) [m/s].
        tol_mps: stop when a step is below this [m/s].
    """
    vx, vy = float(current[0]), float(current[1])
    for _ in range(50):
        fx, fy, dxx, dxy, dyy = object_drag(cfg, vx, vy, current, wind)
        det = dxx * dyy - dxy * dxy
        if det <= 0.0:
            break
        # F(v + dv) ~ F - D dv = 0
        sx = (dyy * fx - dxy * fy) / det
        sy = (dxx * fy - dxy * fx) / det
        vx, vy = vx + sx, vy + sy
        if math.hypot(sx, sy) < tol_mps:
            break
    return (vx, vy)


@dataclass(frozen=True)
class HullShape:
    """Contact shape of a hull: a capsule along the centre line.

    Attributes:
        half_core: half length of the capsule's core segment [m] ((L - B) / 2).
        radius: capsule radius [m] (B / 2).
    """

    half_core: float
    radius: float

    @classmethod
    def of(cls, params: VesselParams, beam: float | None = None) -> HullShape:
        """The capsule of a hull of length ``params.length`` and beam B [m].

        ``beam`` defaults to the QBoat-I's (:class:`~hqp_caging.interfaces.hull.HullFigures`),
        since the model coefficients do not carry it.
        """
        b = HullFigures().beam if beam is None else _positive("hull.beam", beam)
        return cls(max(0.0, 0.5 * (params.length - b)), 0.5 * b)


class HullContact(NamedTuple):
    """Geometry of one object-hull contact candidate (world frame unless stated).

    Attributes:
        gap: distance between the surfaces [m] (< 0: overlap).
        nx: contact normal, from the hull towards the object (east).
        ny: contact normal (north).
        vx: velocity of the hull's surface point over ground (east) [m/s].
        vy: velocity of the hull's surface point (north) [m/s].
        px: body x of the contact point on the hull [m].
        py: body y of the contact point on the hull [m].
    """

    gap: float
    nx: float
    ny: float
    vx: float
    vy: float
    px: float
    py: float


def hull_contact(
    ox: float, oy: float, reach: float, state: Sequence[float], shape: HullShape
) -> HullContact:
    """Closest-point contact between a disk of radius ``reach`` at (ox, oy) and a hull.

    Args:
        ox: disk centre east [m].
        oy: disk centre north [m].
        reach: disk radius [m].
        state: hull state ``[x, y, psi, u, v, r]``.
        shape: hull capsule.
    """
    x, y, psi, u, v, r = state[0], state[1], state[2], state[3], state[4], state[5]
    c = math.cos(psi)
    s = math.sin(psi)
    dx, dy = ox - x, oy - y
    bx = c * dx + s * dy
    by = -s * dx + c * dy
    a = shape.half_core
    qx = -a if bx < -a else (a if bx > a else bx)
    nbx, nby = bx - qx, by
    d = math.hypot(nbx, nby)
    if d > 1e-12:
        nbx /= d
        nby /= d
    else:  # centre on the core line: push sideways
        nbx, nby = 0.0, 1.0
    px = qx + shape.radius * nbx
    py = shape.radius * nby
    # surface point velocity: body (u - r py, v + r px) rotated to the world
    bu = u - r * py
    bv = v + r * px
    return HullContact(
        d - shape.radius - reach,
        c * nbx - s * nby,
        s * nbx + c * nby,
        c * bu - s * bv,
        s * bu + c * bv,
        px,
        py,
    )


class ObjectCoupling:
    """A floating object without a rope: drift with current and wind, contact with the hulls.

    A :class:`hqp_caging.sim.world.Coupling` with no own integrator states: at the
    first stage of every world step it advances the object by one linearised
    backward-Euler step (2 x 2 solve, stable for any contact stiffness), with the
    hulls moving at their start-of-step velocities; the contact reactions are
    held on the hulls over the step (explicit for the hulls, stable while
    k_c h^2 / m_hull < 2; see :mod:`hqp_caging.sim.rope`).

    Args:
        world: the world the object floats in (its vessels, step and environment).
        config: the object.
        position: initial centre (x, y) [m].
        velocity: initial velocity [m/s] (None: drifting with the current at t0).
    """

    n_states = 0

    def __init__(
        self,
        world: World,
        config: ObjectConfig | None = None,
        position: Sequence[float] = (0.0, 0.0),
        velocity: Sequence[float] | None = None,
    ) -> None:
        self.world = world
        self.config = ObjectConfig() if config is None else config
        self._shapes = [HullShape.of(v.params) for v in world.vessels]
        px, py = _finite("object.x", position[0]), _finite("object.y", position[1])
        if velocity is None:
            cx, cy, _, _ = world.environment.current_at(world.t, px, py)
            velocity = (cx, cy)
        self.state = [px, py, _finite("object.vx", velocity[0]), _finite("object.vy", velocity[1])]
        self._loads: list[list[tuple[float, float, float, float]]] | None = None
        self.contact_force = 0.0

    @property
    def position(self) -> tuple[float, float]:
        """Centre (x, y) [m]."""
        return self.state[0], self.state[1]

    @property
    def velocity(self) -> tuple[float, float]:
        """Velocity (vx, vy) [m/s]."""
        return self.state[2], self.state[3]

    def initial_state(self) -> list[float]:
        """No integrator states (the object is stepped implicitly inside the coupling)."""
        return []

    def evaluate(
        self,
        t: float,
        vessel_states: Sequence[Sequence[float]],
        state: Sequence[float],
        wrenches: list[list[float]],
    ) -> list[float]:
        """Step the object at the first stage; add the held contact reactions to the hulls."""
        if self._loads is None:
            self._loads = self._step(t, vessel_states)
        for k, loads in enumerate(self._loads):
            if loads:
                psi = vessel_states[k][2]
                w = wrenches[k]
                for fx, fy, px, py in loads:
                    x_, y_, n_ = point_force_to_body(psi, fx, fy, px, py)
                    w[0] += x_
                    w[1] += y_
                    w[2] += n_
        return []

    def commit(self, state: Sequence[float]) -> None:
        """End of the step: the held loads are spent."""
        self._loads = None

    def _step(
        self, t: float, vessel_states: Sequence[Sequence[float]]
    ) -> list[list[tuple[float, float, float, float]]]:
        cfg = self.config
        h = self.world.dt
        env = self.world.environment
        ox, oy, vx, vy = self.state
        cx, cy, _, _ = env.current_at(t, ox, oy)
        wind = env.wind_at(t, ox, oy)
        fx, fy, dxx, dxy, dyy = object_drag(cfg, vx, vy, (cx, cy), wind)
        m = cfg.effective_mass
        kc, cc = cfg.contact_stiffness, cfg.damping
        s = h * h * kc + h * cc
        axx = m + h * dxx
        axy = h * dxy
        ayy = m + h * dyy
        bx, by = h * fx, h * fy
        contacts: list[HullContact] = []
        for k, st in enumerate(vessel_states):
            hc = hull_contact(ox, oy, cfg.radius, st, self._shapes[k])
            contacts.append(hc)
        active = [hc.gap - h * math.hypot(vx - hc.vx, vy - hc.vy) < 0.0 for hc in contacts]
        dvx = dvy = 0.0
        lam = [0.0] * len(contacts)
        for _ in range(4):
            a11, a12, a22, r1, r2 = axx, axy, ayy, bx, by
            for hc, on in zip(contacts, active, strict=True):
                if not on:
                    continue
                jv = hc.nx * (vx - hc.vx) + hc.ny * (vy - hc.vy)
                rc = h * (-kc * hc.gap - cc * jv - h * kc * jv)
                a11 += s * hc.nx * hc.nx
                a12 += s * hc.nx * hc.ny
                a22 += s * hc.ny * hc.ny
                r1 += rc * hc.nx
                r2 += rc * hc.ny
            det = a11 * a22 - a12 * a12
            dvx = (a22 * r1 - a12 * r2) / det
            dvy = (a11 * r2 - a12 * r1) / det
            vnx, vny = vx + dvx, vy + dvy
            changed = False
            for i, hc in enumerate(contacts):
                jv_new = hc.nx * (vnx - hc.vx) + hc.ny * (vny - hc.vy)
                lam[i] = -kc * (hc.gap + h * jv_new) - cc * jv_new
                on = lam[i] > 0.0
                if on != active[i]:
                    active[i] = on
                    changed = True
            if not changed:
                break
        vx += dvx
        vy += dvy
        self.state = [ox + h * vx, oy + h * vy, vx, vy]
        loads: list[list[tuple[float, float, float, float]]] = [[] for _ in vessel_states]
        total = 0.0
        for k, (hc, on) in enumerate(zip(contacts, active, strict=True)):
            if on and lam[k] > 0.0:
                loads[k].append((-lam[k] * hc.nx, -lam[k] * hc.ny, hc.px, hc.py))
                total += lam[k]
        self.contact_force = total
        return loads


class TargetFix(NamedTuple):
    """One position report of the active target.

    Attributes:
        t: measurement time [s].
        t_avail: time it is available to the vessels [s].
        x: reported east position [m].
        y: reported north position [m].
    """

    t: float
    t_avail: float
    x: float
    y: float


@dataclass(frozen=True)
class ActiveTargetConfig:
    """Errors and timing of the active target's position reports.

    Attributes:
        rate_hz: report rate [Hz].
        sigma: white position noise per axis [m] (a small GPS puck).
        latency: delay from measurement to availability on the vessels [s].
        dropout_probability: probability that a report is lost [-].

    Raises:
        ConfigError: naming the field (``target.<name>``) for an invalid value.
    """

    rate_hz: float = 1.0
    sigma: float = 1.0
    latency: float = 0.3
    dropout_probability: float = 0.0

    def __post_init__(self) -> None:
        _positive("target.rate_hz", self.rate_hz)
        _nonnegative("target.sigma", self.sigma)
        _nonnegative("target.latency", self.latency)
        p = _finite("target.dropout_probability", self.dropout_probability)
        if not 0.0 <= p <= 1.0:
            raise ConfigError("target.dropout_probability", p, "must be in [0, 1]")


class ActiveTarget:
    """A floating object that broadcasts its own noisy GPS position.

    Either register it as a scheduler sampling layer at ``config.rate_hz``
    (``sim.add_layer("target", cfg.rate_hz, target, columns=ActiveTarget.columns,
    sampling=True)``: each call takes one report), or call :meth:`step` from any
    layer: it takes the reports that are due. Reports reach the vessels after
    ``latency``: :meth:`poll` returns the newest one available and not yet
    returned, :attr:`latest` the newest available one.

    Args:
        source: the true position now, ``() -> (x, y)`` [m] (e.g.
            ``lambda: rope.object_position``).
        config: errors and timing.
        seed: seed of the noise (int, SeedSequence, or None for fresh entropy).
        sink: called with every report when it is taken (e.g. a radio link).
    """

    columns = ("t", "x", "y", "valid")

    def __init__(
        self,
        source: Callable[[], tuple[float, float]],
        config: ActiveTargetConfig | None = None,
        seed: int | np.random.SeedSequence | None = 0,
        sink: Callable[[TargetFix], object] | None = None,
    ) -> None:
        self.source = source
        self.config = ActiveTargetConfig() if config is None else config
        self.sink = sink
        self._noise = NoiseStream(make_rng(seed))
        self._period = 1.0 / self.config.rate_hz
        self._next_due = -math.inf
        self._pending: list[TargetFix] = []
        self.latest: TargetFix | None = None
        self.sent = 0
        self.dropped = 0

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        """Take one report at ``t`` [s]; returns the row (t, x, y, valid)."""
        c = self.config
        x, y = self.source()
        self.sent += 1
        if c.dropout_probability > 0.0 and self._noise.uniform() < c.dropout_probability:
            self.dropped += 1
            return t, _NAN, _NAN, 0.0
        fix = TargetFix(
            t, t + c.latency, x + c.sigma * self._noise.normal(), y + c.sigma * self._noise.normal()
        )
        self._pending.append(fix)
        if self.sink is not None:
            self.sink(fix)
        return t, fix.x, fix.y, 1.0

    def step(self, t: float) -> TargetFix | None:
        """Take a report if one is due at ``t`` [s] (one per period), then :meth:`poll`."""
        if t >= self._next_due - 1e-9:
            self(t)
            due = self._next_due + self._period
            self._next_due = due if due > t else t + self._period
        return self.poll(t)

    def poll(self, t: float) -> TargetFix | None:
        """Newest report available at ``t`` [s] that was not returned before, else None."""
        newest: TargetFix | None = None
        keep: list[TargetFix] = []
        for fix in self._pending:
            if fix.t_avail <= t + 1e-9:
                newest = fix
            else:
                keep.append(fix)
        self._pending = keep
        if newest is not None:
            self.latest = newest
        return newest
