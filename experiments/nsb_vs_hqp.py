"""NSB vs HQP on the seeded sweep: results table, report and figures.

Runs ``hqp-caging compare --generator sweep --count 100`` (2 controllers x
100 scenarios = 200 runs by default) and writes ``out/nsb_vs_hqp/``:
``results.parquet``, ``results.csv``, ``report.md`` and ``figures/``. A
second run with the same arguments resumes (nothing to do) and gives the same
table identity; ``--fresh`` recomputes it.

Usage: ``PYTHONPATH=. python experiments/nsb_vs_hqp.py [--count N] [--seeds N]
[--solvers daqp-hier,quadprog] [--scheduler tcp://host:8786] [--fresh]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hqp_caging.app.campaign.compare import CompareOptions, compare, parse_list


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=100, help="scenarios (default 100)")
    ap.add_argument("--seeds", type=int, default=1, help="seeds per scenario (default 1)")
    ap.add_argument("--generator-seed", type=int, default=0)
    ap.add_argument("--solvers", default="daqp-hier")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler tcp://host:port")
    ap.add_argument("--out", type=Path, default=Path("out/nsb_vs_hqp"))
    ap.add_argument("--fresh", action="store_true", help="discard earlier results")
    args = ap.parse_args(argv)
    outcome = compare(
        CompareOptions(
            generator="sweep",
            count=args.count,
            generator_seed=args.generator_seed,
            seeds=args.seeds,
            solvers=parse_list(args.solvers),
            scheduler=args.scheduler,
            out=args.out,
            fresh=args.fresh,
            title="NSB vs HQP on the seeded sweep",
        ),
        progress=sys.stderr,
        log=sys.stdout,
    )
    return 0 if outcome.report is not None else 1


if __name__ == "__main__":  # required: the process pool re-imports this script
    raise SystemExit(main())
