"""Null-Space-based Behavioral control (paper section III-B, eq. 2-5).

For a priority list of active tasks T_1 (highest) ... T_n,

    v_k   = J_k^+ (sigma_dot_k,d + Lambda_k sigma_tilde_k)          (eq. 2)
    v_NSB = v_1 + N_{1,1} v_2 + N_{1,2} v_3 + ...                   (eq. 3)
    N_{1,k} = I - J_{1,k}^+ J_{1,k},  J_{1,k} = [J_1; ...; J_k]    (eq. 4-5)

Pseudo-inverses are damped near singularities and projectors are exact
(:mod:`hqp_caging.linalg`).

Set-based tasks (collision, distance, cross, obstacle) are switched on when
their value is past its threshold (the paper's activation rule: r > 14 m,
r < 8 m, ...). With ``activation="directional"`` (default) a violated row is
switched on only if the velocity composed without it would push the value
further out (the set-based rule of Moe et al., 2016); this avoids holding the
value at the threshold when the other tasks already bring it back, and makes
NSB and HQP coincide whenever HQP's inequality is active. When switched on, a
row asks ``J v = lambda (bound - sigma)``. ``activation="threshold"`` switches
violated rows on unconditionally.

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

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError
from hqp_caging.linalg import RowBasis, damped_pinv_apply
from hqp_caging.merger import MergeResult, VelocityLimits, evaluate_tasks
from hqp_caging.tasks.task import Task, TaskEvaluation, TaskKind

__all__ = ["NSBMerger", "compose", "saturation_scale"]

Activation = Literal["directional", "threshold"]

#: One active block: (task name, Jacobian rows, velocity target).
Block = tuple[str, FloatArray, FloatArray]


def saturation_scale(base: FloatArray, contribution: FloatArray, v_max: float) -> float:
    """Largest alpha in [0, 1] with |base_i + alpha c_i| <= v_max for both vessels.

    Args:
        base: accumulated stacked velocity, each vessel within the bound [m/s].
        contribution: stacked velocity to add [m/s].
        v_max: speed bound [m/s].

    """
    alpha = 1.0
    for i in (0, 2):
        cx, cy = float(contribution[i]), float(contribution[i + 1])
        c2 = cx * cx + cy * cy
        if c2 <= 1e-30:
            continue
        ux, uy = float(base[i]), float(base[i + 1])
        uc = ux * cx + uy * cy
        slack = v_max * v_max - (ux * ux + uy * uy)
        disc = uc * uc + c2 * max(slack, 0.0)
        root = (-uc + math.sqrt(disc)) / c2
        alpha = min(alpha, max(root, 0.0))
    return alpha


def compose(
    blocks: Sequence[Block], v_max: float | None = None
) -> tuple[FloatArray, bool, dict[str, FloatArray]]:
    """NSB composition (eq. 3) of active blocks, optionally saturated.

    Args:
        blocks: (name, J, target) in priority order.
        v_max: speed bound [m/s] for priority-keeping saturation, or None.

    Returns:
        The stacked velocity [m/s], whether saturation cut a contribution, and
        each block's projected contribution (after scaling).

    """
    basis = RowBasis(4)
    v = np.zeros(4)
    saturated = False
    contributions: dict[str, FloatArray] = {}
    for name, jac, target in blocks:
        c = basis.project(damped_pinv_apply(jac, target))
        if v_max is not None:
            alpha = saturation_scale(v, c, v_max)
            if alpha < 1.0 - 1e-12:
                saturated = True
                c = alpha * c
        v = v + c
        contributions[name] = c
        basis.add(jac)
    return v, saturated, contributions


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
        self, tasks: Sequence[Task], p: FloatArray, limits: VelocityLimits | None = None
    ) -> MergeResult:
        """Merge ``tasks`` (highest priority first) at stacked positions ``p`` [m]."""
        return self.merge_evaluated(evaluate_tasks(tasks, p), limits)

    def active_blocks(self, evaluations: Sequence[TaskEvaluation]) -> list[Block]:
        """Decide which rows are on and return them as blocks in priority order."""
        blocks: list[Block] = []
        for k, ev in enumerate(evaluations):
            if ev.kind is TaskKind.EQUALITY:
                blocks.append((ev.name, ev.jacobian, ev.target))
                continue
            rows = [i for i, bad in enumerate(ev.violated) if bad]
            if rows and self.activation == "directional":
                lower = [
                    (e.name, e.jacobian, e.target)
                    for e in evaluations[k + 1 :]
                    if e.kind is TaskKind.EQUALITY
                ]
                nominal, _, _ = compose(blocks + lower)
                rate = ev.jacobian[rows] @ nominal
                tgt = ev.target[rows]
                outward = rate > tgt if ev.kind is TaskKind.UPPER else rate < tgt
                rows = [i for i, out in zip(rows, outward, strict=True) if out]
            if rows:
                blocks.append((ev.name, ev.jacobian[rows], ev.target[rows]))
        return blocks

    def merge_evaluated(
        self, evaluations: Sequence[TaskEvaluation], limits: VelocityLimits | None = None
    ) -> MergeResult:
        """Merge already evaluated tasks (highest priority first)."""
        lim = limits if limits is not None else VelocityLimits()
        blocks = self.active_blocks(evaluations)
        v, saturated, _ = compose(blocks, lim.v_max if self.saturate else None)
        residuals = {name: float(np.linalg.norm(jac @ v - target)) for name, jac, target in blocks}
        return MergeResult(
            v=v,
            merger=self.name,
            backend="nsb",
            active=tuple(name for name, _, _ in blocks),
            saturated=saturated,
            residuals=residuals,
        )
