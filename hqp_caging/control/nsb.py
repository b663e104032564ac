"""Null-Space-based Behavioral control (paper section III-B, eq. 2-5).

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

With numba installed the merge runs in one compiled kernel
(:mod:`hqp_caging.control._nsb_kernel`) with the same operations in the same
order, so that it answers the same bit for bit (a start-up probe and the
tests compare both paths); stacks it does not repeat exactly (a block of
more than two rows, a damped pseudo-inverse) take the Python path below.
"""

from __future__ import annotations

import logging
import math
import struct
from collections.abc import Sequence
from itertools import compress
from typing import Any, Literal

import numpy as np

from hqp_caging.control.linalg import (
    DAMPING_EPS,
    DAMPING_MAX,
    Vec,
    damped_pinv_apply,
    extend_basis,
)
from hqp_caging.control.merger import (
    MergeResult,
    VelocityLimits,
    evaluate_tasks,
    make_result,
    sample_hierarchy,
)
from hqp_caging.control.tasks.barycenter import BARYCENTER_ROWS
from hqp_caging.control.tasks.task import Row, Task, TaskEvaluation, TaskKind
from hqp_caging.errors import ConfigError

__all__ = ["Block", "NSBMerger", "compose", "saturation_scale"]

log = logging.getLogger(__name__)

Activation = Literal["directional", "threshold"]

LAM2 = DAMPING_MAX**2

#: One active block: (task name, Jacobian rows, velocity target per row).
Block = tuple[str, Sequence[Row], Sequence[float]]

_ZERO: Vec = (0.0, 0.0, 0.0, 0.0)
_DEFAULT_V_MAX = VelocityLimits().v_max
_EQUALITY = TaskKind.EQUALITY
_UPPER = TaskKind.UPPER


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


def _pinv(rows: Sequence[Row], target: Sequence[float]) -> Vec:
    """J^+ target with variable damping (closed form for one and two rows)."""
    if rows is BARYCENTER_ROWS:
        # The two-row formula below with its constants substituted (Gram
        # matrix I/2, no damping, determinant 1/4): the same operations on
        # the same floats, so the same bits.
        x0, x1 = target[0], target[1]
        y0 = (0.5 * x0 - 0.0 * x1) / 0.25
        y1 = (0.5 * x1 - 0.0 * x0) / 0.25
        u = y0 * 0.5 + y1 * 0.0
        w = y0 * 0.0 + y1 * 0.5
        return (u, w, u, w)
    m = len(rows)
    if m == 1:
        r0, r1, r2, r3 = rows[0]
        s2 = r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3
        if s2 > 0.0:
            smin = math.sqrt(s2)
            lam2 = 0.0 if smin >= DAMPING_EPS else (1.0 - (smin / DAMPING_EPS) ** 2) * LAM2
            k = target[0] / (s2 + lam2)
            return (k * r0, k * r1, k * r2, k * r3)
        return _ZERO
    if m == 2:
        a0, a1, a2, a3 = rows[0]
        b0, b1, b2, b3 = rows[1]
        g00 = a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3
        g01 = a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3
        g11 = b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3
        half_tr = 0.5 * (g00 + g11)
        disc = math.sqrt(max(half_tr * half_tr - (g00 * g11 - g01 * g01), 0.0))
        smin = math.sqrt(max(half_tr - disc, 0.0))
        lam2 = 0.0 if smin >= DAMPING_EPS else (1.0 - (smin / DAMPING_EPS) ** 2) * LAM2
        a, b, d = g00 + lam2, g01, g11 + lam2
        det = a * d - b * b
        if det <= 0.0:  # J = 0
            return _ZERO
        x0, x1 = target[0], target[1]
        y0 = (d * x0 - b * x1) / det
        y1 = (a * x1 - b * x0) / det
        return (y0 * a0 + y1 * b0, y0 * a1 + y1 * b1, y0 * a2 + y1 * b2, y0 * a3 + y1 * b3)
    return damped_pinv_apply(rows, target)


