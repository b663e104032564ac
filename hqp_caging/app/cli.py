"""Command-line interface: ``hqp-caging run | bench | compare | boat | rehearse``.

Every input is checked before any work starts: option values by the parser
(:mod:`hqp_caging.app.options`), the scenario by its schema
(:mod:`hqp_caging.app.scenario`), output paths by creating and removing a
probe (:mod:`hqp_caging.app.outdir`). An invalid input prints one line on
stderr naming the option or the scenario field and exits with status 2,
creating nothing. An unusual but valid scenario value prints one
``warning:`` line and runs.

``run`` writes its results into a staging directory beside ``--out`` and
renames it into place at the end; a run that fails is marked
``"complete": false`` in its ``summary.json``; a killed one leaves only the
hidden staging directory, marked the same way (:class:`~hqp_caging.app.outdir.StagedOutput`).

Exit status: 0 the command ran; 2 invalid input; 3 the simulation diverged
(a vessel state became non-finite; ``stop_reason`` says where); 1 any other
failure (one line); 130 interrupted.
"""

from __future__ import annotations

import argparse
import gc
import logging
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from hqp_caging.app.compare_options import CompareOptions
from hqp_caging.app.options import OneLineParser, count, positive_float, seed
from hqp_caging.errors import ConfigError, HqpCagingError

if TYPE_CHECKING:
    from hqp_caging.app.scenario import Scenario

__all__ = [
    "EXIT_DIVERGED",
    "build_parser",
    "check_solver",
    "default_out",
    "main",
    "print_warnings",
    "resolve_scenario",
]

#: Exit status of a run whose simulation diverged.
EXIT_DIVERGED = 3
#: Largest ``bench --states`` (bounds the benchmark's work).
MAX_BENCH_STATES = 1_000_000
#: Largest counts of ``compare`` (seeds, scenarios, runs, workers): bound the work.
MAX_COMPARE_COUNT = 100_000
#: Default output root of ``run``.
RUNS_ROOT = Path("runs")


def print_warnings(scenario: Scenario) -> None:
    """Print the scenario's warnings on stderr, one line each."""
    from hqp_caging.app.scenario import scenario_warnings

    for w in scenario_warnings(scenario):
        print(f"hqp-caging: warning: {w}", file=sys.stderr)


def resolve_scenario(path: Path | None, warn: bool = True) -> Scenario:
    """Load (or build the default) scenario, printing its warnings on stderr.

    Raises:
        ConfigError: for an unreadable file or an invalid field.
    """
    from hqp_caging.app.scenario import default_scenario, load_scenario

    scenario = load_scenario(path) if path is not None else default_scenario()
    if warn:
        print_warnings(scenario)
    return scenario


def check_solver(solver: str | None, scenario: Scenario, option: str = "--solver") -> None:
    """An installed backend that the scenario's speed model can use (None: nothing to check).

    Raises:
        ConfigError: naming ``option``.
    """
    if solver is None:
        return
    from hqp_caging.control.hqp.backends import get_spec

    get_spec(solver, field=option)  # unknown solver: exit 2 naming it
    if scenario.controller.speed_model == "cone" and solver != "clarabel-cone":
        raise ConfigError(option, solver, "the scenario's speed_model = 'cone' needs clarabel-cone")


def default_out(root: Path, name: str) -> Path:
    """``root / name``, refused if ``name`` would leave ``root``.

    Raises:
        ConfigError: on ``name`` (the schema already refuses separators; this
            is the last guard).
    """
    out = root / name
    if out.resolve().parent != root.resolve():
        raise ConfigError("name", name, f"the output directory would leave {root}/")
    return out


def _cmd_bench(args: argparse.Namespace) -> int:
    from hqp_caging.app.outdir import check_writable_file

    if args.json is not None:
        check_writable_file(args.json, "--json")
    from hqp_caging.app.bench import main as bench_main

    return bench_main(args.states, args.seed, args.json)


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(128 + signum)


def _cmd_run(args: argparse.Namespace) -> int:
    # Importing creates many long-lived objects (pydantic's schemas, numba's
    # compiler objects): the cyclic collector is paused until the simulator is
    # imported instead of rescanning them at every threshold (the figure child,
    # forked meanwhile, imports matplotlib with it paused too).
    collecting = gc.isenabled()
    gc.disable()
    try:
        return _run(args, collecting)
    finally:
        if collecting:
            gc.enable()


