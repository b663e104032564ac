"""``hqp-caging compare``: validate the request, plan the cross product, run it, report.

:func:`compare` is what the command line calls and what the ``experiments/``
scripts call: scenario files (or directories of them) and/or a generated set
x controllers x HQP solvers x seeds, executed on a local pool or a Dask
cluster, results in ``DIR/results.parquet`` and ``DIR/results.csv``, the
report in ``DIR/report.md`` and figures in ``DIR/figures/``. Bad input (an
unknown controller, solver, generator or metric, an empty scenario set, an
unreachable scheduler) raises :class:`~hqp_caging.errors.ConfigError` before
any run starts.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import pandas as pd

from hqp_caging.app.campaign.campaign import CampaignStats, run_campaign
from hqp_caging.app.campaign.executor import DaskExecutor, Executor, make_executor
from hqp_caging.app.campaign.generators import generate, with_overrides
from hqp_caging.app.campaign.report import (
    FIGURES,
    check_metrics,
    summary_table,
    write_report,
)
from hqp_caging.app.campaign.runner import plan_runs
from hqp_caging.app.campaign.store import ResultStore, identity_digest
from hqp_caging.app.compare_options import CONTROLLERS, CompareOptions
from hqp_caging.app.scenario import Scenario, load_scenario
from hqp_caging.control.hqp.backends import get_spec
from hqp_caging.errors import ConfigError

__all__ = ["CONTROLLERS", "CompareOptions", "CompareOutcome", "compare", "parse_list"]


def parse_list(text: str | Sequence[str]) -> list[str]:
    """``"a,b"`` or ``["a", "b,c"]`` -> ``["a", "b", "c"]`` (blanks dropped, order kept)."""
    parts = [text] if isinstance(text, str) else list(text)
    return [x.strip() for p in parts for x in p.split(",") if x.strip()]


@dataclass
class CompareOutcome:
    """What :func:`compare` produced.

    Attributes:
        table: the results table of the campaign (one row per run).
        summary: one row per controller/solver
            (:func:`~hqp_caging.app.campaign.report.summary_table`).
        stats: what this session ran.
        digest: the table's identity digest.
        report: path of ``report.md`` (None if the campaign is not complete).
        files: every file written.
    """

    table: pd.DataFrame
    summary: pd.DataFrame
    stats: CampaignStats
    digest: str
    report: Path | None
    files: list[Path] = field(default_factory=list)


def _controllers(names: Sequence[str]) -> list[str]:
    out = parse_list(names)
    if not out:
        raise ConfigError("--controllers", "", "needs at least one of nsb, hqp")
    for c in out:
        if c not in CONTROLLERS:
            raise ConfigError("--controllers", c, "unknown controller; available: nsb, hqp")
    return list(dict.fromkeys(out))


def _solvers(names: Sequence[str], controllers: Sequence[str]) -> list[str]:
    out = parse_list(names)
    if not out and "hqp" in controllers:
        raise ConfigError("--solvers", "", "needs at least one HQP solver")
    for s in out:
        get_spec(s, field="--solvers")  # unknown or not installed: one line naming it
    return list(dict.fromkeys(out))


def _scenarios(opts: CompareOptions) -> list[tuple[Scenario, str]]:
    overrides: dict[str, Any] = {}
    if opts.duration_s is not None:
        overrides["mission"] = {"duration_s": opts.duration_s}
    if opts.rope is not None:
        overrides["rope"] = {"enabled": opts.rope}
    if opts.guidance is not None:
        overrides["guidance"] = {"mode": opts.guidance}
    out: list[tuple[Scenario, str]] = []
    for entry in opts.scenarios:
        p = Path(entry)
        files = sorted(p.glob("*.toml")) if p.is_dir() else [p]
        for f in files:
            scn = load_scenario(f)
            out.append((with_overrides(scn, overrides) if overrides else scn, str(f)))
    if opts.generator is not None:
        for scn in generate(opts.generator, opts.count, opts.generator_seed, overrides or None):
            out.append((scn, opts.generator))
    elif not opts.scenarios:
        out += [(s, "paper") for s in generate("paper", None, 0, overrides or None)]
    if not out:
        given = ", ".join(str(x) for x in opts.scenarios)
        raise ConfigError("SCENARIOS", given, "empty scenario set (no .toml file found)")
    return out


def compare(
    opts: CompareOptions,
    progress: TextIO | None = None,
    log: TextIO | None = None,
    executor: Executor | None = None,
) -> CompareOutcome:
    """Run the campaign ``opts`` describes (resuming it if ``opts.out`` has results).

    Args:
        opts: the request.
        progress: terminal stream for the progress line (None: none).
        log: stream for the summary lines (None: silent).
        executor: run here instead of the executor ``opts`` names (tests).

    Raises:
        ConfigError: bad input, named by its option, before any run starts.
    """

    def say(text: str) -> None:
        if log is not None:
            print(text, file=log, flush=True)

    controllers = _controllers(opts.controllers)
    solvers = _solvers(opts.solvers, controllers)
    if not (isinstance(opts.seeds, int) and opts.seeds >= 1):
        raise ConfigError("--seeds", opts.seeds, "must be an integer >= 1")
    if not opts.timeout_s > 0:
        raise ConfigError("--timeout", opts.timeout_s, "must be > 0 [s]")
    metrics = check_metrics(list(opts.metrics))
    specs = plan_runs(_scenarios(opts), controllers, solvers, list(range(opts.seeds)))
    store = ResultStore(opts.out, fresh=opts.fresh)
    if opts.resume and not store.has_results():
        raise ConfigError("--resume", str(opts.out), "no earlier results in this directory")
    own = executor is None
    ex = (
        executor
        if executor is not None
        else make_executor(opts.scheduler, opts.workers, opts.scheduler_timeout_s)
    )
    where = (
        f"Dask cluster {opts.scheduler}"
        if isinstance(ex, DaskExecutor)
        else f"{ex.slots} local workers"
    )
    done = store.finished()
    already = sum(1 for s in specs if s.key in done)
    say(
        f"hqp-caging compare: {len(specs)} runs ({len({s.scenario_hash for s in specs})} scenarios"
        f" x {', '.join(dict.fromkeys(s.label for s in specs))} x {opts.seeds} seed(s)) on {where}"
        + (f"; resuming, {already} already done" if already else "")
    )
    try:
        stats = run_campaign(specs, ex, store, opts.timeout_s, progress, opts.max_runs)
    finally:
        if own:
            ex.close()
    keys = [s.key for s in specs]
    finished = store.finished()
    complete = all(k in finished for k in keys)
    present = [k for k in keys if k in finished]
    table = store.write_tables(present)
    files = [opts.out / "results.parquet", opts.out / "results.csv", opts.out / "paths.parquet"]
    digest = identity_digest(table)
    report: Path | None = None
    summary = summary_table(table) if len(table) else pd.DataFrame()
    status = ", ".join(f"{k} {v}" for k, v in sorted(stats.statuses.items())) or "none"
    say(
        f"ran {stats.executed} runs in {stats.wall_s:.1f} s ({status}); "
        f"{stats.skipped} skipped as already done"
    )
    if complete:
        notes = [
            f"command: `hqp-caging compare` ({where}), machine: {platform.machine()}, "
            f"{os.cpu_count()} cores, Python {platform.python_version()}",
            f"this session: {stats.executed} runs in {stats.wall_s:.1f} s wall "
            f"({stats.skipped} resumed from earlier sessions)",
            f"written {time.strftime('%Y-%m-%d %H:%M')}",
        ]
        report = write_report(
            table, store.paths(present), opts.out, metrics, opts.title, notes, opts.figures
        )
        files += [report] + ([opts.out / "figures" / f for f in FIGURES] if opts.figures else [])
        for r in summary.itertuples():
            say(
                f"  {r.label:<16s} success {r.success}/{r.runs} ({100 * r.success_rate:.1f} %), "
                f"failed runs {r.failed_runs}, speed-limit violations {r.speed_violations}, "
                f"backward ticks {r.backward_ticks}, merge median {r.merge_us_median:.0f} us"
            )
        say(f"table identity {digest}; wrote {report} and {len(files) - 1} more files")
    else:
        say(f"campaign incomplete ({len(present)}/{len(keys)} runs): rerun to resume")
    return CompareOutcome(table, summary, stats, digest, report, files)
