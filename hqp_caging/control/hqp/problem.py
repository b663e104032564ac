"""The lexicographic QP built from a priority list.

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

import functools
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.control.hqp.speed import DEFAULT_SPEED_BOUND, SpeedBound
from hqp_caging.control.merger import VelocityLimits
from hqp_caging.control.tasks.task import Row, TaskEvaluation, TaskKind

__all__ = [
    "DEFAULT_REGULARIZATION",
    "HierarchicalProblem",
    "Level",
    "TaskStatus",
    "build_problem",
    "speed_polygon",
]

#: Tikhonov weight on |v|^2 added to every (scaled) level QP [dimensionless];
#: it makes each level strictly convex (quadprog needs it) and moves the
#: solution by about 1e-8 m/s on this problem's scales.
DEFAULT_REGULARIZATION = 1e-8

_INF = math.inf
_ZERO_ROW: Row = (0.0, 0.0, 0.0, 0.0)


class Level(NamedTuple):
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
        return np.asarray(
            np.maximum(self.lower - a, 0.0) + np.maximum(a - self.upper, 0.0), dtype=np.float64
        )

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


class TaskStatus(NamedTuple):
    """Rows and tasks active at a velocity, with per-task residuals.

    Attributes:
        rows: the active task rows, in priority order.
        active: names of the tasks with an active row.
        residuals: per task, the norm of its unmet part in velocity space.
    """

    rows: list[Row]
    active: tuple[str, ...]
    residuals: dict[str, float]


class HierarchicalProblem:
    """A complete stack: hard constraints, then levels in priority order.

    All rows are stacked once, hard rows first: ``M = [G; A]`` with bounds
    ``lb <= M v <= ub`` (hard rows have ``lb = -inf``), so that a one-call
    backend can take them as they are; the other attributes are views.

    Attributes:
        M: every row, hard rows then task rows in priority order ((k + M) x 4).
        lb: lower bounds of ``M`` (-inf where absent).
        ub: upper bounds of ``M`` (+inf where absent) [m/s].
        n_hard: number of hard rows k.
        n_speed: how many of the hard rows are speed-polygon rows (the first ones).
        spans: per task level, ``(name, kind, start, stop)`` in task-row indices.
        hard_names: one label per hard row (``"speed:port"``, ``"backward:starboard"``).
        v_max: speed bound [m/s].
        cone: True when the speed bound is an exact cone (then not in G).
        regularization: Tikhonov weight on |v|^2 used by the sequential solver.
        bounds: the task rows as plain floats ``(row, lower, upper)``, for
            checks that are cheaper without numpy.
        has_zero_row: True when a task row is all zeros (a task that asks
            nothing of the velocity, e.g. the orientation of coincident vessels).
        level_sizes: the number of rows of each task level, in order.
        packed: when ``M``, ``ub`` and ``lb`` are consecutive parts of one flat
            buffer ``[M | ub | lb]`` (as :func:`build_problem` lays them out),
            that buffer, else None.
    """

    __slots__ = (
        "M",
        "_extra_hard",
        "_levels",
        "_polygon",
        "_status",
        "bounds",
        "cone",
        "hard_names",
        "has_zero_row",
        "lb",
        "level_sizes",
        "n_hard",
        "n_speed",
        "packed",
        "regularization",
        "spans",
        "ub",
        "v_max",
    )

    def __init__(
        self,
        M: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
        n_hard: int,
        n_speed: int,
        spans: tuple[tuple[str, TaskKind, int, int], ...],
        hard_names: tuple[str, ...],
        v_max: float,
        cone: bool,
        regularization: float = DEFAULT_REGULARIZATION,
        bounds: tuple[tuple[Row, float, float], ...] = (),
        has_zero_row: bool | None = None,
        level_sizes: tuple[int, ...] | None = None,
    ) -> None:
        self.M = M
        self.lb = lb
        self.ub = ub
        self.n_hard = n_hard
        self.n_speed = n_speed
        self.spans = spans
        self.level_sizes = (
            tuple([e - s for _, _, s, e in spans]) if level_sizes is None else level_sizes
        )
        self.hard_names = hard_names
        self.v_max = v_max
        self.cone = cone
        self.regularization = regularization
        self.bounds = bounds
        self.has_zero_row = (
            _ZERO_ROW in [row for row, _, _ in bounds] if has_zero_row is None else has_zero_row
        )
        #: (K, normals, offset) when the first n_speed hard rows are the
        #: K-gon of :func:`speed_polygon` (then checked without numpy).
        self._polygon: tuple[int, tuple[tuple[float, float], ...], float] | None = None
        self.packed: FloatArray | None = None
        #: The hard rows after the polygon's, as ``(row, upper bound)`` floats
        #: (None: read from ``M`` and ``ub`` when needed).
        self._extra_hard: tuple[tuple[Row, float], ...] | None = None
        self._levels: tuple[Level, ...] | None = None
        self._status: tuple[FloatArray, TaskStatus] | None = None

    @property
    def G(self) -> FloatArray:
        """Hard linear inequality rows (k x 4): speed polygon and backward motion."""
        return self.M[: self.n_hard]

    @property
    def h(self) -> FloatArray:
        """Right-hand sides of the hard rows (k,) [m/s]."""
        return self.ub[: self.n_hard]

    @property
    def A(self) -> FloatArray:
        """Every task row stacked in priority order."""
        return self.M[self.n_hard :]

    @property
    def lower(self) -> FloatArray:
        """Lower bounds of the task rows, -inf where absent."""
        return self.lb[self.n_hard :]

    @property
    def upper(self) -> FloatArray:
        """Upper bounds of the task rows, +inf where absent."""
        return self.ub[self.n_hard :]

    @property
    def levels(self) -> tuple[Level, ...]:
        """Task levels, highest priority first (views into ``A``)."""
        if self._levels is None:
            A, lo, up = self.A, self.lower, self.upper
            self._levels = tuple(
                Level(name, kind, A[s:e], lo[s:e], up[s:e]) for name, kind, s, e in self.spans
            )
        return self._levels

    def with_hard(
        self, G: FloatArray, h: FloatArray, names: tuple[str, ...]
    ) -> HierarchicalProblem:
        """A copy with other hard rows (polygon speed bound, no cone)."""
        n = G.shape[0]
        return HierarchicalProblem(
            np.vstack([G, self.A]),
            np.concatenate([np.full(n, -_INF), self.lower]),
            np.concatenate([h, self.upper]),
            n,
            sum(1 for x in names if x.startswith("speed")),
            self.spans,
            names,
            self.v_max,
            False,
            self.regularization,
            self.bounds,
            self.has_zero_row,
            self.level_sizes,
        )

    def task_status(self, v: FloatArray, tol: float = 1e-7) -> TaskStatus:
        """Active rows, active tasks and per-task residuals at ``v`` (cached per ``v``).

        A row is active when it is an equality row or at or past its bound; a
        task is active when one of its rows is. A task's residual is the norm
        of the unmet part of its rows in velocity space (|J v - target| for an
        equality task, the excess over the bound for a set-based task).
        """
        cached = self._status
        if cached is not None and cached[0] is v:
            return cached[1]
        v0, v1, v2, v3 = v.tolist()
        rows: list[Row] = []
        names: list[str] = []
        residuals: dict[str, float] = {}
        bounds = self.bounds
        for name, _, start, stop in self.spans:
            if stop - start == 1:  # the loop below for one row (0.0 + x * x == x * x)
                row, lo, up = bounds[start]
                r0, r1, r2, r3 = row
                a = r0 * v0 + r1 * v1 + r2 * v2 + r3 * v3
                if lo == up or a >= up - tol or a <= lo + tol:
                    rows.append(row)
                    names.append(name)
                err = lo - a if a < lo else (a - up if a > up else 0.0)
                residuals[name] = math.sqrt(err * err)
                continue
            acc = 0.0
            on = False
            for row, lo, up in bounds[start:stop]:
                r0, r1, r2, r3 = row
                a = r0 * v0 + r1 * v1 + r2 * v2 + r3 * v3
                if lo == up or a >= up - tol or a <= lo + tol:
                    rows.append(row)
                    on = True
                err = lo - a if a < lo else (a - up if a > up else 0.0)
                acc += err * err
            if on:
                names.append(name)
            residuals[name] = math.sqrt(acc)
        status = TaskStatus(rows, tuple(names), residuals)
        self._status = (v, status)
        return status

    def speed_violation(self, v: FloatArray) -> float:
        """Largest excess of a vessel's speed over v_max [m/s] (0 if none)."""
        v0, v1, v2, v3 = v.tolist()
        return max(math.hypot(v0, v1) - self.v_max, math.hypot(v2, v3) - self.v_max, 0.0)

    def hard_violation(self, v: FloatArray) -> float:
        """Largest violation of a hard constraint (speed or backward) [m/s]."""
        return self.hard_status(v)[0]

    def hard_status(self, v: FloatArray, tol: float = 1e-7) -> tuple[float, bool]:
        """Largest hard-constraint violation [m/s] and whether a speed bound is active."""
        v0, v1, v2, v3 = v.tolist()
        top = max(math.hypot(v0, v1), math.hypot(v2, v3))
        worst = max(top - self.v_max, 0.0)
        saturated = self.cone and top >= self.v_max - tol
        n = self.n_hard
        if not n:
            return worst, saturated
        poly = self._polygon
        if poly is None:
            slack = self.M[:n] @ v - self.ub[:n]
            worst = max(worst, float(slack.max()))
            if self.n_speed:
                saturated = saturated or bool(slack[: self.n_speed].max() >= -tol)
            return worst, saturated
        sides, normals, offset = poly
        # Below the apothem (with margin) no polygon row is near its bound:
        # n_j . u <= |u|, so neither the excess nor the flag can change.
        if top >= offset - tol:
            speed = max(
                _polygon_support(v0, v1, sides, normals), _polygon_support(v2, v3, sides, normals)
            )
            speed -= offset
            worst = max(worst, speed)
            saturated = saturated or speed >= -tol
        extra = self._extra_hard
        if extra is None:
            rows = self.M[self.n_speed : n].tolist()
            bounds = self.ub[self.n_speed : n].tolist()
            extra = self._extra_hard = tuple(
                [(tuple(r), b) for r, b in zip(rows, bounds, strict=True)]
            )
        for (r0, r1, r2, r3), b in extra:  # backward rows
            a = r0 * v0 + r1 * v1 + r2 * v2 + r3 * v3 - b
            if a > worst:
                worst = a
        return worst, saturated

    def active_inequalities(self, v: FloatArray, tol: float = 1e-7) -> list[str]:
        """Names of the inequalities that hold with equality (or are violated) at ``v``.

        Speed rows, backward rows and set-based task rows are inspected; an
        exact speed cone is active when |v_i| >= v_max - tol.
        """
        names: list[str] = []
        if self.n_hard:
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