def _add(
    v: Vec, basis: list[Vec], rows: Sequence[Row], target: Sequence[float], v_max: float | None
) -> tuple[Vec, bool]:
    """One block of eq. 2-3: ``v + alpha N_{1,k-1} J_k^+ target``; also whether alpha < 1.

    ``basis`` is the orthonormal row basis of the blocks added so far (not
    extended here: the caller extends it). The barycenter's and the one-row
    pseudo-inverses and the per-vessel saturation are written out (the operations of :func:`_pinv`
    and :func:`saturation_scale` in the same order, so the same bits).
    """
    if rows is BARYCENTER_ROWS:  # as in _pinv
        x0, x1 = target[0], target[1]
        y0 = (0.5 * x0 - 0.0 * x1) / 0.25
        y1 = (0.5 * x1 - 0.0 * x0) / 0.25
        c0 = c2 = y0 * 0.5 + y1 * 0.0
        c1 = c3 = y0 * 0.0 + y1 * 0.5
    elif len(rows) == 1:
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
        c0, c1, c2, c3 = _pinv(rows, target)
    for q0, q1, q2, q3 in basis:
        d = q0 * c0 + q1 * c1 + q2 * c2 + q3 * c3
        c0 -= d * q0
        c1 -= d * q1
        c2 -= d * q2
        c3 -= d * q3
    v0, v1, v2, v3 = v
    if v_max is None:
        return (v0 + c0, v1 + c1, v2 + c2, v3 + c3), False
    alpha = 1.0
    vv = v_max * v_max
    cc = c0 * c0 + c1 * c1
    if not cc <= 1e-30:
        uc = v0 * c0 + v1 * c1
        slack = vv - (v0 * v0 + v1 * v1)
        root = (-uc + math.sqrt(uc * uc + cc * (0.0 if slack < 0.0 else slack))) / cc
        if root < alpha:
            alpha = 0.0 if root < 0.0 else root
    cc = c2 * c2 + c3 * c3
    if not cc <= 1e-30:
        uc = v2 * c2 + v3 * c3
        slack = vv - (v2 * v2 + v3 * v3)
        root = (-uc + math.sqrt(uc * uc + cc * (0.0 if slack < 0.0 else slack))) / cc
        if root < alpha:
            alpha = 0.0 if root < 0.0 else root
    if alpha < 1.0 - 1e-12:
        return (
            v0 + alpha * c0,
            v1 + alpha * c1,
            v2 + alpha * c2,
            v3 + alpha * c3,
        ), True
    return (v0 + c0, v1 + c1, v2 + c2, v3 + c3), False


def compose(blocks: Sequence[Block], v_max: float | None = None) -> tuple[Vec, bool]:
    """NSB composition (eq. 3) of active blocks, optionally saturated.

    Args:
        blocks: (name, rows, target) in priority order.
        v_max: speed bound [m/s] for priority-keeping saturation, or None.

    Returns:
        The stacked velocity [m/s] and whether saturation cut a contribution.
    """
    v = _ZERO
    basis: list[Vec] = []
    saturated = False
    last = len(blocks) - 1
    for k, (_, rows, target) in enumerate(blocks):
        v, cut = _add(v, basis, rows, target, v_max)
        saturated = saturated or cut
        if k != last:
            extend_basis(basis, rows)
    return v, saturated


_kernel: Any = None
_kernel_loaded = False


def _load_kernel() -> Any:
    """The compiled merge (:func:`hqp_caging.control._nsb_kernel.nsb_merge`), or None.

    Loaded (or compiled and cached, once per checkout) at the first call in
    a process; None when numba does not import or the kernel fails to load.
    """
    global _kernel, _kernel_loaded
    if not _kernel_loaded:
        _kernel_loaded = True
        try:
            from hqp_caging.control._nsb_kernel import nsb_merge

            _kernel = nsb_merge
        except Exception as exc:  # ImportError, or numba's errors (no common root)
            log.info("compiled NSB merge unavailable: %s: %s", type(exc).__name__, exc)
            _kernel = None
    return _kernel