def _run(args: argparse.Namespace, collecting: bool) -> int:
    """``hqp-caging run``; ``collecting``: enable the garbage collector before the mission."""
    from hqp_caging.app.outdir import StagedOutput

    scenario = resolve_scenario(args.scenario)
    check_solver(args.solver, scenario)
    controller = args.controller or scenario.controller.kind
    solver = args.solver or scenario.controller.solver
    out = args.out or default_out(RUNS_ROOT, f"{scenario.name}-{controller}")
    staged = StagedOutput.prepare(out, "--out", what="run")
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    figures = None
    try:
        from hqp_caging.app.report import FigureWorker, write_outputs

        # The child imports matplotlib while this process imports the simulator
        # (numba) and runs the mission: started before that import, it overlaps both.
        figures = FigureWorker()
        from hqp_caging.app.results import made_good_along, phase_tracks
        from hqp_caging.app.runner import run_mission

        if collecting:
            gc.enable()
        label = controller + (f"/{solver}" if controller == "hqp" else "")
        print(f"hqp-caging run: {scenario.name}, {label}, seed {args.seed}", flush=True)
        result = run_mission(
            scenario,
            controller=controller,
            solver=solver,
            seed=args.seed,
            progress=sys.stderr,
            log_path=staged.path / "log.mcap",  # streamed as the mission runs
        )
        files = [*write_outputs(result, staged.path, figures, mcap=False)]
        files.append(staged.path / "log.mcap")
        staged.commit()
    except KeyboardInterrupt:
        staged.fail("interrupted (SIGINT) before the run ended")
        print("hqp-caging: error: interrupted; --out marked incomplete", file=sys.stderr)
        return 130
    except SystemExit as exc:
        staged.fail(f"terminated (exit status {exc.code}) before the run ended")
        raise
    except BaseException as exc:
        staged.fail(f"failed before the run ended: {type(exc).__name__}: {exc}")
        raise
    finally:
        if figures is not None:
            figures.close()
        signal.signal(signal.SIGTERM, previous)
    s = result.summary
    print(
        f"success={s.success} captured={s.captured} delivered={s.delivered} "
        f"crossed={s.crossed} duration={s.duration_s:.0f} s "
        f"barycenter goal distance={s.final_goal_distance_m:.2f} m ({s.stop_reason})"
    )
    if s.object is not None:
        print(
            f"object: {s.object.object_goal_distance_m:.2f} m from the goal at release, "
            f"{s.object.object_final_goal_distance_m:.2f} m at the end"
        )
    along = made_good_along(*phase_tracks(result))
    print(
        f"made good: approach {s.approach_made_good_mps:.2f} m/s, "
        f"transport {s.transport_made_good_mps:.2f} m/s (along the track: "
        f"{along[0]:.2f} / {along[1]:.2f} m/s); time to deliver {s.time_to_deliver_s:.0f} s"
    )
    print(
        f"distance {s.min_distance_m:.1f}-{s.max_distance_m:.1f} m, max commanded speed "
        f"{s.max_speed_mps:.2f} m/s, max backward speed {s.max_backward_speed_mps:.2f} m/s, "
        f"supervisor + merger tick median {s.tick_us:.0f} us (merge alone {s.merge_us:.0f} us), "
        f"mission loop {s.wall_s:.2f} s ({s.realtime_factor:.0f}x real time)"
    )
    print(f"wrote {len(files)} files to {out}/")
    if result.diverged:
        print(f"hqp-caging: error: {_one_line(s.stop_reason)}", file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from hqp_caging.app.outdir import check_writable_dir

    if args.resume and args.fresh:
        raise ConfigError("--fresh", True, "contradicts --resume")
    check_writable_dir(args.out, "--out")
    try:
        from hqp_caging.app.campaign.compare import compare, parse_list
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hqp-caging`` (errors: one line, exit 2)."""
    parser = OneLineParser(
        prog="hqp-caging",
        description="Two-boat caging with NSB and lexicographic-QP task priority control.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one caging mission in the simulator")
    run.add_argument("scenario", nargs="?", type=Path, help="scenario TOML (default: Echo Park)")
    run.add_argument("--controller", choices=("nsb", "hqp"), default=None)
    run.add_argument("--solver", default=None, help="HQP backend (default: the scenario's)")
    run.add_argument("--out", type=Path, default=None, help="output directory")
    run.add_argument("--seed", type=seed, default=0, help="random seed (default 0)")
    run.set_defaults(func=_cmd_run)
    bench = sub.add_parser("bench", help="benchmark NSB and every HQP backend")
    bench.add_argument(
        "--states",
        type=count(1, MAX_BENCH_STATES),
        default=1000,
        help="formation states (default 1000)",
    )
    bench.add_argument("--seed", type=seed, default=0, help="random seed (default 0)")
    bench.add_argument("--json", type=Path, default=None, help="write the report to FILE")
    bench.set_defaults(func=_cmd_bench)
    cmp = sub.add_parser("compare", help="campaign: scenarios x controllers x solvers x seeds")
    n = count(1, MAX_COMPARE_COUNT)
    cmp.add_argument("scenarios", nargs="*", type=Path, help="scenario TOML files or directories")
    d = CompareOptions()  # the one source of the campaign's defaults
    cmp.add_argument(
        "--controllers",
        default=",".join(d.controllers),
        help=f"comma-separated (default {','.join(d.controllers)})",
    )
    cmp.add_argument(
        "--solvers",
        default=",".join(d.solvers),
        help=f"HQP backends, comma-separated (default {','.join(d.solvers)})",
    )
    cmp.add_argument(
        "--seeds", type=n, default=d.seeds, help=f"seeds 0..N-1 per scenario (default {d.seeds})"
    )
    cmp.add_argument("--out", type=Path, default=d.out, help=f"output directory (default {d.out})")
    cmp.add_argument(
        "--generator", default=d.generator, help="scenario generator (paper, sweep, ...)"
    )
    cmp.add_argument("--count", type=n, default=d.count, help="scenarios to generate")
    cmp.add_argument(
        "--generator-seed", type=seed, default=d.generator_seed, help="seed of the generated set"
    )
    cmp.add_argument(
        "--duration",
        type=positive_float,
        default=d.duration_s,
        help="mission duration override [s]",
    )
    cmp.add_argument(
        "--no-rope",
        dest="rope",
        action="store_const",
        const=False,
        default=d.rope,
        help="run every scenario without rope and object (the paper's rehearsal)",
    )
    cmp.add_argument(
        "--guidance",
        choices=("point", "planned"),
        default=d.guidance,
        help="guidance mode for every scenario (default: the scenario's)",
    )
    cmp.add_argument("--scheduler", default=d.scheduler, help="Dask scheduler tcp://host:port")
    cmp.add_argument(
        "--scheduler-timeout",
        type=positive_float,
        default=d.scheduler_timeout_s,
        help=f"connect timeout [s] (default {d.scheduler_timeout_s:g})",
    )
    cmp.add_argument(
        "--workers", type=n, default=d.workers, help="local processes (default: cores)"
    )
    cmp.add_argument(
        "--timeout",
        type=positive_float,
        default=d.timeout_s,
        help=f"wall budget per run [s] (default {d.timeout_s:g})",
    )
    cmp.add_argument("--resume", action="store_true", help="require and resume earlier results")
    cmp.add_argument("--fresh", action="store_true", help="discard earlier results in --out")
    cmp.add_argument(
        "--max-runs", type=n, default=d.max_runs, help="stop after N runs (resume later)"
    )
    cmp.add_argument(
        "--metrics",
        default=None,
        help="metrics for the box plots, comma-separated (default: a set)",
    )
    cmp.add_argument("--no-figures", action="store_true", help="write the report without figures")
    cmp.set_defaults(func=_cmd_compare)
    from boats.commands import add_boat_arguments, add_rehearse_arguments

    boat = sub.add_parser("boat", help="run one boat's on-board node (sim or MAVLink vehicle)")
    add_boat_arguments(boat)
    boat.set_defaults(func=_cmd_boat)
    rehearse = sub.add_parser("rehearse", help="vehicle simulator + two boat nodes over UDP")
    add_rehearse_arguments(rehearse)
    rehearse.set_defaults(func=_cmd_rehearse)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hqp-caging``; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        logging.basicConfig(level=logging.ERROR, format="%(levelname)s %(name)s: %(message)s")
        return int(args.func(args))
    except HqpCagingError as exc:
        print(f"hqp-caging: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"hqp-caging: error: {_one_line(str(exc))}", file=sys.stderr)
        return 1


def _one_line(text: str, limit: int = 600) -> str:
    """``text`` on one line, at most ``limit`` characters (a huge value is cut)."""
    line = " ".join(text.split())
    return line if len(line) <= limit else line[: limit - 5] + " ...)"


if __name__ == "__main__":
    raise SystemExit(main())
