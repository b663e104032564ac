"""``hqp-caging boat`` and ``hqp-caging rehearse``: argument definitions and entry points.

Kept apart from :mod:`hqp_caging.app.cli` so that the main command line imports
nothing of the boat side until one of these commands runs.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path

from hqp_caging.app.options import positive_float, seed

__all__ = ["add_boat_arguments", "add_rehearse_arguments", "boat_main", "rehearse_main"]


def add_boat_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``hqp-caging boat``."""
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML (default: Echo Park)")
    p.add_argument("--role", required=True, choices=("port", "starboard"))
    p.add_argument(
        "--driver",
        required=True,
        help="'sim', 'sim:speedup=K', or 'mavlink:DEVICE' (e.g. mavlink:udpout:127.0.0.1:14550, "
        "mavlink:/dev/ttyAMA0,921600)",
    )
    p.add_argument("--peer", required=True, help="peer node's link address HOST:PORT")
    p.add_argument("--listen", required=True, help="this node's link address HOST:PORT")
    p.add_argument("--key", type=Path, default=None, help="shared link key file")
    p.add_argument(
        "--signing-key",
        type=Path,
        default=None,
        help="MAVLink 2 signing key file (required with a mavlink driver)",
    )
    p.add_argument(
        "--insecure-mavlink",
        action="store_true",
        help="run the MAVLink link unsigned (warned at start and every minute)",
    )
    p.add_argument("--config", type=Path, default=None, help="boat configuration TOML")
    p.add_argument(
        "--command",
        choices=("setpoint", "manual_control", "rc_override"),
        default=None,
        help="command path (default: the configuration's, setpoint)",
    )
    p.add_argument("--controller", choices=("nsb", "hqp"), default=None)
    p.add_argument("--solver", default=None, help="HQP backend (default: the scenario's)")
    p.add_argument("--out", type=Path, default=None, help="output directory")
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")


def add_rehearse_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``hqp-caging rehearse``."""
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML (default: Echo Park)")
    p.add_argument(
        "--speedup", type=positive_float, default=10.0, help="vehicle clock speed-up (10)"
    )
    p.add_argument("--out", type=Path, default=None, help="output directory")
    p.add_argument("--controller", choices=("nsb", "hqp"), default=None)
    p.add_argument("--solver", default=None, help="HQP backend (default: the scenario's)")
    p.add_argument(
        "--command", choices=("setpoint", "manual_control", "rc_override"), default="setpoint"
    )
    p.add_argument("--seed", type=seed, default=0, help="random seed (default 0)")
    p.add_argument(
        "--kill",
        default=None,
        metavar="ROLE@T",
        help="SIGKILL one node at vehicle time T [s] (failure rehearsal)",
    )
    p.add_argument("--gps-outage", action="append", default=[], metavar="ROLE:T0:T1")
    p.add_argument("--silence", action="append", default=[], metavar="ROLE:T0[:T1]")
    p.add_argument("--timeout", type=positive_float, default=None, help="wall-clock bound [s]")


def boat_main(args: argparse.Namespace) -> int:
    """Run one boat's node; returns the exit status."""
    from boats.config import load_boat_config
    from boats.driver import CommandMode, Driver
    from boats.keys import link_key, load_key
    from boats.link import PeerLink, parse_address
    from boats.node import Node, write_node_outputs
    from hqp_caging.app.cli import check_solver, default_out, resolve_scenario
    from hqp_caging.app.outdir import check_writable_dir
    from hqp_caging.errors import ConfigError

    if args.verbose:
        logging.getLogger().setLevel(logging.INFO)
    scenario = resolve_scenario(args.scenario)
    check_solver(args.solver, scenario)
    config = load_boat_config(args.config)
    if args.command is not None:
        config = config.model_copy(
            update={"driver": config.driver.model_copy(update={"command": args.command})}
        )
    mode = CommandMode(config.driver.command)
    listen = parse_address(args.listen, "--listen")
    peer = parse_address(args.peer, "--peer")
    if args.key is None:
        raise ConfigError("--key", None, "a shared link key file is required (see docs/boats.md)")
    key = link_key(load_key(args.key, "--key"))
    signing_path = args.signing_key or (config.driver.signing_key or None)
    signing = load_key(signing_path, "--signing-key") if signing_path else None
    out = args.out or default_out(Path("runs"), f"{scenario.name}-{args.role}")
    check_writable_dir(out, "--out")
    driver: Driver
    if args.driver.startswith("mavlink:"):
        from boats.mavlink_driver import MavlinkDriver

        driver = MavlinkDriver(
            args.driver.removeprefix("mavlink:"),
            config.driver,
            signing,
            insecure=bool(args.insecure_mavlink),
        )
    elif args.driver.startswith("sim"):
        from boats.sim_driver import SimDriver, parse_sim_url
        from boats.vehicle import VehicleFleet

        speedup = parse_sim_url(args.driver)
        fleet = VehicleFleet(scenario, roles=(args.role,))
        driver = SimDriver(fleet, args.role, mode, speedup)
    else:
        raise ConfigError("--driver", args.driver, "expected 'sim[:speedup=K]' or 'mavlink:URL'")
    lc = config.link
    link = PeerLink(
        args.role,
        listen,
        peer,
        key,
        scenario.geo_origin,
        max_age_s=lc.max_age_s,
        max_future_s=lc.max_future_s,
        limits=lc.limits,
    )
    out = args.out or Path("runs") / f"{scenario.name}-{args.role}"
    node = Node(args.role, scenario, driver, link, config, args.controller, args.solver, out=out)
    print(
        f"hqp-caging boat: {args.role}, {driver.name}, {mode.value}, link {listen[0]}:"
        f"{link.address[1]} -> {peer[0]}:{peer[1]}",
        flush=True,
    )
    result = node.run()
    try:
        files = write_node_outputs(result, out)
    except Exception as exc:  # the streamed records (node.jsonl, log.mcap) are on disk already
        print(f"hqp-caging boat: error: writing the outputs failed: {exc!r}", file=sys.stderr)
        return result.status or 1
    if result.status != 0:
        print(f"hqp-caging boat: error: {args.role}: {result.stop_reason}", file=sys.stderr)
        return result.status
    success = result.mission.summary.success if result.mission is not None else None
    print(
        f"{args.role}: {result.stop_reason}; success={success} "
        f"duration={result.record.get('duration_s', 0.0):.0f} s, link "
        f"{link.stats.accepted} accepted / {sum(link.stats.rejected.values())} rejected",
        flush=True,
    )
    print(f"wrote {len(files)} files to {out}/", flush=True)
    return result.status