class _CompiledMerge:
    """One merger's buffers for the compiled kernel (not thread-safe: shared between calls).

    Args:
        kernel: the compiled merge.
        name: the merger name put in the results.
    """

    def __init__(self, kernel: Any, name: str) -> None:
        from hqp_caging.control._nsb_kernel import OUT_HEAD, WORK_WORDS

        self._kernel = kernel
        self._name = name
        self._head = OUT_HEAD
        self._work = WORK_WORDS
        self._fin = np.zeros(256)
        self._view = self._fin.data
        self._fws = np.zeros(WORK_WORDS + 4 * 32)
        self._packers: dict[int, Any] = {}

    def merge(
        self, evaluations: Sequence[TaskEvaluation], v_max: float | None, directional: bool
    ) -> MergeResult | None:
        """The merge's result, or None (take the Python path: see the kernel's codes)."""
        data: list[Any] = [
            0.0,
            0.0 if v_max is None else v_max,
            0.0 if v_max is None else 1.0,
            1.0 if directional else 0.0,
        ]
        names: list[str] = []
        append = names.append
        for name, kind, _, rows, target, violated in evaluations:
            # the kernel's kind codes; a set-based task none of whose rows is
            # violated adds no block and decides nothing (as in _decide)
            if kind is _EQUALITY:
                code = 0.0
            elif True in violated:
                code = 1.0 if kind is _UPPER else 2.0
            else:
                continue
            m = len(rows)
            if len(target) != m or len(violated) != m:
                return None
            append(name)
            data += (code, m)
            entries: Sequence[Sequence[float]] = rows  # checked: not every caller is typed
            for row in entries:
                if len(row) != 4:
                    return None
                data += row
            data += target
            data += violated
        n = len(names)
        data[0] = n
        size = len(data)
        if size > self._fin.size:
            self._fin = np.zeros(2 * size)
            self._view = self._fin.data
        if self._work + 4 * n > self._fws.size:
            self._fws = np.zeros(self._work + 8 * n)
        pack = self._packers.get(size)
        if pack is None:
            pack = self._packers[size] = struct.Struct(f"{size}d").pack_into
        try:
            pack(self._view, 0, *data)
        except struct.error:  # an entry that is not a number
            return None
        fws = self._fws
        if self._kernel(self._fin, fws, size) != 0:
            return None
        head = self._head
        out = fws[: head + 2 * n].tolist()
        flags = out[head : head + n]
        active = tuple(compress(names, flags))
        return make_result(
            fws[:4].copy(),
            self._name,
            "nsb",
            active,
            out[4] != 0.0,
            (),
            dict(zip(active, compress(out[head + n :], flags), strict=True)),
        )


