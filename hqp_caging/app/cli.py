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
from typing import Any

from hqp_caging.errors import HqpCagingError

__all__ = ["main"]


def _cmd_bench(args: argparse.Namespace) -> int:
    from hqp_caging.app.bench import main as bench_main

    return bench_main(args.states, args.seed, args.json)


def _cmd_run(args: argparse.Namespace) -> int:
    from hqp_caging.app.report import FigureWorker

    figures = FigureWorker()  # imports matplotlib in a child while the mission runs
    try:
        return _run(args, figures)
    finally:
        figures.close()


def _run(args: argparse.Namespace, figures: Any) -> int:
    from hqp_caging.app.report import write_outputs
    from hqp_caging.app.runner import run_mission
    from hqp_caging.app.scenario import default_scenario, load_scenario
    from hqp_caging.control.hqp.backends import get_spec

    scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
    if args.solver is not None:
        get_spec(args.solver, field="--solver")  # unknown solver: exit 2 naming it
    controller = args.controller or scenario.controller.kind
    solver = args.solver or scenario.controller.solver
    out = args.out or Path("runs") / f"{scenario.name}-{controller}"
    label = controller + (f"/{solver}" if controller == "hqp" else "")
    print(f"hqp-caging run: {scenario.name}, {label}, seed {args.seed}")
    result = run_mission(scenario, controller=controller, solver=solver, seed=args.seed)
    files = write_outputs(result, out, figures)
    s = result.summary
    print(
        f"success={s['success']} captured={s['captured']} delivered={s['delivered']} "
        f"crossed={s['crossed']} duration={s['duration_s']:.0f} s "
        f"goal distance={s['final_goal_distance_m']:.2f} m ({s['stop_reason']})"
    )
    print(
        f"distance {s['min_distance_m']:.1f}-{s['max_distance_m']:.1f} m, max commanded speed "
        f"{s['max_speed_mps']:.2f} m/s, max backward speed {s['max_backward_speed_mps']:.2f} m/s, "
        f"supervisor + merger tick median {s['tick_us']:.0f} us, "
        f"mission loop {s['wall_s']:.2f} s ({s['realtime_factor']:.0f}x real time)"
    )
    print(f"wrote {len(files)} files to {out}/")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from hqp_caging.errors import ConfigError

    try:
        from hqp_caging.app.campaign.compare import CompareOptions, compare, parse_list
    except ImportError as exc:
        raise ConfigError(
            "compare", exc.name, "needs the campaign extra: pip install 'hqp-caging[campaign]'"
        ) from None
    opts = CompareOptions(
        scenarios=args.scenarios,
        controllers=parse_list(args.controllers),
        solvers=parse_list(args.solvers),
        seeds=args.seeds,
        out=args.out,
        generator=args.generator,
        count=args.count,
        generator_seed=args.generator_seed,
        duration_s=args.duration,
        rope=args.rope,
        guidance=args.guidance,
        scheduler=args.scheduler,
        scheduler_timeout_s=args.scheduler_timeout,
        workers=args.workers,
        timeout_s=args.timeout,
        resume=args.resume,
        fresh=args.fresh,
        max_runs=args.max_runs,
        metrics=parse_list(args.metrics) if args.metrics is not None else CompareOptions.metrics,
        figures=not args.no_figures,
    )
    compare(opts, progress=sys.stderr, log=sys.stdout)
    return 0


def _cmd_boat(args: argparse.Namespace) -> int:
    from boats.commands import boat_main

    return boat_main(args)


def _cmd_rehearse(args: argparse.Namespace) -> int:
    from boats.commands import rehearse_main

    return rehearse_main(args)


