"""Solver benchmark: NSB and every HQP backend on a fixed, seeded set of formation states.

``hqp-caging bench [--states N] [--seed S] [--json FILE]`` prints, for NSB and
for each installed HQP backend, the median and 95th-percentile wall time of
one merge (task evaluation, problem building and every level, for both
vessels at once) in microseconds, the largest deviation from the certified
reference solution (:mod:`hqp_caging.hqp.reference`) in m/s, and the number
of failed merges; and the largest deviation between HQP (default backend)
and NSB on the states where no inequality is active.

The states cover every activation: nominal formations, far targets that
saturate the speed bound, vessels closer than the collision threshold (down
to on top of each other), farther than the distance threshold, crossed
formations, a vessel near a circular obstacle, and no-backward-motion
constraints with the target behind.
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.geometry import unit, wrap_angle
from hqp_caging.hqp.backends import DEFAULT_BACKEND, available_backends, get_spec
from hqp_caging.hqp.merger import HQPMerger
from hqp_caging.hqp.problem import build_problem
from hqp_caging.hqp.reference import solve_reference
from hqp_caging.merger import MergeResult, VelocityLimits, evaluate_tasks
from hqp_caging.nsb import NSBMerger
from hqp_caging.tasks import (
    BarycenterTask,
    CollisionTask,
    CrossTask,
    DistanceTask,
    ObstacleTask,
    OrientationTask,
    Task,
)

__all__ = ["BenchState", "format_table", "make_states", "run_benchmark"]

CATEGORIES = (
    "nominal",
    "saturated",
    "collision",
    "distance",
    "cross",
    "obstacle",
    "backward",
    "coincident",
)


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
    far = category == "saturated"
    reach = float(rng.uniform(20.0, 120.0)) if far else float(rng.uniform(0.0, 15.0))
    bearing = float(rng.uniform(-math.pi, math.pi))
    if category == "backward":
        bearing = phi + math.pi + float(rng.uniform(-1.2, 1.2))
    goal = bary + reach * unit(bearing)
    orient_err = (
        float(rng.uniform(-math.pi, math.pi)) if rng.random() < 0.5 else float(rng.normal(0.0, 0.3))
    )
    axis = phi + float(rng.normal(0.0, 0.2))
    if category == "cross":
        axis = phi + math.pi + float(rng.uniform(-1.0, 1.0))
    tasks: list[Task] = [
        CollisionTask(fallback=unit(phi - math.pi / 2.0)),
        DistanceTask(),
        CrossTask(axis=axis),
    ]
    if category == "obstacle" or rng.random() < 0.1:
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
    """``n`` states, cycling through :data:`CATEGORIES`, drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    return [make_state(rng, CATEGORIES[i % len(CATEGORIES)]) for i in range(n)]


def _timed(fn: Any, *args: Any) -> tuple[MergeResult, float]:
    t0 = time.perf_counter()
    out = fn(*args)
    return out, (time.perf_counter() - t0) * 1e6


