"""One run of a campaign: its specification, its key and its (never raising) execution.

A :class:`RunSpec` is one point of the cross product scenario x controller x
solver x seed. :func:`execute_run` runs it in the current process and always
returns a record (a plain dictionary, cheap to pickle): a run that raises is
recorded with ``status = "error"`` and the exception, a run that overruns its
wall-time budget with ``status = "timeout"``. The executors add ``"crashed"``
when a worker process dies.

The timeout is cooperative: :func:`hqp_caging.app.runner.run_mission` checks
its ``deadline_s`` once per simulated second and raises
:class:`~hqp_caging.errors.DeadlineError` once the budget is spent. A run stuck
inside one simulated second is not interrupted.

Merge time per call comes from the ticks' ``merge_us`` column: the merger's
``merge`` call alone, as timed by the agent.
"""

from __future__ import annotations

import hashlib
import math
import os
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from hqp_caging.app import runner as mission
from hqp_caging.app.campaign.generators import describe, scenario_hash
from hqp_caging.app.campaign.metrics import path_samples, run_metrics
from hqp_caging.app.scenario import Scenario
from hqp_caging.errors import DeadlineError

__all__ = [
    "NO_SOLVER",
    "RunRecord",
    "RunSpec",
    "execute_run",
    "failed_record",
    "plan_runs",
    "run_key",
]

#: Solver column of runs that do not use a QP solver (NSB).
NO_SOLVER = "-"

RunRecord = dict[str, Any]
"""``{"row": {column: value}, "path": {"t": [...], "x_port": [...], ...} | None}``."""


def run_key(scenario_digest: str, controller: str, solver: str, seed: int) -> str:
    """The identity of a run: scenario hash + controller + solver + seed (16 hex digits)."""
    text = f"{scenario_digest}|{controller}|{solver}|{seed}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign.

    Attributes:
        scenario: the validated scenario.
        controller: ``"nsb"`` or ``"hqp"``.
        solver: HQP backend name, :data:`NO_SOLVER` for NSB.
        seed: seed of noise, environment and link.
        source: where the scenario came from (generator name or file path).
        scenario_hash: digest of every scenario field.
    """

    scenario: Scenario
    controller: str
    solver: str
    seed: int
    source: str
    scenario_hash: str

    @property
    def key(self) -> str:
        """The run's identity (see :func:`run_key`)."""
        return run_key(self.scenario_hash, self.controller, self.solver, self.seed)

    @property
    def label(self) -> str:
        """``nsb`` or ``hqp/<solver>``."""
        return self.controller if self.solver == NO_SOLVER else f"{self.controller}/{self.solver}"

    def head(self) -> dict[str, Any]:
        """The identifying columns of the run's row and the scenario's swept quantities."""
        return {
            "run_key": self.key,
            "scenario": self.scenario.name,
            "scenario_hash": self.scenario_hash,
            "source": self.source,
            "controller": self.controller,
            "solver": self.solver,
            "label": self.label,
            "seed": self.seed,
            **describe(self.scenario),
        }


def plan_runs(
    scenarios: Sequence[tuple[Scenario, str]],
    controllers: Sequence[str],
    solvers: Sequence[str],
    seeds: Sequence[int],
) -> list[RunSpec]:
    """The cross product scenario x controller x solver (HQP only) x seed, in that order.

    Args:
        scenarios: ``(scenario, source)`` pairs.
        controllers: ``"nsb"`` and/or ``"hqp"``.
        solvers: HQP backends (NSB runs once per scenario and seed).
        seeds: run seeds.
    """
    specs: list[RunSpec] = []
    seen: set[str] = set()
    for scn, source in scenarios:
        digest = scenario_hash(scn)
        for ctrl in controllers:
            for solver in solvers if ctrl == "hqp" else (NO_SOLVER,):
                for seed in seeds:
                    spec = RunSpec(scn, ctrl, solver, seed, source, digest)
                    if spec.key not in seen:  # the same scenario given twice runs once
                        seen.add(spec.key)
                        specs.append(spec)
    return specs


# ------------------------------------------------------------------ execution
def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def failed_record(spec: RunSpec, status: str, reason: str, wall_s: float = math.nan) -> RunRecord:
    """The record of a run that produced no result (``error``, ``timeout``, ``crashed``)."""
    reason = " ".join(reason.split())[:300]  # one line
    row = {**spec.head(), "status": status, "reason": reason, "wall_s": wall_s}
    row["worker"] = _worker_name() if status != "crashed" else ""
    return {"row": row, "path": None}


def execute_run(spec: RunSpec, timeout_s: float | None = None) -> RunRecord:
    """Run ``spec`` here and return its record; never raises for a failing run.

    Args:
        spec: the run.
        timeout_s: wall-time budget [s] (None: no limit).
    """
    t0 = time.perf_counter()
    try:
        result = mission.run_mission(
            spec.scenario,
            controller=spec.controller,
            solver=spec.solver if spec.solver != NO_SOLVER else None,
            seed=spec.seed,
            progress=None,
            deadline_s=timeout_s,
        )
        times = [r.merge_us for r in result.ticks if math.isfinite(r.merge_us)]
        metrics = run_metrics(result, times)
        path = path_samples(result)
    except DeadlineError as exc:
        return failed_record(spec, "timeout", str(exc), time.perf_counter() - t0)
    except Exception as exc:  # a crashing run is data: record it, carry on
        return failed_record(
            spec, "error", f"{type(exc).__name__}: {exc}", time.perf_counter() - t0
        )
    row = {**spec.head(), "status": "ok", "reason": "", **metrics}
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = _worker_name()
    return {"row": row, "path": path}
