"""Test oracle: the generic NSB implementation (Composer, RowBasis) the merger replaced.

Null-Space-based Behavioral control (paper section III-B, eq. 2-5).

For a priority list of active tasks T_1 (highest) ... T_n,

    v_k   = J_k^+ (sigma_dot_k,d + Lambda_k sigma_tilde_k)          (eq. 2)
    v_NSB = v_1 + N_{1,1} v_2 + N_{1,2} v_3 + ...                   (eq. 3)
    N_{1,k} = I - J_{1,k}^+ J_{1,k},  J_{1,k} = [J_1; ...; J_k]    (eq. 4-5)

Pseudo-inverses are damped near singularities and projectors are exact
(:mod:`hqp_caging.control.linalg`).

Set-based tasks (collision, distance, cross, obstacle) are switched on when
their value is past its threshold (the paper's activation rule: r > 14 m,
r < 8 m, ...). With ``activation="directional"`` (default) a violated row is
switched on only if the velocity composed without it would push the value
further out (the set-based rule of Moe et al., 2016); this avoids holding the
value at the threshold when the other tasks already bring it back, and makes
NSB and HQP coincide when HQP's inequality is active and the rows are
orthogonal. When switched on, a row asks ``J v = lambda (bound - sigma)``.
``activation="threshold"`` switches violated rows on unconditionally.

Saturation keeps priorities (Arrichiello et al., IJRR 2010): the projected
contributions c_k = N_{1,k-1} v_k are added in priority order, each scaled by
the largest alpha_k in [0, 1] that keeps both vessels within |v_i| <= v_max,
so lower-priority contributions are cut first and a scaled contribution stays
in the null space of the tasks above it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np

from hqp_caging.control.linalg import DAMPING_EPS, DAMPING_MAX, RowBasis, Vec, damped_pinv_apply
from hqp_caging.control.merger import MergeResult, VelocityLimits, evaluate_tasks
from hqp_caging.control.tasks.task import Row, Task, TaskEvaluation, TaskKind
from hqp_caging.errors import ConfigError

__all__ = ["Block", "Composer", "NSBMerger", "compose", "saturation_scale"]

Activation = Literal["directional", "threshold"]

LAM2 = DAMPING_MAX**2

#: One active block: (task name, Jacobian rows, velocity target per row).
Block = tuple[str, Sequence[Row], Sequence[float]]


def saturation_scale(base: Sequence[float], contribution: Sequence[float], v_max: float) -> float:
    """Largest alpha in [0, 1] with |base_i + alpha c_i| <= v_max for both vessels.

    Args:
        base: accumulated stacked velocity, each vessel within the bound [m/s].
        contribution: stacked velocity to add [m/s].
        v_max: speed bound [m/s].
    """
    alpha = 1.0
    for i in (0, 2):
        cx, cy = contribution[i], contribution[i + 1]
        c2 = cx * cx + cy * cy
        if c2 <= 1e-30:
            continue
        ux, uy = base[i], base[i + 1]
        uc = ux * cx + uy * cy
        slack = v_max * v_max - (ux * ux + uy * uy)
        root = (-uc + math.sqrt(uc * uc + c2 * max(slack, 0.0))) / c2
        alpha = min(alpha, max(root, 0.0))
    return alpha


class Composer:
    """Incremental NSB composition: add blocks in priority order.

    Holds the composed velocity and an orthonormal basis of the rows added
    so far (the projector N_{1,k} of eq. 5); :meth:`copy` forks the state so
    that a what-if composition (set-based activation) reuses the prefix.
    """

    __slots__ = ("basis", "saturated", "v", "v_max")

    def __init__(self, v_max: float | None = None) -> None:
        self.v: Vec = (0.0, 0.0, 0.0, 0.0)
        self.basis = RowBasis()
        self.saturated = False
        self.v_max = v_max

    def copy(self, v_max: float | None = None) -> Composer:
        """Fork the state (optionally with another speed bound)."""
        other = Composer(v_max)
        other.v = self.v
        other.basis = self.basis.copy()
        other.saturated = self.saturated
        return other

    def add(self, rows: Sequence[Row], target: Sequence[float], last: bool = False) -> None:
        """Add one block: v += alpha N_{1,k-1} J_k^+ target (eq. 2-3)."""
        # Hot path (runs for every block of every merge): written out on floats.
        if len(rows) == 1:
            r0, r1, r2, r3 = rows[0]
            s2 = r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3
            if s2 > 0.0:
                smin = math.sqrt(s2)
                lam2 = 0.0 if smin >= DAMPING_EPS else (1.0 - (smin / DAMPING_EPS) ** 2) * LAM2
                k = target[0] / (s2 + lam2)
                c0, c1, c2, c3 = k * r0, k * r1, k * r2, k * r3
            else:
                c0 = c1 = c2 = c3 = 0.0
        else:
            c0, c1, c2, c3 = damped_pinv_apply(rows, target)
        for q0, q1, q2, q3 in self.basis.rows:
            d = q0 * c0 + q1 * c1 + q2 * c2 + q3 * c3
            c0 -= d * q0
            c1 -= d * q1
            c2 -= d * q2
            c3 -= d * q3
        v0, v1, v2, v3 = self.v
        if self.v_max is not None:
            alpha = saturation_scale(self.v, (c0, c1, c2, c3), self.v_max)
            if alpha < 1.0 - 1e-12:
                self.saturated = True
                c0, c1, c2, c3 = alpha * c0, alpha * c1, alpha * c2, alpha * c3
        self.v = (v0 + c0, v1 + c1, v2 + c2, v3 + c3)
        if not last:
            self.basis.add(rows)


def compose(blocks: Sequence[Block], v_max: float | None = None) -> tuple[Vec, bool]:
    """NSB composition (eq. 3) of active blocks, optionally saturated.

    Args:
        blocks: (name, rows, target) in priority order.
        v_max: speed bound [m/s] for priority-keeping saturation, or None.

    Returns:
        The stacked velocity [m/s] and whether saturation cut a contribution.
    """
    comp = Composer(v_max)
    last = len(blocks) - 1
    for k, (_, rows, target) in enumerate(blocks):
        comp.add(rows, target, k == last)
    return comp.v, comp.saturated


def _rate(rows: Sequence[Row], v: Vec) -> list[float]:
    v0, v1, v2, v3 = v
    return [r[0] * v0 + r[1] * v1 + r[2] * v2 + r[3] * v3 for r in rows]


def _residual(rows: Sequence[Row], target: Sequence[float], v: Vec) -> float:
    acc = 0.0
    for a, t in zip(_rate(rows, v), target, strict=False):
        acc += (a - t) * (a - t)
    return math.sqrt(acc)


class NSBMerger:
    """Analytic NSB merger with set-based activation and priority-keeping saturation.

    Args:
        saturate: apply the speed bound of the limits passed to :meth:`merge`.
        activation: ``"directional"`` (default) or ``"threshold"``, see module doc.

    The no-backward-motion limit is not part of NSB (it has no constraints);
    :attr:`VelocityLimits.backward_axis` is ignored here.
    """

    name = "nsb"

    def __init__(self, saturate: bool = True, activation: Activation = "directional") -> None:
        if activation not in ("directional", "threshold"):
            raise ConfigError("activation", activation, "must be 'directional' or 'threshold'")
        self.saturate = saturate
        self.activation: Activation = activation

    def merge(
        self, tasks: Sequence[Task], p: object, limits: VelocityLimits | None = None
    ) -> MergeResult:
        """Merge ``tasks`` (highest priority first) at stacked positions ``p`` [m]."""
        return self.merge_evaluated(evaluate_tasks(tasks, p), limits)

    def active_blocks(self, evaluations: Sequence[TaskEvaluation]) -> list[Block]:
        """Decide which rows are on and return them as blocks in priority order."""
        return self._decide(evaluations, None)[0]

    def _decide(
        self, evaluations: Sequence[TaskEvaluation], v_max: float | None
    ) -> tuple[list[Block], Composer]:
        """Active blocks and their (saturated) composition, in one pass.

        The directional probe of a violated set-based task composes the tasks
        above it and the equality tasks below it; when the task stays off and
        no violated set-based task follows, that probe is the final answer.
        """
        blocks: list[Block] = []
        comp = Composer(v_max)
        n = len(evaluations)
        last_set = max(
            (
                k
                for k, e in enumerate(evaluations)
                if e.kind is not TaskKind.EQUALITY and any(e.violated)
            ),
            default=-1,
        )
        for k, ev in enumerate(evaluations):
            if ev.kind is TaskKind.EQUALITY:
                blocks.append((ev.name, ev.rows, ev.target))
                comp.add(ev.rows, ev.target, k == n - 1)
                continue
            idx = [i for i, bad in enumerate(ev.violated) if bad]
            if not idx:
                continue
            if self.activation == "directional":
                probe = comp.copy(v_max)
                lower = [e for e in evaluations[k + 1 :] if e.kind is TaskKind.EQUALITY]
                for j, e in enumerate(lower):
                    probe.add(e.rows, e.target, j == len(lower) - 1)
                rates = _rate([ev.rows[i] for i in idx], probe.v)
                upper = ev.kind is TaskKind.UPPER
                idx = [
                    i
                    for i, rate in zip(idx, rates, strict=False)
                    if (rate > ev.target[i] if upper else rate < ev.target[i])
                ]
                if not idx:
                    if k == last_set:  # nothing below can switch on: the probe is final
                        blocks.extend((e.name, e.rows, e.target) for e in lower)
                        return blocks, probe
                    continue
            rows = [ev.rows[i] for i in idx]
            target = [ev.target[i] for i in idx]
            blocks.append((ev.name, rows, target))
            comp.add(rows, target, k == n - 1)
        return blocks, comp

    def merge_evaluated(
        self, evaluations: Sequence[TaskEvaluation], limits: VelocityLimits | None = None
    ) -> MergeResult:
        """Merge already evaluated tasks (highest priority first)."""
        lim = limits if limits is not None else VelocityLimits()
        blocks, comp = self._decide(evaluations, lim.v_max if self.saturate else None)
        v, saturated = comp.v, comp.saturated
        residuals = {name: _residual(rows, tgt, v) for name, rows, tgt in blocks}
        return MergeResult(
            v=np.array(v),
            merger=self.name,
            backend="nsb",
            active=tuple(name for name, _, _ in blocks),
            saturated=saturated,
            residuals=residuals,
        )
