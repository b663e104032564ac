"""Counting rejected input by reason, reported at WARNING at most once per period.

A flood of bad datagrams must neither fill the log nor pass unseen:
:class:`RejectLog` counts every rejection by reason (totals for the node's
records) and, when rejections have happened, logs one WARNING line with the
counts since the last line, at most once per ``period_s`` of wall time.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable

__all__ = ["RejectLog"]


class RejectLog:
    """Rejections by reason, with a rate-limited WARNING (see the module docstring).

    Args:
        what: what is rejected, for the log line (e.g. ``"peer link"``).
        logger: where to log.
        period_s: shortest interval between two WARNING lines [s, wall].
        clock: wall clock [s] (for tests).
    """

    def __init__(
        self,
        what: str,
        logger: logging.Logger,
        period_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.what = what
        self.logger = logger
        self.period_s = period_s
        self.clock = clock
        self.totals: Counter[str] = Counter()
        self._recent: Counter[str] = Counter()
        self._last = -float("inf")
        self._since = clock()
        self.reports = 0

    def count(self, reason: str, n: int = 1) -> None:
        """Count ``n`` rejections for ``reason`` (the WARNING comes with :meth:`report`)."""
        self.totals[reason] += n
        self._recent[reason] += n

    def report(self) -> None:
        """Log the counts since the last line, if any and if ``period_s`` has passed."""
        if not self._recent:
            return
        now = self.clock()
        if now - self._last < self.period_s:
            return
        counts = ", ".join(f"{k}={v}" for k, v in sorted(self._recent.items()))
        total = sum(self._recent.values())
        span = now - self._since
        self.logger.warning("%s: %d rejected in %.1f s (%s)", self.what, total, span, counts)
        self._recent.clear()
        self._last = now
        self._since = now
        self.reports += 1

    @property
    def total(self) -> int:
        """All rejections counted."""
        return sum(self.totals.values())