class NSBMerger:
    """Analytic NSB merger with set-based activation and priority-keeping saturation.

    Args:
        saturate: apply the speed bound of the limits passed to :meth:`merge`.
        activation: ``"directional"`` (default) or ``"threshold"``, see module doc.
        compiled: merge in the compiled kernel when numba is installed and
            the start-up probe agrees with the Python path (the same answers
            bit for bit); False: always the Python path.

    The no-backward-motion limit is not part of NSB (it has no constraints);
    :attr:`VelocityLimits.backward_axis` is ignored here.
    """

    name = "nsb"

    def __init__(
        self,
        saturate: bool = True,
        activation: Activation = "directional",
        compiled: bool = True,
    ) -> None:
        if activation not in ("directional", "threshold"):
            raise ConfigError("activation", activation, "must be 'directional' or 'threshold'")
        self.saturate = saturate
        self.activation: Activation = activation
        self._directional = activation == "directional"
        kernel = _load_kernel() if compiled else None
        self._compiled: _CompiledMerge | None = (
            _CompiledMerge(kernel, self.name) if kernel is not None else None
        )
        if self._compiled is not None and not self._probe():
            log.info("compiled NSB merge differs from the Python path on the probe, not used")
            self._compiled = None

    @property
    def compiled(self) -> bool:
        """Whether merges run in the compiled kernel (where it does not decline)."""
        return self._compiled is not None

    def _probe(self) -> bool:
        """Whether the kernel and the Python path merge three stacks alike, bit for bit.

        The stacks: saturated, a directional probe that keeps a violated row
        off, a block of one violated row.
        """
        assert self._compiled is not None
        for target, gap in ((5.0, 0.1), (0.4, -0.3), (0.3, 0.6)):
            evaluations = sample_hierarchy(target, gap)
            out = self._compiled.merge(evaluations, 1.4, self._directional)
            ref = self._merge_python(evaluations, 1.4)
            if out is None or not (
                out.v.tobytes() == ref.v.tobytes()
                and out.active == ref.active
                and list(out.residuals.items()) == list(ref.residuals.items())
                and out.saturated is ref.saturated
            ):
                return False
        return True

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
    ) -> tuple[list[Block], Vec, bool]:
        """Active blocks, their (saturated) composition and whether saturation cut, in one pass.

        The directional probe of a violated set-based task composes the tasks
        above it and the equality tasks below it; when the task stays off and
        no violated set-based task follows, that probe is the final answer.
        The row basis is extended only while a later block can still be added.
        """
        blocks: list[Block] = []
        v = _ZERO
        basis: list[Vec] = []
        saturated = False
        equality = TaskKind.EQUALITY
        # Index of the last evaluation that can still add a block: the last
        # equality task or violated set-based task.
        last_set = -1
        last_any = -1
        for k, (_, kind, _, _, _, violated) in enumerate(evaluations):
            if kind is equality:
                last_any = k
            elif True in violated:
                last_set = last_any = k
        directional = self.activation == "directional"
        rows: Sequence[Row]
        target: Sequence[float]
        for k, (name, kind, _, rows, target, violated) in enumerate(evaluations):
            if k > last_any:
                break
            if kind is not equality:
                if True not in violated:
                    continue
                idx = [0] if len(violated) == 1 else [i for i, bad in enumerate(violated) if bad]
                if directional:
                    pv, psat = v, saturated
                    pbasis = list(basis)
                    lower = [e for e in evaluations[k + 1 :] if e.kind is equality]
                    n_lower = len(lower)
                    for j, e in enumerate(lower):
                        pv, cut = _add(pv, pbasis, e.rows, e.target, v_max)
                        psat = psat or cut
                        if j != n_lower - 1:
                            extend_basis(pbasis, e.rows)
                    p0, p1, p2, p3 = pv
                    upper = kind is TaskKind.UPPER
                    keep = []
                    for i in idx:
                        r0, r1, r2, r3 = rows[i]
                        rate = r0 * p0 + r1 * p1 + r2 * p2 + r3 * p3
                        if rate > target[i] if upper else rate < target[i]:
                            keep.append(i)
                    if not keep:
                        if k == last_set:  # nothing below can switch on: the probe is final
                            blocks.extend((e.name, e.rows, e.target) for e in lower)
                            return blocks, pv, psat
                        continue
                    idx = keep
                if len(idx) != len(rows):
                    rows = [rows[i] for i in idx]
                    target = [target[i] for i in idx]
            blocks.append((name, rows, target))
            v, cut = _add(v, basis, rows, target, v_max)
            saturated = saturated or cut
            if k != last_any:
                extend_basis(basis, rows)
        return blocks, v, saturated

    def merge_evaluated(
        self, evaluations: Sequence[TaskEvaluation], limits: VelocityLimits | None = None
    ) -> MergeResult:
        """Merge already evaluated tasks (highest priority first)."""
        v_max = (limits.v_max if limits is not None else _DEFAULT_V_MAX) if self.saturate else None
        if self._compiled is not None:
            res = self._compiled.merge(evaluations, v_max, self._directional)
            if res is not None:
                return res
        return self._merge_python(evaluations, v_max)

    def _merge_python(
        self, evaluations: Sequence[TaskEvaluation], v_max: float | None
    ) -> MergeResult:
        """:meth:`merge_evaluated` without the compiled kernel."""
        blocks, v, saturated = self._decide(evaluations, v_max)
        v0, v1, v2, v3 = v
        residuals = {}
        for name, rows, target in blocks:
            if len(rows) == 1:  # the loop below for one row (0.0 + x * x == x * x)
                r0, r1, r2, r3 = rows[0]
                err = (r0 * v0 + r1 * v1 + r2 * v2 + r3 * v3) - target[0]
                residuals[name] = math.sqrt(err * err)
                continue
            acc = 0.0
            for (r0, r1, r2, r3), t in zip(rows, target, strict=False):
                err = (r0 * v0 + r1 * v1 + r2 * v2 + r3 * v3) - t
                acc += err * err
            residuals[name] = math.sqrt(acc)
        return make_result(
            np.array(v),
            self.name,
            "nsb",
            tuple([name for name, _, _ in blocks]),
            saturated,
            (),
            residuals,
        )