def rehearse_main(args: argparse.Namespace) -> int:
    """Run a rehearsal; returns 0 when it ran (its success is in ``summary.json``).

    The scenario and every option are validated (:func:`boats.rehearse.check_rehearsal`)
    before anything is printed or started.
    """
    from boats.rehearse import RehearsalOptions, check_rehearsal, parse_kill, rehearse
    from hqp_caging.app.cli import default_out, print_warnings
    from hqp_caging.app.outdir import check_run_dir

    kill = parse_kill(args.kill) if args.kill else None
    options = RehearsalOptions(
        speedup=args.speedup,
        controller=args.controller,
        solver=args.solver,
        command=args.command,
        seed=args.seed,
        kill=kill,
        gps_outages=args.gps_outage,
        silences=args.silence,
        timeout_s=args.timeout,
    )
    scenario = check_rehearsal(args.scenario, options)
    print_warnings(scenario)
    controller = args.controller or scenario.controller.kind
    out = args.out or default_out(Path("runs"), f"rehearse-{scenario.name}-{controller}")
    check_run_dir(out, "--out", what="rehearse")
    if scenario.rope.enabled:
        print(
            "rope and object simulated by the vehicle simulator; the nodes hear the object's "
            "fixes as MAVLink FOLLOW_TARGET; no load-cell feed-forward (autopilot loop)",
            flush=True,
        )
    print(
        f"hqp-caging rehearse: {scenario.name}, {controller}, speed-up {args.speedup:g}, "
        f"{args.command}",
        flush=True,
    )
    result = rehearse(args.scenario, out, options, progress=sys.stderr)
    s = result.summary
    print(
        f"success={s.success} captured={s.captured} delivered={s.delivered} "
        f"crossed={s.crossed} duration={s.duration_s:.0f} s "
        f"goal distance={s.final_goal_distance_m:.2f} m ({s.stop_reason})"
    )
    if s.object is not None:
        print(
            f"object: lost={s.lost} goal distance at release "
            f"{s.object.object_goal_distance_m:.2f} m, peak rope tension "
            f"{s.object.max_rope_tension_n:.0f} N"
        )
    r = s.rehearsal or {}
    print(
        f"wall {s.wall_s:.1f} s, vehicle clock {r.get('achieved_speedup', math.nan):.1f}x, "
        f"distance {s.min_distance_m:.1f}-{s.max_distance_m:.1f} m, "
        f"max commanded speed {s.max_speed_mps:.2f} m/s, exits {r.get('exit_codes')}"
    )
    print(f"wrote {len(result.files)} files to {out}/")
    return 0
