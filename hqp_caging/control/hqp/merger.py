"""HQP merger: the task priority list as a lexicographic QP, with a fallback chain.

The configured backend is tried first; if it raises, returns a non-finite
answer or breaks a hard bound, the next backend of the chain is tried, then
NSB with priority-keeping saturation, then the zero velocity. Every step down
is recorded in :attr:`MergeResult.fallbacks` with its reason; a merge never
raises because a solver failed.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from hqp_caging.control.hqp.backends import DEFAULT_BACKEND, default_chain, get_backend, get_spec
from hqp_caging.control.hqp.backends.daqp_fused import FusedDaqpMerge
from hqp_caging.control.hqp.lex_fused import FusedLexMerge
from hqp_caging.control.hqp.problem import (
    DEFAULT_REGULARIZATION,
    HierarchicalProblem,
    build_problem,
)
from hqp_caging.control.hqp.solver import HierarchySolution, HierarchySolver
from hqp_caging.control.hqp.speed import SpeedBound, SpeedModel
from hqp_caging.control.merger import (
    FallbackEvent,
    MergeResult,
    VelocityLimits,
    evaluate_tasks,
    make_result,
    sample_hierarchy,
    zero_velocity,
)
from hqp_caging.control.nsb import NSBMerger
from hqp_caging.control.tasks.task import Task, TaskEvaluation
from hqp_caging.errors import ConfigError, SolverError

__all__ = ["HQPMerger"]

log = logging.getLogger(__name__)

#: A solution may exceed a hard bound by at most this much before it is rejected [m/s].
HARD_TOLERANCE = 1e-6
_DEFAULT_LIMITS = VelocityLimits()


#: The warm-up's limits: the no-backward rows on (every row kind a merge builds); its
#: tasks (:func:`sample_hierarchy`) ask for more than the speed bound, so the levels
#: saturate the polygon and the lower ones run in the upper ones' null space.
_WARM_UP_LIMITS = VelocityLimits(backward_axis=0.3)


class HQPMerger:
    """Lexicographic-QP merger.

    Args:
        backend: name of the first backend (see ``hqp-caging bench`` for the list).
        fallback: backends tried next, in order; ``None`` picks the accurate
            installed backends of :func:`default_chain` other than ``backend``.
            NSB (saturated) and the zero velocity always close the chain.
        regularization: Tikhonov weight on |v|^2 in each level QP.
        polygon_sides: K of the polygon inscribed in each vessel's speed disk.
        speed_model: ``"polygon"`` or ``"cone"`` (the exact cone; only the
            backends that take one can solve it, the others are skipped).

    Raises:
        UnknownBackendError: if a backend name is unknown or not installed.
        ConfigError: a negative regularization, an unknown speed model or
            fewer than 3 polygon sides.
    """

    name = "hqp"

    def __init__(
        self,
        backend: str = DEFAULT_BACKEND,
        fallback: Sequence[str] | None = None,
        regularization: float = DEFAULT_REGULARIZATION,
        polygon_sides: int = SpeedBound.polygon_sides,
        speed_model: SpeedModel = SpeedBound.speed_model,
    ) -> None:
        if not (regularization >= 0.0):
            raise ConfigError("regularization", regularization, "must be >= 0")
        #: How the speed disk is written in every level QP.
        self.speed = SpeedBound(speed_model, polygon_sides)
        get_spec(backend)
        for b in fallback or ():
            get_spec(b)
        self.backend = backend
        self.regularization = regularization
        self._first = get_backend(backend)
        self._fallback_names = None if fallback is None else [b for b in fallback if b != backend]
        self._fallbacks: list[HierarchySolver] | None = None
        # the fallback's Python path (the same answers; an HQP run loads no NSB kernel)
        self._nsb = NSBMerger(saturate=True, compiled=False)
        self._solution: HierarchySolution | None = None
        self._sides = self.speed.polygon_sides
        #: The first backend's one-call merge (stack, solve and checks
        #: compiled), when it has one and the speed bound is a polygon.
        self._fused: FusedDaqpMerge | FusedLexMerge | None = (
            None if self.speed.cone else getattr(self._first, "fused", None)
        )
        if isinstance(self._fused, FusedLexMerge):
            self._fused.regularization = regularization
        self._fused_result: MergeResult | None = None

    @property
    def last_solution(self) -> HierarchySolution | None:
        """The backend's solution behind the latest HQP result.

        None before the first merge, or when the latest merge fell back to
        NSB or the zero velocity.
        """
        res = self._fused_result
        if res is not None and self._fused is not None:
            calls = getattr(self._fused, "qp_calls", 1)
            return HierarchySolution(res.v, res.backend, calls, self._fused.solver_s)
        return self._solution

    @property
    def chain(self) -> list[HierarchySolver]:
        """The backends in the order they are tried (fallbacks are built on first use)."""
        if self._fallbacks is None:
            names = default_chain() if self._fallback_names is None else self._fallback_names
            self._fallbacks = [get_backend(b) for b in names if b != self.backend]
        return [self._first, *self._fallbacks]

    def prepare(self) -> None:
        """Build the fallback chain and solve one small hierarchy with each backend now.

        Otherwise the chain is built at the first merge that falls back, and on
        a fresh install its compiled level loops compile then (seconds). A
        boat node calls this before its loop; the simulator, whose clock
        waits, does not.
        """
        problem = build_problem(
            sample_hierarchy(6.0, 0.3), _WARM_UP_LIMITS, self.regularization, self.speed
        )
        for solver in self.chain:
            try:
                solver.solve(problem)
            except SolverError as exc:  # the merge will try the next one, as always
                log.info("HQP backend %s failed on the warm-up: %s", solver.name, exc.reason)

    def merge(
        self, tasks: Sequence[Task], p: object, limits: VelocityLimits | None = None
    ) -> MergeResult:
        """Merge ``tasks`` (highest priority first) at stacked positions ``p`` [m]."""
        return self.merge_evaluated(evaluate_tasks(tasks, p), limits)

    def _accept(
        self, problem: HierarchicalProblem, sol: HierarchySolution, events: list[FallbackEvent]
    ) -> MergeResult | None:
        """The merge result of ``sol``, or None (and an event) if it breaks a hard bound."""
        excess, saturated = problem.hard_status(sol.v)
        if not excess <= HARD_TOLERANCE:  # also catches NaN
            reason = f"hard bound violated by {excess:.2e} m/s"
            events.append(FallbackEvent(sol.backend, reason))
            log.info("HQP backend %s rejected: %s", sol.backend, reason)
            return None
        status = problem.task_status(sol.v)
        self._solution = sol
        return make_result(
            sol.v,
            self.name,
            sol.backend,
            status.active,
            saturated,
            tuple(events),
            status.residuals,
        )

    def merge_evaluated(
        self, evaluations: Sequence[TaskEvaluation], limits: VelocityLimits | None = None
    ) -> MergeResult:
        """Merge already evaluated tasks (highest priority first)."""
        lim = limits if limits is not None else _DEFAULT_LIMITS
        fused = self._fused
        if fused is not None:
            try:
                res = fused.merge(evaluations, lim, self._sides, HARD_TOLERANCE)
            except Exception as exc:  # a compile or load failure (numba's errors: no root)
                log.warning(
                    "HQP one-pass merge failed (%s: %s); the level loop runs from now on",
                    type(exc).__name__,
                    exc,
                )
                self._fused = res = None
            if res is not None:
                self._fused_result = res
                return res
            # Anything else: the Python path below, from the start.
        self._fused_result = None
        self._solution = None
        problem = build_problem(evaluations, lim, self.regularization, self.speed)
        first = self._first
        events: list[FallbackEvent] = []
        if not (problem.cone and not first.supports_cone):
            # The first backend, on its own: the path of nearly every merge.
            try:
                sol = first.solve(problem)
            except SolverError as exc:
                events.append(FallbackEvent(first.name, exc.reason))
                log.info("HQP backend %s failed: %s", first.name, exc.reason)
            else:
                res = self._accept(problem, sol, events)
                if res is not None:
                    return res
        else:
            events.append(FallbackEvent(first.name, "no exact speed cone support"))
        for solver in self.chain[1:]:
            if problem.cone and not solver.supports_cone:
                events.append(FallbackEvent(solver.name, "no exact speed cone support"))
                continue
            try:
                sol = solver.solve(problem)
            except SolverError as exc:
                events.append(FallbackEvent(solver.name, exc.reason))
                log.info("HQP backend %s failed: %s", solver.name, exc.reason)
                continue
            res = self._accept(problem, sol, events)
            if res is not None:
                return res
        try:
            res = self._nsb.merge_evaluated(evaluations, lim)
            if np.all(np.isfinite(res.v)):
                events.append(FallbackEvent("nsb", "used as fallback"))
                log.warning("HQP merge fell back to NSB: %s", events)
                return MergeResult(
                    v=res.v,
                    merger=self.name,
                    backend="nsb",
                    active=res.active,
                    saturated=res.saturated,
                    fallbacks=tuple(events),
                    residuals=res.residuals,
                )
            events.append(FallbackEvent("nsb", "non-finite velocity"))
        except Exception as exc:  # last line of defence: never crash mid-mission
            events.append(FallbackEvent("nsb", f"{type(exc).__name__}: {exc}"))
        log.error("HQP merge fell back to zero velocity: %s", events)
        return MergeResult(
            v=zero_velocity(), merger=self.name, backend="zero", fallbacks=tuple(events)
        )
