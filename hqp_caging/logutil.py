"""Logging of recurring conditions without flooding the log.

A 10 Hz loop that keeps receiving NaN would log ten warnings a second.
:class:`EpisodeLogger` logs a condition at WARNING when it starts, at DEBUG
while it lasts, and at INFO when it clears, with the number of occurrences.
"""

from __future__ import annotations

import logging

__all__ = ["EpisodeLogger"]


class EpisodeLogger:
    """Logs each condition once per episode.

    Args:
        logger: where to log.
        prefix: prepended to every message (e.g. the vessel name).
    """

    def __init__(self, logger: logging.Logger, prefix: str) -> None:
        self.logger = logger
        self.prefix = prefix
        #: Conditions in an active episode and their occurrence counts (empty: all clear).
        self.episodes: dict[str, int] = {}
        #: Total occurrences per condition over the object's life.
        self.counts: dict[str, int] = {}

    def report(self, key: str, message: str, *args: object) -> None:
        """Record one occurrence of condition ``key`` (``message % args`` explains it)."""
        self.counts[key] = self.counts.get(key, 0) + 1
        n = self.episodes.get(key, 0)
        self.episodes[key] = n + 1
        level = logging.WARNING if n == 0 else logging.DEBUG
        if self.logger.isEnabledFor(level):
            self.logger.log(level, "%s: " + message, self.prefix, *args)

    def clear(self, key: str) -> None:
        """End the episode of ``key`` if one is active."""
        if not self.episodes:
            return
        n = self.episodes.pop(key, 0)
        if n:
            self.logger.info("%s: %s cleared after %d occurrence(s)", self.prefix, key, n)

    def active(self, key: str) -> bool:
        """True while an episode of ``key`` is running."""
        return key in self.episodes
