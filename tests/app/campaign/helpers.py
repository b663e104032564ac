"""Picklable helpers that executor tests send to worker processes."""

from __future__ import annotations

import os

CRASH_ITEM = 2


def crash_on_two(item: int) -> int:
    """Return 10 x item, but kill the worker process on item 2."""
    if item == CRASH_ITEM:
        os._exit(3)
    return 10 * item


def crashed(item: int, reason: str) -> int:
    """The result recorded for a crashed item: its negative."""
    assert reason
    return -item
