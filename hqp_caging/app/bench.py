"""Solver benchmark: NSB and every HQP backend on a fixed, seeded set of formation states.

``hqp-caging bench [--states N] [--seed S] [--json FILE]`` prints, for NSB and
for each installed HQP backend:

* ``median_us`` / ``p95_us``: wall time of one merge [us]: the merger layer
  alone (problem building, every level, checks), for both vessels at once;
  for NSB and the default backend each state is merged three times in each
  of ``TIMING_ROUNDS`` rounds and the fastest run kept, so that timer noise
  of a shared machine does not dominate (the millisecond-scale backends run
  once); a round times NSB over every state, then the default, then the
  floor below, so that a change of load during the run moves all three
  alike (one pass over the states takes only milliseconds). Task evaluation (the layer
  above, shared by both mergers) is reported separately as ``eval_us``;
* ``max_dev_vs_reference``: largest deviation [m/s] from the certified
  reference solution (:mod:`hqp_caging.control.hqp.reference`) over the states the
  backend solved (for NSB: over the states where no inequality is active;
  for the exact-cone backend: against the IPOPT cone reference, on every
  10th state);
* ``failures``: states where the backend raised or was rejected (the merger
  would move down its fallback chain).

and ``max_nsb_hqp_dev_unconstrained``: the largest deviation between HQP
(default backend with its fallback chain) and NSB on the states where no
inequality is active (no speed bound, no backward bound, no set-based task).

The floor, measured in the same run:

* ``daqp_raw_median_us`` / ``daqp_raw_p95_us``: a bare ``daqp.solve`` on
  exactly the rows, bounds and settings the default backend passes (the
  problem built beforehand, best of three per state in each round, timed in
  the same rounds as the mergers);
  ``hqp_default_chain.over_raw`` and ``nsb.over_raw`` are the mergers'
  medians over it;
* per sequential backend, ``solver_median_us``: the wall time of its QP
  solver's bare calls inside the merge, summed over the levels of one merge
  (with numba, the compiled level loop writes each level QP in the solver's
  own form and the call alone is timed: ``quadprog.solve_qp`` on ``P, -q,
  -G^T, -h``, ``daqp.solve`` on the rows; the solvers reached through
  qpsolvers are timed with ``qpsolvers.solve_problem`` and its conversions),
  and ``merge_over_solver``, the median over states of merge time / solver
  time: the cost of the wrapper (problem building, reductions, checks)
  relative to the solver itself (``experiments/sequential_overhead.py``
  replays the recorded bare calls on their own as a check). For
  ``daqp-hier``, whose merge runs in one compiled call when numba is
  installed, the solver time is DAQP's own setup + solve time as DAQP
  reports it.

Every absolute time depends on the machine and its load; the ratios, taken
in one run, are what compares.

The states are drawn per category, with weights that resemble a mission
(most ticks have no set-based task on) while every activation is covered:
nominal formations, far targets that saturate the speed bound, large turns,
vessels closer than the collision threshold (down to on top of each other),
farther than the distance threshold, crossed formations, a vessel near a
circular obstacle, and no-backward-motion constraints with the target behind.
Per-category medians are reported too.
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.control.hqp.backends import DEFAULT_BACKEND, available_backends, get_spec
from hqp_caging.control.hqp.backends.daqp_hier import DaqpHierarchicalSolver, sense_and_breaks
from hqp_caging.control.hqp.merger import HQPMerger
from hqp_caging.control.hqp.problem import HierarchicalProblem, build_problem
from hqp_caging.control.hqp.reference import solve_reference
from hqp_caging.control.hqp.speed import SpeedBound
from hqp_caging.control.merger import MergeResult, VelocityLimits, evaluate_tasks
from hqp_caging.control.nsb import NSBMerger
from hqp_caging.control.tasks import (
    BarycenterTask,
    CollisionTask,
    CrossTask,
    DistanceTask,
    ObstacleTask,
    OrientationTask,
    Task,
    TaskEvaluation,
)
from hqp_caging.interfaces.geometry import unit, wrap_angle

__all__ = ["CATEGORIES", "BenchState", "format_table", "make_states", "run_benchmark"]

#: The exact speed cone, for the cone backends and their reference.
_CONE = SpeedBound("cone")

#: Interleaved rounds of the NSB, default-backend and floor timings (see module doc).
TIMING_ROUNDS = 5

#: Category name -> weight in the state mix.
CATEGORIES: dict[str, float] = {
    "nominal": 4.0,
    "saturated": 1.0,
    "turn": 1.0,
    "backward": 1.0,
    "collision": 1.0,
    "distance": 1.0,
    "cross": 1.0,
    "obstacle": 1.0,
    "coincident": 0.5,
}


@dataclass(frozen=True)
class BenchState:
    """One benchmark case.

    Attributes:
        category: which activation the case is built to exercise.
        p: stacked positions [m].
        tasks: priority list, highest first.
        limits: hard limits.
    """

    category: str
    p: FloatArray
    tasks: tuple[Task, ...]
    limits: VelocityLimits


def make_state(rng: np.random.Generator, category: str) -> BenchState:
    """Draw one state of ``category`` from ``rng``."""
    phi = float(rng.uniform(-math.pi, math.pi))
    r = {
        "collision": float(rng.uniform(0.5, 8.0)),
        "distance": float(rng.uniform(14.0, 22.0)),
        "coincident": float(rng.choice([0.0, rng.uniform(0.0, 1e-3)])),
    }.get(category, float(rng.uniform(8.5, 13.5)))
    p_port = rng.uniform(-50.0, 50.0, size=2)
    p = np.concatenate([p_port, p_port + r * unit(phi - math.pi / 2.0)])
    bary = 0.5 * (p[0:2] + p[2:4])
    reach = (
        float(rng.uniform(20.0, 120.0)) if category == "saturated" else float(rng.uniform(0.0, 8.0))
    )
    bearing = float(rng.uniform(-math.pi, math.pi))
    if category == "backward":
        bearing = phi + math.pi + float(rng.uniform(-1.2, 1.2))
    goal = bary + reach * unit(bearing)
    orient_err = (
        float(rng.uniform(-math.pi, math.pi)) if category == "turn" else float(rng.normal(0, 0.1))
    )
    axis = phi + float(rng.normal(0.0, 0.2))
    if category == "cross":
        axis = phi + math.pi + float(rng.uniform(-1.0, 1.0))
    tasks: list[Task] = [
        CollisionTask(fallback=unit(phi - math.pi / 2.0)),
        DistanceTask(),
        CrossTask(axis=axis),
    ]
    if category == "obstacle":
        who = p[0:2] if rng.random() < 0.5 else p[2:4]
        radius = float(rng.uniform(1.0, 5.0))
        centre = who + (radius + float(rng.uniform(0.5, 3.0))) * unit(rng.uniform(-3.2, 3.2))
        tasks.append(ObstacleTask(centre, radius, margin=2.0))
    tasks.append(OrientationTask(desired=wrap_angle(phi + orient_err)))
    tasks.append(BarycenterTask(desired=goal))
    backward = category == "backward" or rng.random() < 0.2
    limits = VelocityLimits(backward_axis=phi if backward else None)
    return BenchState(category, p, tuple(tasks), limits)


def make_states(n: int, seed: int = 0) -> list[BenchState]:
    """``n`` states drawn from ``seed``; categories in proportion to their weights."""
    rng = np.random.default_rng(seed)
    names = list(CATEGORIES)
    weights = np.array([CATEGORIES[c] for c in names])
    counts = np.floor(n * weights / weights.sum()).astype(int)
    counts[0] += n - int(counts.sum())
    order = [c for c, k in zip(names, counts, strict=True) for _ in range(k)]
    return [make_state(rng, c) for c in order]


def _best_of(fn: Callable[[], MergeResult], repeats: int = 3) -> tuple[MergeResult, float]:
    best = math.inf
    out: MergeResult | None = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    assert out is not None
    return out, best * 1e6


def daqp_raw_us(problem: HierarchicalProblem, repeats: int = 3) -> float:
    """Best-of-``repeats`` wall time [us] of a bare ``daqp.solve`` on ``problem``'s rows.

    The call is the one :class:`DaqpHierarchicalSolver` makes (same arrays,
    break points and settings), with nothing around it.
    """
    import daqp

    ref = DaqpHierarchicalSolver()
    sense, breaks = sense_and_breaks(problem)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        daqp.solve(
            None,
            None,
            problem.M,
            problem.ub,
            problem.lb,
            sense,
            breaks,
            primal_tol=ref.primal_tol,
            rho_soft=ref.rho_soft,
        )
        best = min(best, time.perf_counter() - t0)
    return best * 1e6


def _stats(times: Sequence[float]) -> tuple[float, float]:
    return statistics.median(times), float(np.percentile(np.asarray(times), 95))


def _by_category(states: Sequence[BenchState], times: Sequence[float]) -> dict[str, float]:
    cats: dict[str, list[float]] = {}
    for st, t in zip(states, times, strict=True):
        cats.setdefault(st.category, []).append(t)
    return {c: statistics.median(v) for c, v in cats.items()}


def run_benchmark(
    n_states: int = 1000,
    seed: int = 0,
    backends: Sequence[str] | None = None,
    progress: TextIO | None = None,
) -> dict[str, Any]:
    """Run the benchmark and return the JSON-ready report (see module docstring)."""
    with warnings.catch_warnings():
        # Third-party solvers warn on non-convergence; failures are counted instead.
        warnings.simplefilter("ignore")
        return _run(n_states, seed, backends, progress)


def _run(
    n_states: int, seed: int, backends: Sequence[str] | None, progress: TextIO | None
) -> dict[str, Any]:
    states = make_states(n_states, seed)
    names = list(backends) if backends is not None else available_backends()
    for b in names:
        get_spec(b)
    evals: list[list[TaskEvaluation]] = []
    eval_times: list[float] = []
    for st in states:
        t0 = time.perf_counter()
        evals.append(evaluate_tasks(st.tasks, st.p))
        eval_times.append((time.perf_counter() - t0) * 1e6)
    refs: list[FloatArray] = []
    cone_refs: list[FloatArray | None] = []
    need_cone = any(get_spec(b).supports_cone for b in names)
    cone_every = 10  # the IPOPT cone reference costs ~25 ms: every 10th state
    nsb = NSBMerger()
    chain = HQPMerger()
    free: list[int] = []
    nsb_dev = 0.0
    nsb_hqp_dev = 0.0
    chain_dev = 0.0
    chain_fallbacks = 0
    nsb_results: list[MergeResult] = []
    chain_results: list[MergeResult] = []
    # Timing loops first, each merger on its own (warm caches, as in a control
    # loop), in interleaved rounds with the floor; per state the fastest run.
    problems = [build_problem(evs, st.limits) for st, evs in zip(states, evals, strict=True)]
    n = len(states)
    nsb_times = [math.inf] * n
    chain_times = [math.inf] * n
    raw_times = [math.inf] * n
    for _ in range(TIMING_ROUNDS):
        nsb_results.clear()
        chain_results.clear()
        for i, (st, evs) in enumerate(zip(states, evals, strict=True)):
            res, dt = _best_of(partial(nsb.merge_evaluated, evs, st.limits))
            nsb_results.append(res)
            nsb_times[i] = min(nsb_times[i], dt)
        for i, (st, evs) in enumerate(zip(states, evals, strict=True)):
            hq, dt = _best_of(partial(chain.merge_evaluated, evs, st.limits))
            chain_results.append(hq)
            chain_times[i] = min(chain_times[i], dt)
        for i, prob in enumerate(problems):
            raw_times[i] = min(raw_times[i], daqp_raw_us(prob))
    for i, (st, evs) in enumerate(zip(states, evals, strict=True)):
        prob = build_problem(evs, st.limits)
        ref = solve_reference(prob)
        refs.append(ref)
        cone_refs.append(
            solve_reference(build_problem(evs, st.limits, speed=_CONE))
            if need_cone and i % cone_every == 0
            else None
        )
        res, hq = nsb_results[i], chain_results[i]
        chain_dev = max(chain_dev, float(np.max(np.abs(hq.v - ref))))
        chain_fallbacks += bool(hq.fallbacks)
        set_on = any(e.is_set_based and e.name in res.active for e in evs)
        if not prob.active_inequalities(ref) and not res.saturated and not set_on:
            free.append(i)
            nsb_dev = max(nsb_dev, float(np.max(np.abs(res.v - ref))))
            nsb_hqp_dev = max(nsb_hqp_dev, float(np.max(np.abs(res.v - hq.v))))
    med, p95 = _stats(nsb_times)
    cmed, cp95 = _stats(chain_times)
    rmed, rp95 = _stats(raw_times)
    report: dict[str, Any] = {
        "n_states": n_states,
        "seed": seed,
        "n_unconstrained": len(free),
        "default_backend": DEFAULT_BACKEND,
        "eval_us": statistics.median(eval_times),
        "daqp_raw_median_us": rmed,
        "daqp_raw_p95_us": rp95,
        "nsb": {
            "median_us": med,
            "p95_us": p95,
            "over_raw": med / rmed,
            "max_dev_vs_reference": nsb_dev,
            "failures": 0,
            "by_category_us": _by_category(states, nsb_times),
        },
        "hqp_default_chain": {
            "median_us": cmed,
            "p95_us": cp95,
            "over_raw": cmed / rmed,
            "p95_over_median": cp95 / cmed,
            "max_dev_vs_reference": chain_dev,
            "failures": 0,
            "fallbacks": chain_fallbacks,
            "by_category_us": _by_category(states, chain_times),
        },
        "hqp": {},
        "descriptions": {},
        "max_nsb_hqp_dev_unconstrained": nsb_hqp_dev,
    }
    for name in names:
        spec = get_spec(name)
        merger = HQPMerger(
            backend=name, fallback=[], speed_model="cone" if spec.supports_cone else "polygon"
        )
        repeats = 3 if name == DEFAULT_BACKEND else 1
        times: list[float] = []
        solver_times: list[float] = []
        ratios: list[float] = []
        devs: list[float] = []
        fails = 0
        for i, (st, evs) in enumerate(zip(states, evals, strict=True)):
            res, dt = _best_of(partial(merger.merge_evaluated, evs, st.limits), repeats)
            times.append(dt)
            if res.fallbacks:
                fails += 1
                continue
            sol = merger.last_solution
            if sol is not None and sol.solver_s > 0.0:
                solver_times.append(sol.solver_s * 1e6)
                ratios.append(dt / (sol.solver_s * 1e6))
            ref_i = cone_refs[i] if spec.supports_cone else refs[i]
            if ref_i is not None:
                devs.append(float(np.max(np.abs(res.v - ref_i))))
        med, p95 = _stats(times)
        report["hqp"][name] = {
            "median_us": med,
            "p95_us": p95,
            "max_dev_vs_reference": max(devs, default=math.nan),
            "failures": fails,
            "solver_median_us": statistics.median(solver_times) if solver_times else math.nan,
            "merge_over_solver": statistics.median(ratios) if ratios else math.nan,
        }
        report["descriptions"][name] = spec.description + (
            "" if spec.accurate else " [excluded from the default chain]"
        )
        if progress is not None:
            progress.write(f"  {name:14s} done\n")
            progress.flush()
    return report


def format_table(report: dict[str, Any]) -> str:
    """Render the report as a Markdown table."""
    lines = [
        "| merger / backend | median [us] | p95 [us] | max dev vs reference [m/s] | failures "
        "| solver median [us] | merge / solver |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    raw = report["daqp_raw_median_us"]
    lines.append(
        f"| bare daqp.solve on the default backend's rows (floor) | {raw:.1f} | "
        f"{report['daqp_raw_p95_us']:.1f} | | | {raw:.1f} | 1.0 |"
    )
    n = report["nsb"]
    lines.append(
        f"| NSB (analytic) | {n['median_us']:.1f} | {n['p95_us']:.1f} | "
        f"{n['max_dev_vs_reference']:.1e} (unconstrained states) | {n['failures']} | "
        f"| {n['over_raw']:.2f} x floor |"
    )
    c = report["hqp_default_chain"]
    lines.append(
        f"| HQP default ({report['default_backend']} + fallback chain) | {c['median_us']:.1f} | "
        f"{c['p95_us']:.1f} | {c['max_dev_vs_reference']:.1e} | 0 ({c['fallbacks']} fallbacks) "
        f"| | {c['over_raw']:.2f} x floor |"
    )
    for name, row in report["hqp"].items():
        lines.append(
            f"| HQP {name} alone | {row['median_us']:.1f} | {row['p95_us']:.1f} | "
            f"{row['max_dev_vs_reference']:.1e} | {row['failures']} | "
            f"{row['solver_median_us']:.1f} | {row['merge_over_solver']:.2f} |"
        )
    lines.append("")
    cats = report["nsb"]["by_category_us"]
    lines.append("| category | NSB median [us] | HQP default median [us] |")
    lines.append("|---|---:|---:|")
    for cat, t in cats.items():
        lines.append(
            f"| {cat} | {t:.1f} | {report['hqp_default_chain']['by_category_us'][cat]:.1f} |"
        )
    lines.append("")
    lines.append(
        f"{report['n_states']} states (seed {report['seed']}), "
        f"{report['n_unconstrained']} with no inequality active; "
        f"max |v_NSB - v_HQP| there: {report['max_nsb_hqp_dev_unconstrained']:.1e} m/s. "
        f"Task evaluation (both mergers): median {report['eval_us']:.1f} us. "
        f"HQP default: median {c['over_raw']:.2f} x floor, p95 {c['p95_over_median']:.2f} x its "
        f"median; NSB: {n['over_raw']:.2f} x floor. Solver time: inside the QP solver's calls, "
        "summed over a merge's levels; merge / solver: median over states."
    )
    return "\n".join(lines)


def main(n_states: int, seed: int, json_path: Path | None, out: TextIO | None = None) -> int:
    """Entry point of ``hqp-caging bench``; returns the exit status."""
    out = sys.stdout if out is None else out
    out.write(f"hqp-caging bench: {n_states} formation states, seed {seed}\n")
    out.flush()
    t0 = time.perf_counter()
    report = run_benchmark(n_states, seed, progress=out)
    out.write(format_table(report) + "\n")
    out.write(f"(wall time {time.perf_counter() - t0:.1f} s)\n")
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(report, indent=2, allow_nan=True) + "\n")
        out.write(f"wrote {json_path}\n")
    return 0
