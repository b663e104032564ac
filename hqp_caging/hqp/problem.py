"""The lexicographic QP built from a priority list (DESIGN.md section 4).

Level 0 holds the hard constraints, kept above every task:

* speed: |v_i| <= v_max for each vessel, as an inscribed K-gon
  (n_j^T v_i <= v_max cos(pi/K), j = 1..K) or as an exact second-order cone;
* no backward motion (optional): a^T v_i >= -tol for each vessel, with a the
  formation's advancing direction.

Levels 1..n are the tasks in priority order. An equality task asks
``J v = target``; a set-based task asks ``J v <= target`` (upper bound) or
``J v >= target`` (lower bound). Every level is stored two-sided,
``lower <= A v <= upper``, with infinite entries for one-sided rows. Level k
minimises the squared violation of its rows (its slack) among the velocities
that keep every level above it optimal; remaining freedom goes to the
minimum-norm velocity, as the pseudo-inverse does in NSB.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.merger import VelocityLimits
from hqp_caging.tasks.task import TaskEvaluation, TaskKind

__all__ = ["HierarchicalProblem", "Level", "build_problem", "speed_polygon"]

#: Tikhonov weight on |v|^2 added to every level QP [dimensionless]; it makes
#: each level strictly convex (quadprog needs it) and moves task residuals by
#: about 1e-8 at most on this problem's scales.
DEFAULT_REGULARIZATION = 1e-10


@dataclass(frozen=True)
class Level:
    """One priority level: ``lower <= A v <= upper`` as softly as possible.

    Attributes:
        name: task name.
        kind: equality or set-based.
        A: rows (m x 4).
        lower: lower bounds (m,), -inf where absent.
        upper: upper bounds (m,), +inf where absent.

    """

    name: str
    kind: TaskKind
    A: FloatArray
    lower: FloatArray
    upper: FloatArray

    def violation(self, v: FloatArray) -> FloatArray:
        """Per-row violation of the level at velocity ``v`` (>= 0)."""
        a = self.A @ v
        return np.maximum(self.lower - a, 0.0) + np.maximum(a - self.upper, 0.0)

    def one_sided(self) -> tuple[FloatArray, FloatArray, bool]:
        """The rows as ``G v <= h`` (or ``A v = b`` when the level is an equality).

        Returns:
            (G, h, is_equality).

        """
        if self.kind is TaskKind.EQUALITY:
            return self.A, self.upper, True
        if self.kind is TaskKind.UPPER:
            return self.A, self.upper, False
        return -self.A, -self.lower, False


@dataclass(frozen=True)
class HierarchicalProblem:
    """A complete stack: hard constraints, then levels in priority order.

    Attributes:
        levels: task levels, highest priority first.
        G: hard linear inequality rows (k x 4): speed polygon and backward motion.
        h: right-hand sides (k,) [m/s].
        hard_names: one label per hard row (``"speed:port"``, ``"backward:starboard"``).
        v_max: speed bound [m/s].
        cone: True when the speed bound is an exact cone (then not in G).
        regularization: Tikhonov weight on |v|^2 used by the sequential solver.

    """

    levels: tuple[Level, ...]
    G: FloatArray
    h: FloatArray
    hard_names: tuple[str, ...]
    v_max: float
    cone: bool
    regularization: float = DEFAULT_REGULARIZATION

    def speed_violation(self, v: FloatArray) -> float:
        """Largest excess of a vessel's speed over v_max [m/s] (0 if none)."""
        sp = max(math.hypot(v[0], v[1]), math.hypot(v[2], v[3]))
        return max(sp - self.v_max, 0.0)

    def hard_violation(self, v: FloatArray) -> float:
        """Largest violation of a hard constraint (speed or backward) [m/s]."""
        lin = float(np.max(self.G @ v - self.h)) if self.G.shape[0] else 0.0
        return max(lin, self.speed_violation(v), 0.0)

    def active_inequalities(self, v: FloatArray, tol: float = 1e-7) -> list[str]:
        """Names of the inequalities that hold with equality (or are violated) at ``v``.

        Speed rows, backward rows and set-based task rows are inspected; an
        exact speed cone is active when |v_i| >= v_max - tol.
        """
        names: list[str] = []
        if self.G.shape[0]:
            tight = self.G @ v >= self.h - tol
            names.extend(n for n, t in zip(self.hard_names, tight, strict=True) if t)
        if self.cone:
            for role, sl in (("port", slice(0, 2)), ("starboard", slice(2, 4))):
                if float(np.linalg.norm(v[sl])) >= self.v_max - tol:
                    names.append(f"speed:{role}")
        for lev in self.levels:
            if lev.kind is TaskKind.EQUALITY:
                continue
            a = lev.A @ v
            if np.any(a >= lev.upper - tol) or np.any(a <= lev.lower + tol):
                names.append(lev.name)
        return names

    def residuals(self, v: FloatArray) -> dict[str, float]:
        """Per level, the norm of its violation at ``v``."""
        return {lev.name: float(np.linalg.norm(lev.violation(v))) for lev in self.levels}


def speed_polygon(v_max: float, sides: int) -> tuple[FloatArray, float]:
    """Outward normals (K x 2) and offset of the K-gon inscribed in |u| <= v_max.

    The polygon's vertices lie on the circle, so every feasible u has
    |u| <= v_max exactly; its apothem is v_max cos(pi/K).
    """
    ang = 2.0 * math.pi * np.arange(sides) / sides
    normals = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return normals, v_max * math.cos(math.pi / sides)


def build_problem(
    evaluations: Sequence[TaskEvaluation],
    limits: VelocityLimits,
    regularization: float = DEFAULT_REGULARIZATION,
) -> HierarchicalProblem:
    """Translate evaluated tasks and limits into a :class:`HierarchicalProblem`."""
    rows: list[FloatArray] = []
    rhs: list[float] = []
    names: list[str] = []
    cone = limits.speed_model == "cone"
    if not cone:
        normals, offset = speed_polygon(limits.v_max, limits.polygon_sides)
        for role, col in (("port", 0), ("starboard", 2)):
            block = np.zeros((normals.shape[0], 4))
            block[:, col : col + 2] = normals
            rows.append(block)
            rhs.extend([offset] * normals.shape[0])
            names.extend([f"speed:{role}"] * normals.shape[0])
    if limits.backward_axis is not None:
        a = np.array([math.cos(limits.backward_axis), math.sin(limits.backward_axis)])
        for role, col in (("port", 0), ("starboard", 2)):
            row = np.zeros((1, 4))
            row[0, col : col + 2] = -a
            rows.append(row)
            rhs.append(limits.backward_tolerance)
            names.append(f"backward:{role}")
    G = np.vstack(rows) if rows else np.zeros((0, 4))
    levels: list[Level] = []
    for ev in evaluations:
        m = ev.dim
        if ev.kind is TaskKind.EQUALITY:
            lo, up = ev.target, ev.target
        elif ev.kind is TaskKind.UPPER:
            lo, up = np.full(m, -np.inf), ev.target
        else:
            lo, up = ev.target, np.full(m, np.inf)
        levels.append(Level(ev.name, ev.kind, ev.jacobian, np.asarray(lo), np.asarray(up)))
    return HierarchicalProblem(
        levels=tuple(levels),
        G=G,
        h=np.asarray(rhs, dtype=np.float64),
        hard_names=tuple(names),
        v_max=limits.v_max,
        cone=cone,
        regularization=regularization,
    )
