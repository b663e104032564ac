"""Command-line option types: every value checked by the parser, before any work starts.

An invalid option value (``--seed -1``, ``--states 0``, ``--timeout nan``) or
any other usage error of the parser raises :class:`UsageError`, which the
command line prints as one line, ``hqp-caging: error: --seed: ...``, exiting
with status 2, like every other invalid input (:class:`OneLineParser`).
Imports nothing heavy, so a bad command line costs only the interpreter's
start.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import NoReturn

from hqp_caging.errors import ConfigError

__all__ = [
    "MAX_SEED",
    "OneLineParser",
    "UsageError",
    "count",
    "nonnegative_float",
    "positive_float",
    "seed",
]

#: Largest seed [-]: seeds are unsigned 64-bit integers (numpy's SeedSequence
#: takes any, but the rehearsal passes them to its processes as text, and a
#: summary stores them in JSON).
MAX_SEED = 2**64 - 1


class UsageError(ConfigError):
    """A command line the parser refuses: an invalid option value, a missing argument.

    Attributes:
        field: the option (``"--seed"``), or ``"usage"`` when none is named.
        value: None (the reason quotes what was given).
        reason: what is wrong.
    """

    def __init__(self, option: str, reason: str) -> None:
        self.field = option
        self.value = None
        self.reason = reason
        Exception.__init__(self, f"{option}: {reason}")


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors raise :class:`UsageError` (printed as one line)."""

    def error(self, message: str) -> NoReturn:
        """Raise :class:`UsageError` naming the option of argparse's ``message``."""
        text = " ".join(message.split())
        option, sep, reason = text.removeprefix("argument ").partition(": ")
        if text.startswith("argument ") and sep:
            raise UsageError(option, reason)
        raise UsageError(self.prog.removeprefix("hqp-caging").strip() or "usage", text)


def _integer(text: str) -> int:
    try:
        return int(text.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer (got {text!r})") from None


def seed(text: str) -> int:
    """A random seed: an integer in [0, :data:`MAX_SEED`]."""
    value = _integer(text)
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2**64 - 1] (got {text!r})")
    return value


def count(low: int, high: int) -> Callable[[str], int]:
    """An integer option in [low, high] (``high`` bounds the work it asks for)."""

    def parse(text: str) -> int:
        value = _integer(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"must be an integer in [{low}, {high}] (got {text!r})"
            )
        return value

    parse.__name__ = f"integer in [{low}, {high}]"
    return parse


def _real(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number (got {text!r})") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number (got {text!r})")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _real(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0 (got {text!r})")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    value = _real(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0 (got {text!r})")
    return value