def build_parser(boats: bool = True) -> argparse.ArgumentParser:
    """The argument parser of ``hqp-caging``.

    Args:
        boats: add the ``boat`` and ``rehearse`` options (imports the boats package).
    """
    parser = argparse.ArgumentParser(
        prog="hqp-caging",
        description="Two-boat caging with NSB and lexicographic-QP task priority control.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one caging mission in the simulator")
    run.add_argument("scenario", nargs="?", type=Path, help="scenario TOML (default: Echo Park)")
    run.add_argument("--controller", choices=("nsb", "hqp"), default=None)
    run.add_argument("--solver", default=None, help="HQP backend (default: the scenario's)")
    run.add_argument("--out", type=Path, default=None, help="output directory")
    run.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    run.set_defaults(func=_cmd_run)
    bench = sub.add_parser("bench", help="benchmark NSB and every HQP backend")
    bench.add_argument("--states", type=int, default=1000, help="formation states (default 1000)")
    bench.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    bench.add_argument("--json", type=Path, default=None, help="write the report to FILE")
    bench.set_defaults(func=_cmd_bench)
    cmp = sub.add_parser("compare", help="campaign: scenarios x controllers x solvers x seeds")
    cmp.add_argument("scenarios", nargs="*", type=Path, help="scenario TOML files or directories")
    cmp.add_argument("--controllers", default="nsb,hqp", help="comma-separated (default nsb,hqp)")
    cmp.add_argument("--solvers", default="daqp-hier", help="HQP backends, comma-separated")
    cmp.add_argument("--seeds", type=int, default=1, help="seeds 0..N-1 per scenario (default 1)")
    cmp.add_argument("--out", type=Path, default=Path("out/compare"), help="output directory")
    cmp.add_argument("--generator", default=None, help="scenario generator (paper, sweep, ...)")
    cmp.add_argument("--count", type=int, default=None, help="scenarios to generate")
    cmp.add_argument("--generator-seed", type=int, default=0, help="seed of the generated set")
    cmp.add_argument("--duration", type=float, default=None, help="mission duration override [s]")
    cmp.add_argument(
        "--no-rope",
        dest="rope",
        action="store_const",
        const=False,
        default=None,
        help="run every scenario without rope and object (the paper's rehearsal)",
    )
    cmp.add_argument(
        "--guidance",
        choices=("point", "planned"),
        default=None,
        help="guidance mode for every scenario (default: the scenario's)",
    )
    cmp.add_argument("--scheduler", default=None, help="Dask scheduler tcp://host:port")
    cmp.add_argument("--scheduler-timeout", type=float, default=10.0, help="connect timeout [s]")
    cmp.add_argument("--workers", type=int, default=None, help="local processes (default: cores)")
    cmp.add_argument("--timeout", type=float, default=120.0, help="wall budget per run [s]")
    cmp.add_argument("--resume", action="store_true", help="require and resume earlier results")
    cmp.add_argument("--fresh", action="store_true", help="discard earlier results in --out")
    cmp.add_argument("--max-runs", type=int, default=None, help="stop after N runs (resume later)")
    cmp.add_argument("--metrics", default=None, help="metrics for the box plots, comma-separated")
    cmp.add_argument("--no-figures", action="store_true", help="write the report without figures")
    cmp.set_defaults(func=_cmd_compare)
    boat = sub.add_parser("boat", help="run one boat's on-board node (sim or MAVLink vehicle)")
    boat.set_defaults(func=_cmd_boat)
    rehearse = sub.add_parser("rehearse", help="vehicle simulator + two boat nodes over UDP")
    rehearse.set_defaults(func=_cmd_rehearse)
    if boats:  # the boats package is imported only for its own commands
        from boats.commands import add_boat_arguments, add_rehearse_arguments

        add_boat_arguments(boat)
        add_rehearse_arguments(rehearse)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hqp-caging``; returns the exit status."""
    words = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(boats=not words or words[0] not in ("run", "bench", "compare"))
    args = parser.parse_args(words)
    logging.basicConfig(level=logging.ERROR, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except HqpCagingError as exc:
        print(f"hqp-caging: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