def _polygon_support(
    ux: float, uy: float, sides: int, normals: Sequence[tuple[float, float]]
) -> float:
    """max_j n_j . u over the K-gon's outward normals (the nearest normals to u's bearing)."""
    j = round(math.atan2(uy, ux) * sides / (2.0 * math.pi))
    best = -_INF
    for k in (j - 1, j, j + 1):
        nx, ny = normals[k % sides]
        a = nx * ux + ny * uy
        if a > best:
            best = a
    return best


@functools.lru_cache(maxsize=32)
def _polygon(v_max: float, sides: int) -> tuple[int, tuple[tuple[float, float], ...], float]:
    normals, offset = speed_polygon(v_max, sides)
    return sides, tuple((float(x), float(y)) for x, y in normals), offset


@functools.lru_cache(maxsize=32)
def _speed_block(v_max: float, sides: int) -> tuple[FloatArray, FloatArray, tuple[str, ...]]:
    normals, offset = speed_polygon(v_max, sides)
    G = np.zeros((2 * sides, 4))
    G[:sides, 0:2] = normals
    G[sides:, 2:4] = normals
    h = np.full(2 * sides, offset)
    for arr in (G, h):
        arr.setflags(write=False)
    return G, h, ("speed:port",) * sides + ("speed:starboard",) * sides


