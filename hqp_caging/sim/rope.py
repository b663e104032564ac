"""Lumped-mass floating rope between the two sterns, with the floating object in contact.

Model
-----
The rope of rest length L is split into N segments of rest length l0 = L / N,
with N + 1 nodes; node 0 is fixed to the port vessel's attachment point and
node N to the starboard vessel's (body point (-1.05, 0) m, the stern of the
2.1 m QBoat-I). Each interior node carries the mass of one segment plus the
added mass of its submerged part, m = (mu + C_a rho_w f pi d^2 / 4) l0, where
f = mu / (rho_w pi d^2 / 4) is the submerged fraction of the floating rope.
Forces on the nodes:

* axial, tension only: segment s between nodes a, b with length l and unit
  vector e (a -> b) carries T = max(0, k (l - l0) + c dl/dt), k = EA / l0,
  c = C / l0, i.e. T = EA eps + C eps_dot in strain units; a slack segment
  carries nothing (the rope folds freely, no bending stiffness);
* drag relative to the current, split along the local tangent t (the mean
  direction of the two adjacent segments): per metre
  f_n = -1/2 rho_w C_Dn (f d) (|w_n| + w0) w_n and
  f_t = -1/2 rho_w C_Dt (pi f d) (|w_t| + w0) w_t, with w = v - v_current
  (w0, a small floor, models the laminar regime and keeps the drag Jacobian
  defined at rest); wind on a floating rope is neglected;
* contact with the floating object (:mod:`hqp_caging.sim.floating_object`):
  a penalty spring and damper along the normal from the segment's closest
  point to the disk centre, shared by the segment's two nodes as (1 - t, t).
  The disk keeps track of which side of each nearby segment it is on, so a
  contact resolved late still pushes the disk back to the side it came from
  (no tunnelling while the overlap stays below the rope-disk clearance).

The object (a disk) is also in contact with the hulls (capsules), is driven by
current and wind, and is integrated in the same solve as the rope.

Integration
-----------
The rope keeps its real stiffness and is integrated implicitly, inside the
coupling: one linearised backward-Euler step per world step
((M - h C - h^2 K) dv = h (F(x, v) + h K v), symmetric positive definite for
any h, solved by banded Cholesky, the object as a bordered row), with the
tension-only and contact switching resolved within the step by an active-set
iteration (at most ``max_iterations`` solves). The hulls stay in the world's
RK4; the rope's end-of-step forces on the attachment points are held on them
over the step (a predictor coupling, stable while K h^2 / m < 2 for a rope
stiffness K at the attachment and a hull mass m). The rope stretches by
T / EA under tension; a slack rope folds freely (no bending stiffness). The
derivation, the stability argument and the tolerances are in
``docs/rope_model.md``.

Frames: world ENU (x east, y north) [m]; forces in the world frame [N] unless
stated; the hull wrench is body-frame (X, Y, N) as everywhere in the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError, StateError
from hqp_caging.errors import require_finite as _finite
from hqp_caging.errors import require_nonnegative as _nonnegative
from hqp_caging.errors import require_positive as _positive
from hqp_caging.interfaces.hull import STERN_ATTACHMENT
from hqp_caging.interfaces.records import ROPE_RECORD_COLUMNS
from hqp_caging.interfaces.rope_line import ROPE_LINE
from hqp_caging.sim._rope_kernel import rope_substep, warm_up
from hqp_caging.sim.floating_object import (
    HullShape,
    ObjectConfig,
    hull_contact,
    object_drag,
)
from hqp_caging.sim.vessel import NO_LOAD, Vessel, held_wrench
from hqp_caging.sim.world import World

__all__ = [
    "EndState",
    "HullLoad",
    "RopeConfig",
    "RopeCoupling",
    "RopeLoads",
    "RopeModel",
    "rope_layout",
]

#: No hull contact candidates: (0, 5) rows of (gap, nx, ny, vx, vy).
_NO_HULLS = np.zeros((0, 5))

#: Kinematics of one rope end or body point: (x, y, vx, vy) [m, m/s], world frame.
EndState = tuple[float, float, float, float]
#: A world-frame force (fx, fy) [N] at a body point (px, py) [m] of a hull.
HullLoad = tuple[float, float, float, float]
#: Complex array: 2-D vectors x + i y.
ComplexArray = npt.NDArray[np.complex128]


def _int_at_least(field: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(field, value, f"must be an integer >= {low}")
    return value


@dataclass(frozen=True)
class RopeConfig:
    """Floating rope: geometry, mass, elasticity, drag and numerics.

    Defaults: the mission's line, :data:`hqp_caging.interfaces.rope_line.ROPE_LINE`.

    Attributes:
        length: rest length L [m] (paper: 20).
        segments: N, number of segments (N + 1 nodes) [-].
        mass_per_length: mu [kg/m]; must float (mu < rho_w pi d^2 / 4).
        diameter: d [m].
        axial_stiffness: EA [N]: tension per unit strain.
        axial_damping: C [N s]: tension per unit strain rate (T = EA eps + C eps_dot).
        drag_normal: C_Dn on the submerged projected depth f d [-].
        drag_tangential: C_Dt on the submerged perimeter pi f d [-].
        added_mass_coefficient: C_a on the submerged cross-section [-].
        rho_water: [kg/m^3].
        drag_floor_speed: w0 [m/s], linear floor of the quadratic drag.
        attachment: body point (x, y) [m] of each vessel that holds a rope end.
        contact_margin: extra distance [m] at which contacts are considered, on top
            of the relative motion within a step.
        substeps: implicit rope steps per world step [-].
        max_iterations: active-set iterations per step (taut segments, contacts) [-].

    Raises:
        ConfigError: naming the field (``rope.<name>``) for an invalid value.
    """

    length: float = ROPE_LINE.length_m
    segments: int = ROPE_LINE.segments
    mass_per_length: float = ROPE_LINE.mass_per_length_kg_m
    diameter: float = ROPE_LINE.diameter_m
    axial_stiffness: float = ROPE_LINE.axial_stiffness_n
    axial_damping: float = 200.0
    drag_normal: float = 1.2
    drag_tangential: float = 0.01
    added_mass_coefficient: float = 1.0
    rho_water: float = 998.0
    drag_floor_speed: float = 0.02
    attachment: tuple[float, float] = STERN_ATTACHMENT
    contact_margin: float = 0.05
    substeps: int = 1
    max_iterations: int = 6

    def __post_init__(self) -> None:
        for name in ("length", "mass_per_length", "diameter", "axial_stiffness", "rho_water"):
            _positive(f"rope.{name}", getattr(self, name))
        for name in (
            "axial_damping",
            "drag_normal",
            "drag_tangential",
            "added_mass_coefficient",
            "drag_floor_speed",
            "contact_margin",
        ):
            _nonnegative(f"rope.{name}", getattr(self, name))
        _int_at_least("rope.segments", self.segments, 2)
        _int_at_least("rope.substeps", self.substeps, 1)
        _int_at_least("rope.max_iterations", self.max_iterations, 1)
        if self.submerged_fraction >= 1.0:
            raise ConfigError(
                "rope.mass_per_length",
                self.mass_per_length,
                f"a floating rope of diameter {self.diameter} m must weigh less than "
                f"{self.rho_water * math.pi * self.diameter**2 / 4:.4g} kg/m",
            )
        if len(self.attachment) != 2 or not all(
            isinstance(a, (int, float)) and math.isfinite(a) for a in self.attachment
        ):
            raise ConfigError("rope.attachment", self.attachment, "expected a body point (x, y)")

    @cached_property
    def submerged_fraction(self) -> float:
        """Submerged share of the cross-section, f = mu / (rho_w pi d^2 / 4) [-]."""
        return self.mass_per_length / (self.rho_water * math.pi * self.diameter**2 / 4.0)

    @cached_property
    def segment_length(self) -> float:
        """l0 = L / N [m]."""
        return self.length / self.segments

    @cached_property
    def node_mass(self) -> float:
        """Mass of an interior node with added mass [kg]."""
        area = math.pi * self.diameter**2 / 4.0
        added = self.added_mass_coefficient * self.rho_water * self.submerged_fraction * area
        return (self.mass_per_length + added) * self.segment_length

    @cached_property
    def normal_drag(self) -> float:
        """c_n = 1/2 rho_w C_Dn f d [N s^2/m^3]: normal drag per metre per (m/s)^2."""
        f = self.submerged_fraction
        return 0.5 * self.rho_water * self.drag_normal * f * self.diameter

    @cached_property
    def tangential_drag(self) -> float:
        """c_t = 1/2 rho_w C_Dt pi f d [N s^2/m^3]."""
        f = self.submerged_fraction
        return 0.5 * self.rho_water * self.drag_tangential * math.pi * f * self.diameter


def rope_layout(
    p0: Sequence[float],
    p1: Sequence[float],
    length: float,
    segments: int,
    bulge: Sequence[float] = (0.0, -1.0),
) -> FloatArray:
    """Node positions of a rope laid in a circular arc, every segment at its rest length.

    The nodes lie on a circle through ``p0`` and ``p1``, equally spaced so that
    each of the ``segments`` chords is ``length / segments`` long (the polyline
    has the rope's length), bulging towards the side of the chord that ``bulge``
    points to. If the ends are at least ``length`` apart, the rope is a straight
    line (uniformly stretched).

    Args:
        p0: first end (x, y) [m].
        p1: last end (x, y) [m].
        length: rest length [m].
        segments: number of segments.
        bulge: direction (x, y) the arc bulges towards.

    Returns:
        (segments + 1, 2) array of node positions [m].
    """
    a = np.asarray(p0, dtype=float)
    b = np.asarray(p1, dtype=float)
    chord = b - a
    dist = math.hypot(float(chord[0]), float(chord[1]))
    s = np.linspace(0.0, 1.0, segments + 1)
    if dist >= length * (1.0 - 1e-12):
        line: FloatArray = a[None, :] + s[:, None] * chord[None, :]
        return line
    u = chord / dist if dist > 1e-12 else np.array([1.0, 0.0])
    nb = np.array([-u[1], u[0]])
    if float(nb @ np.asarray(bulge, dtype=float)) < 0.0:
        nb = -nb
    # each chord l0 subtends alpha: l0 = 2 R sin(alpha/2), dist = 2 R sin(N alpha/2),
    # so dist / l0 = sin(N alpha/2) / sin(alpha/2), decreasing on alpha in (0, 2 pi / N)
    l0 = length / segments
    ratio = dist / l0
    lo, hi = 1e-12, 2.0 * math.pi / segments
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if math.sin(segments * mid / 2.0) / math.sin(mid / 2.0) > ratio:
            lo = mid
        else:
            hi = mid
    alpha = 0.5 * (lo + hi)
    theta = segments * alpha
    radius = l0 / (2.0 * math.sin(alpha / 2.0))
    centre = 0.5 * (a + b) - nb * radius * math.cos(theta / 2.0)
    apex = math.atan2(float(nb[1]), float(nb[0]))
    # p0 sits at apex + sigma theta / 2 for the sign that reproduces it
    errs = []
    for sigma in (1.0, -1.0):
        phi0 = apex + sigma * theta / 2.0
        p = centre + radius * np.array([math.cos(phi0), math.sin(phi0)])
        errs.append((float(np.hypot(*(p - a))), sigma))
    sigma = min(errs)[1]
    phi = apex + sigma * theta / 2.0 - sigma * theta * s
    pts: FloatArray = centre[None, :] + radius * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    pts[0], pts[-1] = a, b
    return pts


class RopeLoads(NamedTuple):
    """Forces the rope system puts on the bodies it touches, held over one step.

    Attributes:
        end0: world force (fx, fy) [N] on the first attachment point.
        end1: world force (fx, fy) [N] on the last attachment point.
        hulls: per hull (in the order given to :meth:`RopeModel.step`), the object's
            contact reactions as (fx, fy, px, py): world force at a body point.
    """

    end0: tuple[float, float]
    end1: tuple[float, float]
    hulls: list[list[HullLoad]]


class RopeModel:
    """The rope (and optionally the floating object) with prescribed end kinematics.

    The physics of the module docstring, without any vessel: :meth:`step` advances
    by ``h`` given the two ends' positions and velocities at the start of the step
    (they move at constant velocity over it), the current, the wind and the
    hulls the object may touch, and returns the forces on the ends and hulls.
    :class:`RopeCoupling` drives it from a :class:`~hqp_caging.sim.world.World`;
    tests drive it directly.

    Implementation: positions and velocities are complex arrays (x + i y), so a
    2-D vector operation is one numpy call; a symmetric 2 x 2 block is kept as
    an isotropic part a I plus a deviatoric part b [[c, s], [s, -c]] stored as
    the complex number b (c + i s) (for a I + p u u^T with a unit vector u:
    a + p / 2 and (p / 2) u^2).

    Args:
        config: the rope.
        nodes: (N + 1, 2) initial node positions [m].
        velocities: (N + 1, 2) initial node velocities [m/s] (default: at rest).
        obj: the floating object, or None for a rope alone.
        object_state: the object's initial (x, y, vx, vy) [m, m/s].

    Raises:
        ConfigError: for node arrays of the wrong shape or non-finite values.
    """

    def __init__(
        self,
        config: RopeConfig | None = None,
        nodes: Sequence[Sequence[float]] | FloatArray | None = None,
        velocities: Sequence[Sequence[float]] | FloatArray | None = None,
        obj: ObjectConfig | None = None,
        object_state: Sequence[float] = (0.0, 0.0, 0.0, 0.0),
    ) -> None:
        self.config = cfg = RopeConfig() if config is None else config
        n = cfg.segments
        self.n = n
        if nodes is None:
            nodes = rope_layout((0.0, 0.0), (cfg.length, 0.0), cfg.length, n)
        x = np.array(nodes, dtype=float)
        if x.shape != (n + 1, 2) or not np.all(np.isfinite(x)):
            raise ConfigError("rope.nodes", x.shape, f"expected ({n + 1}, 2) finite positions")
        v = np.zeros_like(x) if velocities is None else np.array(velocities, dtype=float)
        if v.shape != (n + 1, 2) or not np.all(np.isfinite(v)):
            raise ConfigError(
                "rope.velocities", v.shape, f"expected ({n + 1}, 2) finite velocities"
            )
        self._z: ComplexArray = x[:, 0] + 1j * x[:, 1]
        self._w: ComplexArray = v[:, 0] + 1j * v[:, 1]
        self.obj = obj
        if len(object_state) != 4 or not all(
            isinstance(a, (int, float)) and math.isfinite(a) for a in object_state
        ):
            raise ConfigError("object.state", object_state, "expected finite (x, y, vx, vy)")
        self._zo = complex(object_state[0], object_state[1])
        self._wo = complex(object_state[2], object_state[3])
        # constants
        self._l0 = cfg.segment_length
        self._k = cfg.axial_stiffness / self._l0
        self._c = cfg.axial_damping / self._l0
        self._m_int = cfg.node_mass
        self._w0 = cfg.drag_floor_speed
        self._reach = 0.0 if obj is None else obj.radius + 0.5 * cfg.diameter
        # kernel parameters and work arrays (hqp_caging.sim._rope_kernel.rope_substep)
        self._rope_par = np.array(
            [
                self._k,
                self._c,
                self._l0,
                self._m_int,
                cfg.tangential_drag * self._l0,  # drag of an interior node (length l0)
                cfg.normal_drag * self._l0,
                self._w0,
                float(cfg.max_iterations),
            ]
        )
        self._obj_par = np.zeros(10)
        if obj is not None:
            self._obj_par[[0, 2, 3, 4]] = (
                self._reach,
                obj.effective_mass,
                obj.contact_stiffness,
                obj.damping,
            )
        self._obj_state = np.zeros(2, dtype=np.complex128)
        self._cur = np.zeros(n + 1, dtype=np.complex128)
        self._stats = np.zeros(9)
        warm_up()
        # state kept between steps
        self._tension: FloatArray = np.zeros(n)
        self._side: FloatArray = np.zeros(n)  # object side per segment: +1 left, -1 right, 0
        self.peak_tension = 0.0
        self.contact_force = 0.0
        self.hull_contact_force = 0.0
        self.iterations = 0
        self.unconverged = 0
        self.steps = 0

    # ------------------------------------------------------------------ read-out
    @property
    def nodes(self) -> FloatArray:
        """(N + 1, 2) node positions [m] (a copy)."""
        z = self._z
        return np.stack([z.real, z.imag], axis=1)

    @property
    def velocities(self) -> FloatArray:
        """(N + 1, 2) node velocities [m/s] (a copy)."""
        w = self._w
        return np.stack([w.real, w.imag], axis=1)

    @property
    def tensions(self) -> FloatArray:
        """(N,) segment tensions at the end of the last step [N] (a copy)."""
        return self._tension.copy()

    @property
    def max_tension(self) -> float:
        """Largest segment tension at the end of the last step [N]."""
        return float(self._tension.max())

    @property
    def end_tensions(self) -> tuple[float, float]:
        """Tension of the first and last segments at the end of the last step [N]."""
        t = self._tension
        return float(t[0]), float(t[-1])

    @property
    def polyline_length(self) -> float:
        """Length of the node polyline [m] (at most the stretched length; shorter when folded)."""
        z = self._z
        return float(np.abs(z[1:] - z[:-1]).sum())

    @property
    def chord(self) -> float:
        """Distance between the two ends [m]."""
        return abs(complex(self._z[-1]) - complex(self._z[0]))

    @property
    def object_state(self) -> tuple[float, float, float, float]:
        """Object (x, y, vx, vy) [m, m/s]."""
        zo, wo = self._zo, self._wo
        return zo.real, zo.imag, wo.real, wo.imag

    @property
    def object_position(self) -> tuple[float, float]:
        """Object centre (x, y) [m]."""
        return self._zo.real, self._zo.imag

    @property
    def object_velocity(self) -> tuple[float, float]:
        """Object velocity (vx, vy) [m/s]."""
        return self._wo.real, self._wo.imag

    def kinetic_energy(self) -> float:
        """Kinetic energy of the interior nodes (with added mass) and the object [J]."""
        w = self._w[1:-1]
        e = 0.5 * self._m_int * float((w.real * w.real + w.imag * w.imag).sum())
        if self.obj is not None:
            e += 0.5 * self.obj.effective_mass * abs(self._wo) ** 2
        return e

    def elastic_energy(self) -> float:
        """Energy stored in the stretched segments [J]."""
        z = self._z
        stretch = np.maximum(np.abs(z[1:] - z[:-1]) - self._l0, 0.0)
        return 0.5 * self._k * float((stretch * stretch).sum())

    # --------------------------------------------------------------------- step
    def step(
        self,
        h: float,
        end0: EndState,
        end1: EndState,
        current: tuple[float, float] | ComplexArray = (0.0, 0.0),
        wind: tuple[float, float] = (0.0, 0.0),
        hulls: Sequence[tuple[Sequence[float], HullShape]] = (),
    ) -> RopeLoads:
        """Advance by ``h`` [s] (in ``config.substeps`` implicit steps).

        Args:
            h: step [s].
            end0: first end (x, y, vx, vy) at the start of the step; it moves at
                constant velocity over the step.
            end1: last end likewise.
            current: water velocity (vx, vy) [m/s], uniform, or a complex (N + 1,)
                array vx + i vy per node (the object takes the mean).
            wind: air velocity (vx, vy) [m/s] at the object.
            hulls: hulls the object can touch: (state [x, y, psi, u, v, r], shape),
                at the start of the step (they move at constant velocity over it).

        Returns:
            The forces on the ends and on the hulls, averaged over the step.
        """
        cur: complex | ComplexArray
        cur = complex(current[0], current[1]) if isinstance(current, tuple) else current
        nsub = self.config.substeps
        if nsub == 1:
            return self._substep(h, end0, end1, cur, wind, hulls)
        hs = h / nsub
        f0 = f1 = 0j
        hl: list[list[HullLoad]] = [[] for _ in hulls]
        for k in range(nsub):
            tau = k * hs
            e0 = (end0[0] + tau * end0[2], end0[1] + tau * end0[3], end0[2], end0[3])
            e1 = (end1[0] + tau * end1[2], end1[1] + tau * end1[3], end1[2], end1[3])
            hk = [(_advance_hull(st, tau), shape) for st, shape in hulls]
            loads = self._substep(hs, e0, e1, cur, wind, hk)
            f0 += complex(*loads.end0)
            f1 += complex(*loads.end1)
            for i, lst in enumerate(loads.hulls):
                hl[i].extend((fx / nsub, fy / nsub, px, py) for fx, fy, px, py in lst)
        f0 /= nsub
        f1 /= nsub
        return RopeLoads((f0.real, f0.imag), (f1.real, f1.imag), hl)

    def _substep(
        self,
        h: float,
        end0: EndState,
        end1: EndState,
        cur: complex | ComplexArray,
        wind: tuple[float, float],
        hulls: Sequence[tuple[Sequence[float], HullShape]],
    ) -> RopeLoads:
        """One implicit step: set the ends, gather the object's loads, run the kernel.

        Raises:
            StateError: for a non-finite end state, or if the step produced
                non-finite forces (the state is then not usable).
        """
        for field, end in (("rope.end0", end0), ("rope.end1", end1)):
            if not all(math.isfinite(a) for a in end):
                raise StateError(field, end, "rope end state must be finite")
        n = self.n
        Z, W = self._z, self._w
        Z[0] = complex(end0[0], end0[1])
        W[0] = complex(end0[2], end0[3])
        Z[n] = complex(end1[0], end1[1])
        W[n] = complex(end1[2], end1[3])
        curv = self._cur
        if isinstance(cur, complex):
            curv.fill(cur)
            ocur = cur
        else:
            curv[:] = cur
            ocur = complex(cur.mean())
        obj = self.obj
        cand = _NO_HULLS
        where: list[tuple[int, float, float]] = []
        ostate = self._obj_state
        if obj is not None:
            zo, wo = self._zo, self._wo
            ofx, ofy, odxx, odxy, odyy = object_drag(
                obj, wo.real, wo.imag, (ocur.real, ocur.imag), wind
            )
            margin = self.config.contact_margin + 1.5 * h * (float(np.abs(W).max()) + abs(wo))
            rows = []
            for i, (st, shape) in enumerate(hulls):
                far = shape.half_core + shape.radius + obj.radius + margin
                if abs(zo - complex(st[0], st[1])) > far:
                    continue
                hc = hull_contact(zo.real, zo.imag, obj.radius, st, shape)
                if hc.gap < margin:
                    rows.append((hc.gap, hc.nx, hc.ny, hc.vx, hc.vy))
                    where.append((i, hc.px, hc.py))
            if rows:
                cand = np.array(rows)
            op = self._obj_par
            op[1] = margin
            op[5:] = (ofx, ofy, odxx, odxy, odyy)
            ostate[0] = zo
            ostate[1] = wo
        hull_force = np.zeros(len(where))
        stats = self._stats
        info = rope_substep(
            h,
            Z,
            W,
            curv,
            self._rope_par,
            self._tension,
            self._side,
            obj is not None,
            self._obj_par,
            ostate,
            cand,
            hull_force,
            stats,
        )
        if info != 0:
            raise StateError("rope", info, "implicit rope matrix is not positive definite")
        f0x, f0y, f1x, f1y, iters, converged, csum, hsum, tmax = stats.tolist()
        if not math.isfinite(f0x + f0y + f1x + f1y + tmax):
            raise StateError("rope", (f0x, f0y, f1x, f1y), "the rope step gave non-finite forces")
        self.iterations += int(iters)
        if not converged:
            self.unconverged += 1
        if tmax > self.peak_tension:
            self.peak_tension = tmax
        hull_loads: list[list[HullLoad]] = [[] for _ in hulls]
        if obj is not None:
            self._zo = complex(ostate[0])
            self._wo = complex(ostate[1])
            for (i, px, py), f, (_, nx, ny, _, _) in zip(
                where, hull_force.tolist(), rows, strict=True
            ):
                if f > 0.0:
                    hull_loads[i].append((-f * nx, -f * ny, px, py))
        self.contact_force = csum
        self.hull_contact_force = hsum
        self.steps += 1
        return RopeLoads((f0x, f0y), (f1x, f1y), hull_loads)


def _advance_hull(state: Sequence[float], tau: float) -> list[float]:
    """Hull state moved ``tau`` [s] ahead at constant velocity (for sub-steps)."""
    x, y, psi, u, v, r = state[0], state[1], state[2], state[3], state[4], state[5]
    c, s = math.cos(psi), math.sin(psi)
    return [x + tau * (c * u - s * v), y + tau * (s * u + c * v), psi + tau * r, u, v, r]


def _attachment(state: Sequence[float], px: float, py: float) -> EndState:
    """World position and velocity of body point (px, py) of a hull in ``state``."""
    x, y, psi, u, v, r = state[0], state[1], state[2], state[3], state[4], state[5]
    c, s = math.cos(psi), math.sin(psi)
    bu = u - r * py
    bv = v + r * px
    return x + c * px - s * py, y + s * px + c * py, c * bu - s * bv, s * bu + c * bv


class RopeCoupling:
    """The rope (and the floating object) between two vessels of a world.

    A :class:`hqp_caging.sim.world.Coupling` with no integrator states of its
    own: it takes one implicit rope step (:class:`RopeModel`) at the first
    stage of every world step and holds the resulting forces on the hulls over
    the step (module docstring: predictor coupling, stable for
    K h^2 / m_hull < 2). Attach it after the boats are added, either with
    ``sim.add_coupling(rope)`` or, faster and with the same forces, with
    ``rope.install()`` (held loads on the hulls, see :meth:`install`).

    Read-out between steps: :attr:`nodes` (node 0 at the port stern),
    :attr:`tensions`, :attr:`max_tension`, :attr:`peak_tension`,
    :attr:`end_tensions`, :attr:`object_position`, :attr:`object_velocity`,
    ``model`` (the :class:`RopeModel`: contact forces, energies, iterations);
    :meth:`record` / :meth:`record_nodes` are scheduler sampling layers.

    Args:
        world: the world (``sim.world``): its vessels, step and environment.
        port: name (or index) of the vessel holding node 0.
        starboard: name (or index) of the vessel holding node N.
        config: the rope.
        obj: the floating object, or None.
        object_position: the object's initial centre (x, y) [m] (needed with ``obj``).
        object_velocity: its initial velocity [m/s] (None: drifting with the current).
        nodes: (N + 1, 2) initial node positions [m] (None: an arc of the rope's
            length between the two attachment points, bulging astern, see
            :func:`rope_layout`; straight and stretched, i.e. pulling from the
            first step, if the sterns start more than L apart; given nodes:
            the ends snap to the attachment points).

    Raises:
        ConfigError: for an unknown vessel, the same vessel twice, or a missing
            object position.

    Add every boat to the world before creating the rope (the object can touch
    any hull of the world; all of them get its held load).
    """

    n_states = 0

    #: Columns of :meth:`record`.
    columns = ROPE_RECORD_COLUMNS

    def __init__(
        self,
        world: World,
        port: str | int = "port",
        starboard: str | int = "starboard",
        config: RopeConfig | None = None,
        obj: ObjectConfig | None = None,
        object_position: Sequence[float] | None = None,
        object_velocity: Sequence[float] | None = None,
        nodes: Sequence[Sequence[float]] | FloatArray | None = None,
    ) -> None:
        self.world = world
        self.config = cfg = RopeConfig() if config is None else config
        self.i = self._index(world, port, "rope.port")
        self.j = self._index(world, starboard, "rope.starboard")
        if self.i == self.j:
            raise ConfigError("rope.starboard", starboard, "must be a different vessel from port")
        self._px, self._py = float(cfg.attachment[0]), float(cfg.attachment[1])
        si = world.vessels[self.i].state
        sj = world.vessels[self.j].state
        e0 = _attachment(si, self._px, self._py)
        e1 = _attachment(sj, self._px, self._py)
        if nodes is None:
            # bulge astern: against the mean heading
            hx = math.cos(si[2]) + math.cos(sj[2])
            hy = math.sin(si[2]) + math.sin(sj[2])
            nodes = rope_layout(e0[:2], e1[:2], cfg.length, cfg.segments, (-hx, -hy))
        x = np.array(nodes, dtype=float)
        if x.shape == (cfg.segments + 1, 2):
            x[0] = e0[:2]
            x[-1] = e1[:2]
        s = np.linspace(0.0, 1.0, cfg.segments + 1)[:, None]
        vel = (1.0 - s) * np.array(e0[2:])[None, :] + s * np.array(e1[2:])[None, :]
        env = world.environment
        if obj is not None:
            if object_position is None:
                raise ConfigError("object.position", None, "an object needs an initial position")
            ox = _finite("object.x", object_position[0])
            oy = _finite("object.y", object_position[1])
            if object_velocity is None:
                cx, cy, _, _ = env.current_at(world.t, ox, oy)
                object_velocity = (cx, cy)
            ostate = (
                ox,
                oy,
                _finite("object.vx", object_velocity[0]),
                _finite("object.vy", object_velocity[1]),
            )
        else:
            ostate = (0.0, 0.0, 0.0, 0.0)
        self.model = RopeModel(cfg, x, vel, obj, ostate)
        self._shapes = [HullShape.of(v.params) for v in world.vessels]
        self._held: list[tuple[int, float, float, float, float]] | None = None
        self._installed = False

    @staticmethod
    def _index(world: World, who: str | int, field: str) -> int:
        if isinstance(who, int) and not isinstance(who, bool):
            if 0 <= who < len(world.vessels):
                return who
            raise ConfigError(field, who, f"no vessel at this index ({len(world.vessels)} vessels)")
        for k, v in enumerate(world.vessels):
            if v.name == who:
                return k
        raise ConfigError(field, who, f"no such vessel; have {[v.name for v in world.vessels]}")

    # ------------------------------------------------------------- read-out
    @property
    def nodes(self) -> FloatArray:
        """(N + 1, 2) node positions [m]: node 0 at the port stern, node N at starboard's."""
        return self.model.nodes

    @property
    def tensions(self) -> FloatArray:
        """(N,) segment tensions at the end of the last step [N]."""
        return self.model.tensions

    @property
    def max_tension(self) -> float:
        """Largest segment tension at the end of the last step [N]."""
        return self.model.max_tension

    @property
    def peak_tension(self) -> float:
        """Largest segment tension since the start [N]."""
        return self.model.peak_tension

    @property
    def end_tensions(self) -> tuple[float, float]:
        """Tension of the first and last segments (port, starboard) [N]."""
        return self.model.end_tensions

    @property
    def object_position(self) -> tuple[float, float]:
        """Object centre (x, y) [m]."""
        return self.model.object_position

    @property
    def object_velocity(self) -> tuple[float, float]:
        """Object velocity (vx, vy) [m/s]."""
        return self.model.object_velocity

    def record(self, t: float) -> tuple[float, ...]:
        """Scheduler sampling layer: a row of :attr:`columns` at ``t`` [s] (state at step end)."""
        m = self.model
        t0, t1 = m.end_tensions
        o = m.object_state
        return (
            t,
            t0,
            t1,
            m.max_tension,
            m.polyline_length,
            m.chord,
            o[0],
            o[1],
            o[2],
            o[3],
            m.contact_force,
        )

    def node_columns(self) -> tuple[str, ...]:
        """Columns of :meth:`record_nodes`: t, x0, y0, ..., xN, yN."""
        cols = ["t"]
        for k in range(self.config.segments + 1):
            cols += [f"x{k}", f"y{k}"]
        return tuple(cols)

    def record_nodes(self, t: float) -> tuple[float, ...]:
        """Scheduler sampling layer: t and all node positions (x0, y0, ..., xN, yN)."""
        return (t, *self.model._z.view(np.float64).tolist())

    # ------------------------------------------------------------- coupling
    def initial_state(self) -> list[float]:
        """No integrator states: the rope is stepped implicitly inside the coupling."""
        return []

    def evaluate(
        self,
        t: float,
        vessel_states: Sequence[Sequence[float]],
        state: Sequence[float],
        wrenches: list[list[float]],
    ) -> list[float]:
        """Take the rope step at the first stage; add the held forces at every stage.

        The world-frame forces are held; their body-frame wrench is rotated with
        each stage's heading psi: for loads F_i at body points p_i,
        X + i Y = e^(-i psi) sum F_i and N = cos(psi) A - sin(psi) B with
        A = sum (p_i x F_i), B = sum (p_i . F_i) (computed once per step).
        """
        if self._installed:
            raise StateError("rope", "coupling", "installed (held loads); do not also add_coupling")
        held = self._held
        if held is None:
            held = self._held = self._hold(self._step(t, vessel_states))
        for k, fx, fy, a, b in held:
            psi = vessel_states[k][2]
            c = math.cos(psi)
            s = math.sin(psi)
            w = wrenches[k]
            w[0] += c * fx + s * fy
            w[1] += c * fy - s * fx
            w[2] += c * a - s * b
        return []

    @staticmethod
    def _hold(loads: list[list[HullLoad]]) -> list[tuple[int, float, float, float, float]]:
        """Per loaded hull: (index, sum fx, sum fy, A, B) of the module's wrench formula."""
        out = []
        for k, lst in enumerate(loads):
            if not lst:
                continue
            fx = fy = a = b = 0.0
            for lx, ly, px, py in lst:
                fx += lx
                fy += ly
                a += px * ly - py * lx
                b += px * lx + py * ly
            out.append((k, fx, fy, a, b))
        return out

    def commit(self, state: Sequence[float]) -> None:
        """End of the world step: the held forces are spent."""
        self._held = None

    # ------------------------------------------------------------ held loads
    def body_wrench(self, vessel: int, psi: float) -> tuple[float, float, float]:
        """Rope (and object) load on ``vessel`` over the last step, in its body frame.

        Args:
            vessel: index of the vessel in the world.
            psi: the vessel's heading [rad] (ENU).

        Returns:
            (X [N], Y [N], N [N m]): what a load cell at the attachment would
            read, as the force and moment on the hull (zeros before the first
            step or when not installed).
        """
        if not self._installed:
            return (0.0, 0.0, 0.0)
        return held_wrench(self.world.vessels[vessel].held_load, psi)

    def install(self) -> RopeCoupling:
        """Attach the rope as a load held on the hulls instead of ``add_coupling``.

        The same physics and the same forces (the coupling has no integrator
        states, so nothing needs the world's joint integration): at the start of
        every world step, before any hull moves, the rope takes its implicit step
        from the start-of-step states and sets each hull's
        :attr:`~hqp_caging.sim.vessel.Vessel.held_load`, which the hull's RK4
        rotates with each stage's heading. The world keeps its fast per-hull
        (compiled) RK4. Call it after all boats are added, instead of (never
        together with) ``sim.add_coupling(rope)``. Hooks already on a vessel
        are kept; their force adds to the rope's.

        Raises:
            ConfigError: if the rope is already a coupling of the world or installed.
        """
        world = self.world
        if any(c is self for c in world.couplings) or self._installed:
            raise ConfigError("rope", "install", "already attached to the world")
        self._installed = True
        world.add_pre_step(self._pre_step)
        return self

    def _pre_step(self, t0: float, vessels: Sequence[Vessel]) -> None:
        for v in vessels:
            v.held_load = NO_LOAD
        for k, fx, fy, a, b in self._hold(self._step(t0, [v.state for v in vessels])):
            vessels[k].held_load = (fx, fy, a, b)

    def _step(self, t: float, vessel_states: Sequence[Sequence[float]]) -> list[list[HullLoad]]:
        px, py = self._px, self._py
        e0 = _attachment(vessel_states[self.i], px, py)
        e1 = _attachment(vessel_states[self.j], px, py)
        env = self.world.environment
        m = self.model
        current: tuple[float, float] | ComplexArray
        if env.uniform:
            z0 = complex(m._z[0])
            cx, cy, _, _ = env.current_at(t, z0.real, z0.imag)
            current = (cx, cy)
        else:
            samples = [env.current_at(t, p.real, p.imag) for p in m._z.tolist()]
            current = np.array([complex(s_[0], s_[1]) for s_ in samples])
        wind = (0.0, 0.0)
        hulls: list[tuple[Sequence[float], HullShape]] = []
        if m.obj is not None:
            ox, oy = m.object_position
            wind = env.wind_at(t, ox, oy)
            hulls = list(zip(vessel_states, self._shapes, strict=True))
        loads = m.step(self.world.dt, e0, e1, current, wind, hulls)
        out: list[list[HullLoad]] = [[] for _ in vessel_states]
        out[self.i].append((loads.end0[0], loads.end0[1], px, py))
        out[self.j].append((loads.end1[0], loads.end1[1], px, py))
        for k, lst in enumerate(loads.hulls):
            out[k].extend(lst)
        return out
