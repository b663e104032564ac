"""Command-line interface: ``hqp-caging bench | ...``.

Errors in the user's input (unknown backend, invalid scenario field) print one
line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from hqp_caging.errors import HqpCagingError

__all__ = ["main"]


def _cmd_bench(args: argparse.Namespace) -> int:
    from hqp_caging.bench import main as bench_main

    return bench_main(args.states, args.seed, args.json)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hqp-caging``."""
    parser = argparse.ArgumentParser(
        prog="hqp-caging",
        description="Two-boat caging with NSB and lexicographic-QP task priority control.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    bench = sub.add_parser("bench", help="benchmark NSB and every HQP backend")
    bench.add_argument("--states", type=int, default=1000, help="formation states (default 1000)")
    bench.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    bench.add_argument("--json", type=Path, default=None, help="write the report to FILE")
    bench.set_defaults(func=_cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hqp-caging``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except HqpCagingError as exc:
        print(f"hqp-caging: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