@functools.lru_cache(maxsize=256)
def _template_base(v_max: float, sides: int, m: int) -> FloatArray:
    G, h, _ = _speed_block(v_max, sides)
    n = G.shape[0]
    k = n + m
    buf = np.zeros(6 * k)
    buf[: 4 * n] = G.reshape(-1)
    buf[4 * k : 4 * k + n] = h
    buf[5 * k : 5 * k + n] = -_INF
    buf.setflags(write=False)
    return buf


def _template(v_max: float, sides: int, m: int) -> FloatArray:
    """A fresh buffer [M | ub | lb] for the speed K-gon and ``m`` more rows, speed part filled."""
    return _template_base(v_max, sides, m).copy()


def build_problem(
    evaluations: Sequence[TaskEvaluation],
    limits: VelocityLimits,
    regularization: float = DEFAULT_REGULARIZATION,
    speed: SpeedBound = DEFAULT_SPEED_BOUND,
) -> HierarchicalProblem:
    """Translate evaluated tasks and limits into a :class:`HierarchicalProblem`.

    ``speed`` says how the speed disk of ``limits.v_max`` is written (polygon
    rows or the exact cone).
    """
    cone = speed.cone
    sides = speed.polygon_sides
    names: tuple[str, ...]
    names = () if cone else _speed_block(limits.v_max, sides)[2]
    n_speed = len(names)
    flat: list[float] = []
    lb: list[float] = []
    ub: list[float] = []
    extra_hard: tuple[tuple[Row, float], ...] = ()
    if limits.backward_axis is not None:
        ax, ay = math.cos(limits.backward_axis), math.sin(limits.backward_axis)
        tol = limits.backward_tolerance
        extra_hard = (((-ax, -ay, 0.0, 0.0), tol), ((0.0, 0.0, -ax, -ay), tol))
        flat += (-ax, -ay, 0.0, 0.0, 0.0, 0.0, -ax, -ay)
        lb += (-_INF, -_INF)
        ub += (tol, tol)
        names = (*names, "backward:port", "backward:starboard")
    n_hard = n_speed + len(ub)
    spans: list[tuple[str, TaskKind, int, int]] = []
    sizes: list[int] = []
    task_rows: list[Row] = []
    lo_all: list[float] = []
    up_all: list[float] = []
    equality = TaskKind.EQUALITY
    upper = TaskKind.UPPER
    start = 0
    for name, kind, _, ev_rows, tgt, _ in evaluations:
        m = len(ev_rows)
        if kind is equality:
            lo_all += tgt
            up_all += tgt
        elif kind is upper:
            lo_all += (-_INF,) * m
            up_all += tgt
        else:
            lo_all += tgt
            up_all += (_INF,) * m
        task_rows += ev_rows
        stop = start + m
        spans.append((name, kind, start, stop))
        sizes.append(m)
        start = stop
    for row in task_rows:
        flat += row
    lb += lo_all
    ub += up_all
    k = n_speed + len(ub)
    # One buffer [M (k x 4) | ub (k) | lb (k)]: the speed rows come from a
    # cached template, the other rows are written once.
    buf = _template(limits.v_max, sides, k - n_speed) if n_speed else np.empty(6 * k)
    e = 4 * k
    if k > n_speed:
        buf[4 * n_speed : e] = flat
        buf[e + n_speed : e + k] = ub
        buf[e + k + n_speed :] = lb
    problem = HierarchicalProblem(
        buf[:e].reshape(k, 4),
        buf[e + k :],
        buf[e : e + k],
        n_hard,
        n_speed,
        tuple(spans),
        names,
        limits.v_max,
        cone,
        regularization,
        tuple(zip(task_rows, lo_all, up_all, strict=True)),
        _ZERO_ROW in task_rows,
        tuple(sizes),
    )
    problem.packed = buf
    problem._extra_hard = extra_hard
    if n_speed:
        problem._polygon = _polygon(limits.v_max, sides)
    return problem
