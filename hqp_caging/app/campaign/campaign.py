"""Run a campaign: the runs not yet in the store, on an executor, with progress and ETA.

:func:`run_campaign` skips the runs whose key is already in the
:class:`~hqp_caging.app.campaign.store.ResultStore` (resume), sends the others to
the :class:`~hqp_caging.app.campaign.executor.Executor`, and records every result
as it arrives, so that a campaign killed half-way resumes where it stopped.
A run that fails, times out or kills its worker is recorded with its status
and reason; the campaign goes on.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import TextIO

from hqp_caging.app.campaign.executor import Executor
from hqp_caging.app.campaign.runner import RunRecord, RunSpec, execute_run, failed_record
from hqp_caging.app.campaign.store import ResultStore

__all__ = ["CampaignStats", "Progress", "run_campaign"]


def _crashed(spec: RunSpec, reason: str) -> RunRecord:
    return failed_record(spec, "crashed", reason)


def _hms(seconds: float) -> str:
    s = round(max(seconds, 0.0))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:d}:{s:02d}"


class Progress:
    """A tqdm line on a terminal: done/total, failures, rate and estimated time left.

    Args:
        total: runs to do in this session.
        stream: terminal stream; nothing is written if it is not a terminal.
        slots: runs in parallel (the estimate counts whole waves at the start).
    """

    def __init__(self, total: int, stream: TextIO | None, slots: int = 1) -> None:
        from tqdm import tqdm

        self.total = total
        self.slots = max(1, slots)
        self.done = 0
        self.failed = 0
        self.t0 = time.perf_counter()
        self._first: float | None = None
        self._bar = tqdm(
            total=total,
            file=stream,
            disable=stream is None or not stream.isatty(),
            mininterval=0.1,
            bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} runs{postfix}",
        )

    def eta_s(self) -> float:
        """Estimated time left [s] (nan before the first result).

        From the second result on, the rate is measured from the first result,
        so the workers' start-up does not inflate the estimate.
        """
        if self.done == 0:
            return float("nan")
        now = time.perf_counter()
        if self.done == 1 or self._first is None or now <= self._first:
            return (now - self.t0) / self.done * (self.total - self.done)
        return (now - self._first) / (self.done - 1) * (self.total - self.done)

    def update(self, ok: bool) -> None:
        """Count one finished run and redraw (at most 10 times a second)."""
        self.done += 1
        self.failed += 0 if ok else 1
        now = time.perf_counter()
        if self._first is None:
            self._first = now
        eta = self.eta_s()
        rate = self.done / max(now - self.t0, 1e-9)
        left = "--:--" if eta != eta else _hms(eta)
        self._bar.set_postfix_str(
            f"{self.failed} failed, {rate:.2f} runs/s, elapsed {_hms(now - self.t0)}, left {left}",
            refresh=False,
        )
        self._bar.update(1)

    def close(self) -> None:
        """End the line."""
        self._bar.close()


@dataclass
class CampaignStats:
    """What a call of :func:`run_campaign` did.

    Attributes:
        planned: runs in the campaign.
        skipped: runs already in the store (resumed).
        executed: runs executed now.
        statuses: count per status of the runs executed now.
        wall_s: wall time of this call [s].
    """

    planned: int
    skipped: int
    executed: int = 0
    statuses: Counter[str] = field(default_factory=Counter)
    wall_s: float = 0.0


def run_campaign(
    specs: Sequence[RunSpec],
    executor: Executor,
    store: ResultStore,
    timeout_s: float | None = 120.0,
    progress: TextIO | None = None,
    limit: int | None = None,
) -> CampaignStats:
    """Execute the runs of ``specs`` that ``store`` does not have yet.

    Args:
        specs: the campaign.
        executor: where runs execute.
        store: where results go (and where finished runs are looked up).
        timeout_s: wall-time budget per run [s] (None: none).
        progress: terminal stream for the progress line (None: none).
        limit: stop after this many runs (a partial campaign; for tests and trials).
    """
    t0 = time.perf_counter()
    done = store.finished()
    todo = [s for s in specs if s.key not in done]
    if limit is not None:
        todo = todo[:limit]
    stats = CampaignStats(planned=len(specs), skipped=sum(1 for s in specs if s.key in done))
    bar = Progress(len(todo), progress, executor.slots)
    fn = partial(execute_run, timeout_s=timeout_s)
    try:
        for rec in executor.map_unordered(fn, todo, _crashed):
            store.append(rec)
            status = str(rec["row"]["status"])
            stats.executed += 1
            stats.statuses[status] += 1
            bar.update(status == "ok")
    finally:
        bar.close()
        store.close()
    stats.wall_s = time.perf_counter() - t0
    return stats
