"""The issue-4 robustness campaign: success of NSB and HQP on the robustness set.

Targets in every direction, start distances 9-19 m, currents up to 0.2 m/s
from any direction, 30 % message loss with 0.5 s latency (generator
``robustness``). Writes ``out/campaign_robustness/`` (table, report, figures)
and prints the success table for both controllers.

Usage: ``PYTHONPATH=. python experiments/campaign_robustness.py [--count N]
[--seeds N] [--scheduler tcp://host:8786] [--fresh] [--no-rope]
[--guidance point|planned]``. The scenarios have the rope and the object
unless ``--no-rope``; ``--guidance`` sets every scenario's guidance mode (the
scenarios' own otherwise).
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
    ap.add_argument("--out", type=Path, default=Path("out/campaign_robustness"))
    ap.add_argument("--fresh", action="store_true", help="discard earlier results")
    ap.add_argument(
        "--no-rope", action="store_true", help="without rope and object (the paper's rehearsal)"
    )
    ap.add_argument(
        "--guidance",
        choices=("point", "planned"),
        default=None,
        help="guidance mode of every scenario (default: the scenarios' own)",
    )
    args = ap.parse_args(argv)
    outcome = compare(
        CompareOptions(
            generator="robustness",
            count=args.count,
            generator_seed=args.generator_seed,
            seeds=args.seeds,
            solvers=parse_list(args.solvers),
            scheduler=args.scheduler,
            out=args.out,
            fresh=args.fresh,
            rope=False if args.no_rope else None,
            guidance=args.guidance,
            title="Robustness campaign (issue 4 set)"
            + (", without rope and object" if args.no_rope else ", rope and object"),
        ),
        progress=sys.stderr,
        log=None,
    )
    st = outcome.summary
    print(
        f"robustness set: {outcome.table['scenario_hash'].nunique()} scenarios, "
        f"{args.seeds} seed(s), 30 % loss, 0.5 s latency, current <= 0.2 m/s, "
        + ("without rope and object" if args.no_rope else "rope and object")
    )
    print()
    print(
        "| controller | success | 95 % CI | crossed | speed-limit violations "
        "| backward ticks | failed runs |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in st.itertuples():
        print(
            f"| {r.label} | {r.success}/{r.runs} ({100 * r.success_rate:.1f} %) | "
            f"{100 * r.success_lo:.1f}-{100 * r.success_hi:.1f} % | {r.crossed_runs} | "
            f"{r.speed_violations} | {r.backward_ticks} | {r.failed_runs} |"
        )
    print()
    print(f"table identity {outcome.digest}; report {outcome.report}")
    return 0 if outcome.report is not None else 1


if __name__ == "__main__":  # required: the process pool re-imports this script
    raise SystemExit(main())