def _pct(values: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else math.nan


def run_benchmark(
    n_states: int = 1000,
    seed: int = 0,
    backends: Sequence[str] | None = None,
    progress: TextIO | None = None,
) -> dict[str, Any]:
    """Run the benchmark and return the JSON-ready report.

    Keys: ``nsb`` and ``hqp[backend]`` with ``median_us``, ``p95_us``,
    ``max_dev_vs_reference`` [m/s] and ``failures``;
    ``max_nsb_hqp_dev_unconstrained`` [m/s]; plus ``n_states``, ``seed``,
    ``n_unconstrained``, ``default_backend`` and per-backend descriptions.
    """
    states = make_states(n_states, seed)
    names = list(backends) if backends is not None else available_backends()
    for b in names:
        get_spec(b)
    refs: list[FloatArray] = []
    cone_refs: list[FloatArray] = []
    unconstrained: list[bool] = []
    nsb = NSBMerger()
    nsb_times: list[float] = []
    nsb_v: list[FloatArray] = []
    need_cone = any(get_spec(b).supports_cone for b in names)
    for st in states:
        evs = evaluate_tasks(st.tasks, st.p)
        prob = build_problem(evs, st.limits)
        ref = solve_reference(prob)
        refs.append(ref)
        if need_cone:
            cone_lim = dataclasses.replace(st.limits, speed_model="cone")
            cone_refs.append(solve_reference(build_problem(evs, cone_lim)))
        res = nsb.merge(st.tasks, st.p, st.limits)
        nsb_v.append(res.v)
        set_active = any(e.is_set_based and e.name in res.active for e in evs)
        unconstrained.append(
            not prob.active_inequalities(ref) and not res.saturated and not set_active
        )
    for st in states:
        _, dt = _timed(nsb.merge, st.tasks, st.p, st.limits)
        nsb_times.append(dt)
    free = [i for i, u in enumerate(unconstrained) if u]
    report: dict[str, Any] = {
        "n_states": n_states,
        "seed": seed,
        "n_unconstrained": len(free),
        "default_backend": DEFAULT_BACKEND,
        "nsb": {
            "median_us": statistics.median(nsb_times),
            "p95_us": _pct(nsb_times, 95),
            "max_dev_vs_reference": max(
                (float(np.max(np.abs(nsb_v[i] - refs[i]))) for i in free), default=0.0
            ),
            "failures": 0,
        },
        "hqp": {},
        "descriptions": {},
    }
    hqp_default_v: list[FloatArray] | None = None
    for name in names:
        spec = get_spec(name)
        merger = HQPMerger(backend=name, fallback=[])
        times: list[float] = []
        devs: list[float] = []
        fails = 0
        vs: list[FloatArray] = []
        for st in states[:5]:
            merger.merge(st.tasks, st.p, st.limits)  # warm-up (caches, imports)
        for i, st in enumerate(states):
            lim = (
                dataclasses.replace(st.limits, speed_model="cone")
                if spec.supports_cone
                else (st.limits)
            )
            res, dt = _timed(merger.merge, st.tasks, st.p, lim)
            times.append(dt)
            vs.append(res.v)
            if res.fallbacks:
                fails += 1
                continue
            ref = cone_refs[i] if spec.supports_cone else refs[i]
            devs.append(float(np.max(np.abs(res.v - ref))))
        if name == DEFAULT_BACKEND:
            hqp_default_v = vs
        report["hqp"][name] = {
            "median_us": statistics.median(times),
            "p95_us": _pct(times, 95),
            "max_dev_vs_reference": max(devs, default=math.nan),
            "failures": fails,
        }
        report["descriptions"][name] = spec.description + (
            "" if spec.accurate else " [excluded from the default chain]"
        )
        if progress is not None:
            progress.write(f"  {name:14s} done\n")
            progress.flush()
    base = hqp_default_v if hqp_default_v is not None else refs
    report["max_nsb_hqp_dev_unconstrained"] = max(
        (float(np.max(np.abs(nsb_v[i] - base[i]))) for i in free), default=0.0
    )
    return report


def format_table(report: dict[str, Any]) -> str:
    """Render the report as a Markdown table."""
    lines = [
        "| merger / backend | median [us] | p95 [us] | max dev vs reference [m/s] | failures |",
        "|---|---:|---:|---:|---:|",
    ]
    n = report["nsb"]
    lines.append(
        f"| NSB (analytic) | {n['median_us']:.1f} | {n['p95_us']:.1f} | "
        f"{n['max_dev_vs_reference']:.1e} (unconstrained states) | {n['failures']} |"
    )
    for name, row in report["hqp"].items():
        mark = " (default)" if name == report["default_backend"] else ""
        lines.append(
            f"| HQP {name}{mark} | {row['median_us']:.1f} | {row['p95_us']:.1f} | "
            f"{row['max_dev_vs_reference']:.1e} | {row['failures']} |"
        )
    lines.append("")
    lines.append(
        f"{report['n_states']} states (seed {report['seed']}), "
        f"{report['n_unconstrained']} with no inequality active; "
        f"max |v_NSB - v_HQP| there: {report['max_nsb_hqp_dev_unconstrained']:.1e} m/s."
    )
    return "\n".join(lines)


def main(n_states: int, seed: int, json_path: Path | None, out: TextIO = sys.stdout) -> int:
    """Entry point of ``hqp-caging bench``; returns the exit status."""
    out.write(f"hqp-caging bench: {n_states} formation states, seed {seed}\n")
    t0 = time.perf_counter()
    report = run_benchmark(n_states, seed, progress=out)
    out.write(format_table(report) + "\n")
    out.write(f"(wall time {time.perf_counter() - t0:.1f} s)\n")
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(report, indent=2, allow_nan=True) + "\n")
        out.write(f"wrote {json_path}\n")
    return 0
