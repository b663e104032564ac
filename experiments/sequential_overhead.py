"""How a sequential HQP backend's merge time compares with its solver's bare calls.

``hqp-caging bench`` reports, per sequential backend, the median over states of
merge time / solver time, the solver time being the wall time of the solver's
bare calls measured inside the merge. This script checks that measurement:
for each backend it merges the bench states once each (as the bench does,
timing the merge and reading the in-merge solver time), then merges them again
recording every bare call's arguments (copies of the exact arrays the backend
built) and replays each recorded call on its own, best of ``--repeats``. It
prints the medians over states of the merge time, the in-merge solver time,
the replayed solver time, and the ratios merge / in-merge and merge / replay.
A replayed call runs hot (the solver's code and data in cache), so the replay
is a lower bound of the solver's share; the in-merge time is what the merge
pays.

Usage: ``PYTHONPATH=. python experiments/sequential_overhead.py [--states N]
[--seed S] [--backends quadprog,daqp] [--repeats R] [--json FILE]``
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import statistics
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from hqp_caging.app.bench import make_states
from hqp_caging.control.hqp.lexicographic import BareCall, LexicographicSolver
from hqp_caging.control.hqp.merger import HQPMerger
from hqp_caging.control.hqp.solver import LevelQP
from hqp_caging.control.merger import evaluate_tasks


def _copy(arg: Any) -> Any:
    if isinstance(arg, np.ndarray):
        return arg.copy()
    if isinstance(arg, LevelQP):
        return dataclasses.replace(
            arg, P=arg.P.copy(), q=arg.q.copy(), G=arg.G.copy(), h=arg.h.copy()
        )
    return arg


def measure(name: str, n_states: int, seed: int, repeats: int) -> dict[str, float]:
    """Medians over the states (see module doc) for backend ``name``."""
    states = make_states(n_states, seed)
    evals = [evaluate_tasks(s.tasks, s.p) for s in states]
    merger = HQPMerger(backend=name, fallback=[])
    solver = merger._first
    if not isinstance(solver, LexicographicSolver):
        raise SystemExit(f"{name} is not a sequential backend")
    clock = time.perf_counter
    merge_us: list[float] = []
    inside_us: list[float] = []
    for st, evs in zip(states, evals, strict=True):
        t0 = clock()
        res = merger.merge_evaluated(evs, st.limits)
        dt = (clock() - t0) * 1e6
        sol = merger.last_solution
        ok = not res.fallbacks and sol is not None and sol.solver_s > 0.0
        merge_us.append(dt if ok else math.nan)
        inside_us.append(sol.solver_s * 1e6 if ok and sol is not None else math.nan)
    # The same merges again, each bare call's arguments recorded.
    current: list[tuple[Any, tuple[Any, ...], dict[str, Any]]] = []
    bare = solver._bare

    def recording(code: int) -> BareCall:
        call = bare(code)

        def fn(*args: Any, **kwargs: Any) -> Any:
            current.append((call.fn, tuple(_copy(a) for a in args), dict(kwargs)))
            return call.fn(*args, **kwargs)

        return BareCall(fn, call.args, call.kwargs, call.result)

    solver._bare = recording  # type: ignore[method-assign]
    solver._calls = {}
    replay_us: list[float] = []
    for st, evs in zip(states, evals, strict=True):
        current.clear()
        merger.merge_evaluated(evs, st.limits)
        total = 0.0
        for fn, args, kwargs in current:
            best = math.inf
            for _ in range(repeats):
                t0 = clock()
                # a failing level (the merge fell back) is timed all the same
                with contextlib.suppress(Exception):
                    fn(*args, **kwargs)
                best = min(best, clock() - t0)
            total += best
        replay_us.append(total * 1e6)
    keep = [i for i, m in enumerate(merge_us) if not math.isnan(m)]
    med = statistics.median
    return {
        "states": float(len(keep)),
        "merge_median_us": med([merge_us[i] for i in keep]),
        "solver_in_merge_median_us": med([inside_us[i] for i in keep]),
        "solver_replayed_median_us": med([replay_us[i] for i in keep]),
        "merge_over_solver_in_merge": med([merge_us[i] / inside_us[i] for i in keep]),
        "merge_over_solver_replayed": med([merge_us[i] / replay_us[i] for i in keep]),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backends", default="quadprog,daqp")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    report = {
        name: measure(name, args.states, args.seed, args.repeats)
        for name in args.backends.split(",")
    }
    print(
        "| backend | merge [us] | solver in merge [us] | solver replayed [us] "
        "| merge / in merge | merge / replayed |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for name, r in report.items():
        print(
            f"| {name} | {r['merge_median_us']:.1f} | {r['solver_in_merge_median_us']:.1f} | "
            f"{r['solver_replayed_median_us']:.1f} | {r['merge_over_solver_in_merge']:.2f} | "
            f"{r['merge_over_solver_replayed']:.2f} |"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
