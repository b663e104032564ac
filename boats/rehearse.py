"""Software-in-the-loop rehearsal: vehicle simulator + two boat nodes, three processes, UDP.

:func:`rehearse` starts

1. ``python -m boats.vehicle_sim`` (both boats as MAVLink 2 vehicles on
   ephemeral UDP ports of 127.0.0.1, signed, clock held until both nodes are
   connected, then ``speedup`` times the wall clock);
2. two ``hqp-caging boat`` nodes (``--driver mavlink:udpout:127.0.0.1:PORT``),
   talking to each other over the authenticated UDP link on two more
   loopback ports;

waits until both nodes have ended (or kills one at a given vehicle time, for
the failure rehearsal), stops the simulator, and merges the results into a
:class:`~hqp_caging.app.runner.MissionResult`: the simulator's true states, the
nodes' merger ticks and phase transitions on the simulator's time axis
(node time + node epoch - simulator epoch). The same
:func:`hqp_caging.app.runner.summarize` and
:func:`hqp_caging.app.report.write_outputs` as ``hqp-caging run`` then write
``summary.json``, ``timeseries.csv``, the figures and ``log.mcap``, with a
``rehearsal`` block added to the summary (processes, exit codes, link and
MAVLink counters, safety stops, autopilot messages, achieved speed-up).

The processes' own outputs stay in ``out/vehicles``, ``out/port``,
``out/starboard`` (and their logs in ``out/*.log``); the keys in ``out/keys``
(new for every rehearsal). A process killed during the run (``--kill``)
leaves the records it wrote as it ran, which the merge reads instead:
``vehicles.jsonl`` (:func:`boats.vehicle_sim.load_records`) and a node's
``node.jsonl`` (its ticks and transitions).
"""

from __future__ import annotations

import json
import math
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, TextIO

import numpy as np

from boats.keys import generate_key
from hqp_caging.app.logio import read_lines
from hqp_caging.app.outdir import StagedOutput
from hqp_caging.app.scenario import Scenario, default_scenario, load_scenario
from hqp_caging.errors import ConfigError
from hqp_caging.mission.records import PathRecord, TickRow, Transition

if TYPE_CHECKING:
    from hqp_caging.app.results import MissionResult, MissionSummary

__all__ = [
    "COMMANDS",
    "RehearsalResult",
    "check_rehearsal",
    "default_timeout",
    "free_udp_port",
    "parse_fault",
    "parse_kill",
    "rehearse",
]

ROLES = ("port", "starboard")
#: Longest rehearsal without an explicit ``--timeout`` [s] (a day of wall time).
MAX_WALL_S = 86_400.0
#: The nodes' command paths (``--command``).
COMMANDS = ("setpoint", "manual_control", "rc_override")


@dataclass
class RehearsalResult:
    """What a rehearsal produced.

    Attributes:
        summary: ``summary.json`` content.
        mission: the merged :class:`MissionResult`.
        files: files written.
        exit_codes: each process's exit status (negative: killed by that signal).
    """

    summary: MissionSummary
    mission: MissionResult
    files: list[Path]
    exit_codes: dict[str, int | None]


class _NodeRecord:
    """A node's record as :func:`summarize` reads a vessel (ticks and tick times)."""

    def __init__(self, ticks: list[TickRow], tick_us: list[float]) -> None:
        self.ticks = ticks
        self.tick_us = tick_us


def parse_kill(text: str) -> tuple[str, float]:
    """``ROLE@T`` -> (role, T [s]), T finite and >= 0.

    Raises:
        ConfigError: if malformed.
    """
    role, _, t = text.partition("@")
    try:
        value = float(t)
    except ValueError:
        value = math.nan
    if role not in ROLES or not (math.isfinite(value) and value >= 0.0):
        raise ConfigError("--kill", text, "expected ROLE@T, e.g. starboard@60")
    return role, value


def parse_fault(text: str, option: str, open_end: bool = True) -> tuple[str, float, float]:
    """``ROLE:T0[:T1]`` -> (role, T0, T1) [s]: 0 <= T0 < T1, T1 = inf when omitted.

    The form the vehicle simulator's ``--silence`` (``open_end``) and
    ``--gps-outage`` (T1 required) take.

    Raises:
        ConfigError: naming ``option``, if malformed.
    """
    parts = text.split(":")
    form = "ROLE:T0[:T1]" if open_end else "ROLE:T0:T1"
    try:
        if len(parts) not in ((2, 3) if open_end else (3,)) or parts[0] not in ROLES:
            raise ValueError
        t0 = float(parts[1])
        t1 = float(parts[2]) if len(parts) == 3 else math.inf
        if not (math.isfinite(t0) and 0.0 <= t0 < t1 and (len(parts) == 2 or math.isfinite(t1))):
            raise ValueError
    except ValueError:
        raise ConfigError(
            option, text, f"expected {form} (ROLE port or starboard, 0 <= T0 < T1 [s])"
        ) from None
    return parts[0], t0, t1


@dataclass(frozen=True)
class RehearsalOptions:
    """How a rehearsal runs (each field is the ``hqp-caging rehearse`` option of that name).

    Attributes:
        speedup: vehicle clock speed-up (> 0).
        controller: ``"nsb"`` or ``"hqp"`` (None: the scenario's).
        solver: HQP backend (None: the scenario's).
        command: the nodes' command path (one of :data:`COMMANDS`).
        seed: simulator seed (>= 0).
        kill: (role, vehicle time [s]) at which that node gets SIGKILL.
        gps_outages: ``ROLE:T0:T1`` faults for the simulator.
        silences: ``ROLE:T0[:T1]`` autopilot-link cuts for the simulator.
        timeout_s: wall-clock bound [s] (None: from the scenario's duration).

    Validated against a scenario by :func:`check_rehearsal`.
    """

    speedup: float = 10.0
    controller: str | None = None
    solver: str | None = None
    command: str = "setpoint"
    seed: int = 0
    kill: tuple[str, float] | None = None
    gps_outages: Sequence[str] = ()
    silences: Sequence[str] = ()
    timeout_s: float | None = None


def check_rehearsal(
    scenario_path: Path | None, options: RehearsalOptions = RehearsalOptions()
) -> Scenario:
    """Validate a rehearsal's scenario and options before any process starts.

    The child processes are given only what passed here, so a bad input is
    refused by this process, with one line naming it, not by a child.

    Returns:
        The validated scenario.

    Raises:
        ConfigError: naming the scenario field or the option.
    """
    from hqp_caging.app.cli import check_solver

    scenario = load_scenario(scenario_path) if scenario_path else default_scenario()
    o = options
    speedup, controller, command, seed, timeout_s = (
        o.speedup,
        o.controller,
        o.command,
        o.seed,
        o.timeout_s,
    )
    if not (math.isfinite(speedup) and speedup > 0.0):
        raise ConfigError("--speedup", speedup, "must be a finite number > 0")
    if controller is not None and controller not in ("nsb", "hqp"):
        raise ConfigError("--controller", controller, "must be nsb or hqp")
    check_solver(o.solver, scenario)
    if command not in COMMANDS:
        raise ConfigError("--command", command, f"must be one of {', '.join(COMMANDS)}")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise ConfigError("--seed", seed, "must be an integer >= 0")
    if o.kill is not None:
        parse_kill(f"{o.kill[0]}@{o.kill[1]}")
    for text in o.gps_outages:
        parse_fault(text, "--gps-outage", open_end=False)
    for text in o.silences:
        parse_fault(text, "--silence")
    if timeout_s is not None and not (math.isfinite(timeout_s) and timeout_s > 0.0):
        raise ConfigError("--timeout", timeout_s, "must be a finite number > 0 [s]")
    if timeout_s is None and default_timeout(scenario, speedup) > MAX_WALL_S:
        raise ConfigError(
            "--speedup",
            speedup,
            f"the mission ({scenario.mission.duration_s:g} s of vehicle time) would take "
            f"{default_timeout(scenario, speedup) / 3600.0:.3g} h of wall time; at most "
            f"{MAX_WALL_S / 3600.0:g} h unless --timeout bounds it",
        )
    return scenario


def default_timeout(scenario: Scenario, speedup: float) -> float:
    """Wall-clock bound of a rehearsal without ``--timeout`` [s].

    Start-up, then the mission and a minute of margin at the vehicle clock's
    speed-up, with 50 % to spare.
    """
    return 90.0 + 1.5 * (scenario.mission.duration_s + 60.0) / speedup


def _child_reason(log: Path) -> str:
    """The last error line a child process logged (else its last line), one line."""
    try:
        lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return f"no log ({log.name})"
    if not lines:
        return f"nothing logged ({log.name})"
    errors = [ln for ln in lines if "error" in ln.lower()]
    text = (errors or lines)[-1]
    return text if len(text) <= 300 else text[:297] + "..."


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port that was free a moment ago (bind to 0, read it, close)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


class _StatusReader(threading.Thread):
    """Reads the vehicle simulator's JSON status lines."""

    def __init__(self, stream: IO[str], log: TextIO) -> None:
        super().__init__(daemon=True, name="vehicle-status")
        self.stream = stream
        self.log = log
        self.lines: queue.Queue[dict[str, Any]] = queue.Queue()
        self.t = 0.0
        self.ready: dict[str, Any] | None = None
        self.started_wall = math.nan

    def run(self) -> None:
        for line in self.stream:
            self.log.write(line)
            try:
                data = json.loads(line)
            except json.JSONDecodeError:
                continue
            if data.get("event") == "clock":
                self.t = float(data["t"])
            elif data.get("event") == "ready":
                self.ready = data
            elif data.get("event") == "started":
                self.started_wall = time.monotonic()
            self.lines.put(data)


def _die_with_parent() -> None:
    """In the child (Linux): get SIGTERM when the rehearsal process dies, so none is left over."""
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM)


def _terminate(proc: subprocess.Popen[Any], grace_s: float = 10.0) -> int | None:
    """SIGTERM, then SIGKILL after ``grace_s``; returns the exit status."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5.0)
    return proc.returncode


def _load_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def rehearse(
    scenario_path: Path | None,
    out: Path,
    options: RehearsalOptions = RehearsalOptions(),
    *,
    progress: TextIO | None = None,
    python: str = sys.executable,
) -> RehearsalResult:
    """Run the three-process rehearsal (see the module docstring).

    Args:
        scenario_path: scenario TOML (None: the built-in one).
        out: output directory.
        options: speed-up, controller, faults, time bound.
        progress: stream for progress lines.
        python: interpreter for the child processes.

    The scenario and every option are checked first (:func:`check_rehearsal`),
    and ``out`` is written through a staging directory
    (:class:`~hqp_caging.app.outdir.StagedOutput`): complete when this returns;
    after a failure marked ``"complete": false`` with the reason (the keys
    removed, the logs kept).

    Raises:
        ConfigError: invalid arguments (nothing started), or the simulator did
            not start, or it recorded nothing (the nodes never connected): the
            message carries the child's own error line.
    """
    scenario = check_rehearsal(scenario_path, options)
    staged = StagedOutput.prepare(out, "--out", what="rehearse")
    try:
        result = _rehearse(scenario, scenario_path, staged.path, out, options, progress, python)
        staged.commit()
    except BaseException as exc:
        shutil.rmtree(staged.path / "keys", ignore_errors=True)  # no secrets left behind
        staged.fail(f"rehearsal failed: {type(exc).__name__}: {exc}")
        raise
    result.files = [out / f.relative_to(staged.path) for f in result.files]
    return result


def _rehearse(
    scenario: Scenario,
    scenario_path: Path | None,
    out: Path,
    final: Path,
    options: RehearsalOptions,
    progress: TextIO | None,
    python: str,
) -> RehearsalResult:
    """:func:`rehearse` in the staging directory ``out`` (messages name ``final``)."""
    speedup, controller, solver, command, seed = (
        options.speedup,
        options.controller,
        options.solver,
        options.command,
        options.seed,
    )
    kill, timeout_s = options.kill, options.timeout_s
    gps_outages, silences = options.gps_outages, options.silences
    keys = out / "keys"
    keys.mkdir(mode=0o700, exist_ok=True)
    link_key, signing_key = keys / "link.key", keys / "signing.key"
    for key in (link_key, signing_key):  # fresh keys for every rehearsal
        key.unlink(missing_ok=True)
        generate_key(key)
    scen_args = [str(scenario_path)] if scenario_path else []
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    wall0 = time.monotonic()

    def say(text: str) -> None:
        if progress is not None:
            progress.write(f"[{time.monotonic() - wall0:6.1f} s] {text}\n")
            progress.flush()

    vlog = (out / "vehicles.log").open("w")
    vcmd = [
        python,
        "-m",
        "boats.vehicle_sim",
        *scen_args,
        "--speedup",
        repr(speedup),
        "--wait-clients",
        "--signing-key",
        str(signing_key),
        "--seed",
        str(seed),
        "--out",
        str(out / "vehicles"),
    ]
    for f in gps_outages:
        vcmd += ["--gps-outage", f]
    for f in silences:
        vcmd += ["--silence", f]
    vsim = subprocess.Popen(
        vcmd, stdout=subprocess.PIPE, stderr=vlog, text=True, env=env, preexec_fn=_die_with_parent
    )
    nodes: dict[str, subprocess.Popen[Any]] = {}
    logs: list[IO[str]] = [vlog]
    exit_codes: dict[str, int | None] = {}
    killed: dict[str, float] = {}
    timing: dict[str, float] = {}
    reader: _StatusReader | None = None
    try:
        assert vsim.stdout is not None
        reader = _StatusReader(vsim.stdout, vlog)
        reader.start()
        t_ready = time.monotonic() + 60.0
        while reader.ready is None:
            if vsim.poll() is not None or time.monotonic() > t_ready:
                reader.join(1.0)  # the rest of its output, into the log
                vlog.flush()
                raise ConfigError(
                    "vehicle_sim",
                    f"exit status {vsim.returncode}",
                    f"did not start: {_child_reason(out / 'vehicles.log')} "
                    f"(log: {final / 'vehicles.log'})",
                )
            time.sleep(0.05)
        ready = reader.ready
        say(f"vehicle simulator up: {ready['ports']}")
        link_ports = {role: free_udp_port() for role in ROLES}
        for role in ROLES:
            other = "starboard" if role == "port" else "port"
            ncmd = [
                python,
                "-m",
                "hqp_caging",
                "boat",
                *scen_args,
                "--role",
                role,
                "--driver",
                f"mavlink:udpout:127.0.0.1:{ready['ports'][role]}",
                "--listen",
                f"127.0.0.1:{link_ports[role]}",
                "--peer",
                f"127.0.0.1:{link_ports[other]}",
                "--key",
                str(link_key),
                "--signing-key",
                str(signing_key),
                "--command",
                command,
                "--out",
                str(out / role),
            ]
            if controller:
                ncmd += ["--controller", controller]
            if solver:
                ncmd += ["--solver", solver]
            nlog = (out / f"{role}.log").open("w")
            logs.append(nlog)
            nodes[role] = subprocess.Popen(
                ncmd, stdout=nlog, stderr=subprocess.STDOUT, env=env, preexec_fn=_die_with_parent
            )
        say("nodes started")
        limit = timeout_s
        if limit is None:
            limit = default_timeout(scenario, speedup)
        deadline = time.monotonic() + limit
        next_note = 0.0
        while any(p.poll() is None for p in nodes.values()):
            ended = all(
                p.poll() is not None or (out / role / "node.json").exists()
                for role, p in nodes.items()
            )
            if ended and vsim.poll() is None:  # missions over, nodes writing their outputs
                timing["missions_ended"] = time.monotonic() - wall0
                exit_codes["vehicle_sim"] = _terminate(vsim)
                say("missions ended: vehicle simulator stopped")
            if kill is not None and kill[0] not in killed and reader.t >= kill[1]:
                nodes[kill[0]].kill()
                killed[kill[0]] = reader.t
                say(f"killed the {kill[0]} node at vehicle time {reader.t:.1f} s")
            if time.monotonic() > deadline:
                say("wall-clock limit reached: stopping the nodes")
                break
            if reader.t >= next_note:
                say(f"vehicle time {reader.t:.0f} s")
                next_note += 30.0
            time.sleep(0.05)
        for role, proc in nodes.items():
            exit_codes[role] = _terminate(proc)
    finally:
        for proc in nodes.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(5.0)
        if "vehicle_sim" not in exit_codes or vsim.poll() is None:
            exit_codes["vehicle_sim"] = _terminate(vsim)
        for fh in logs:
            fh.close()
    wall = time.monotonic() - wall0
    timing["processes_ended"] = wall
    if reader is not None and math.isfinite(reader.started_wall):
        timing["clock_started"] = reader.started_wall - wall0
    say(f"all processes ended: {exit_codes}")
    result = _merge(
        scenario, out, final, controller, solver, seed, wall, exit_codes, killed, speedup, command
    )
    if result.summary.rehearsal is not None:
        result.summary.rehearsal["wall_times_s"] = {k: round(v, 2) for k, v in timing.items()}
    from hqp_caging.app.report import write_outputs

    files = write_outputs(result, out)
    return RehearsalResult(result.summary, result, files, exit_codes)


@dataclass
class _Streamed:
    """What a killed node left in ``node.jsonl``, on the simulator's time axis."""

    ticks: list[TickRow] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)
    plans: list[PathRecord] = field(default_factory=list)


def _streamed_records(path: Path, unix0: float) -> _Streamed:
    """What a killed node left in ``node.jsonl`` (ticks, transitions, plans), shifted."""
    out = _Streamed()
    if not path.exists():
        return out
    shift = math.nan
    for rec in read_lines(path):
        kind = rec.pop("type", None)
        if kind == "epoch":
            shift = float(rec["epoch_unix"]) - unix0
        elif kind == "tick" and math.isfinite(shift):
            out.ticks.append(TickRow.from_dict(rec).shifted(shift))  # null: non-finite
        elif kind == "transition" and math.isfinite(shift):
            out.transitions.append(Transition.from_dict(rec).shifted(shift))
        elif kind == "plan" and math.isfinite(shift):
            out.plans.append(PathRecord.from_dict(rec).shifted(shift))
    return out


def _merge(
    scenario: Scenario,
    out: Path,
    final: Path,
    controller: str | None,
    solver: str | None,
    seed: int,
    wall: float,
    exit_codes: dict[str, int | None],
    killed: dict[str, float],
    speedup: float,
    command: str,
) -> MissionResult:
    from boats.vehicle_sim import load_records
    from hqp_caging.app.results import MissionResult, replan_rows, summarize
    from hqp_caging.app.runner import object_outcome

    try:
        arrays, vinfo = load_records(out / "vehicles")
    except ConfigError as exc:
        raise ConfigError(
            "vehicle_sim",
            exit_codes,
            f"wrote no record: {_child_reason(out / 'vehicles.log')} (logs in {final})",
        ) from exc
    unix0 = float(vinfo.get("unix0", 0.0))
    truth = {role: arrays.get(role, np.zeros((0, 0))) for role in ROLES}
    for name in ("rope", "rope_nodes"):
        if name in arrays:
            truth[name] = arrays[name]
    records: dict[str, _NodeRecord] = {}
    transitions: list[Transition] = []
    ticks: list[TickRow] = []
    plans: list[tuple[str, PathRecord]] = []
    reasons: dict[str, str] = {}
    t_end = 0.0
    nodes: dict[str, Any] = {}
    kind = controller or scenario.controller.kind
    backend = solver or scenario.controller.solver
    for role in ROLES:
        rec = _load_json(out / role / "node.json")
        if rec is None:
            reasons[role] = (
                f"killed at vehicle time {killed[role]:.1f} s"
                if role in killed
                else ("no node record")
            )
            streamed = _streamed_records(out / role / "node.jsonl", unix0)
            rows = streamed.ticks
            ticks.extend(rows)
            transitions.extend(streamed.transitions)
            plans.extend((role, r) for r in streamed.plans)
            records[role] = _NodeRecord(rows, [])
            t_end = max(t_end, killed.get(role, 0.0))
            nodes[role] = {
                "exit_code": exit_codes.get(role),
                "record": False,
                "streamed_ticks": len(rows),
            }
            continue
        shift = float(rec["epoch_unix"]) - unix0
        rows = [TickRow.from_dict(r).shifted(shift) for r in rec["ticks"]]
        ticks.extend(rows)
        transitions.extend(Transition.from_dict(tr).shifted(shift) for tr in rec["transitions"])
        plans.extend((role, PathRecord.from_dict(r).shifted(shift)) for r in rec.get("plans", []))
        records[role] = _NodeRecord(rows, [float(x) for x in rec["tick_us"]])
        reasons[role] = str(rec["stop_reason"])
        t_end = max(t_end, float(rec["t_end"]) + shift)
        kind = str(rec.get("controller", kind))
        backend = str(rec.get("solver", backend))
        nodes[role] = {
            "exit_code": exit_codes.get(role),
            "stop_reason": rec["stop_reason"],
            "clock_shift_s": shift,
            "link": rec["link"],
            "safety": rec["safety"],
            "peer_stops": rec["peer_stops"],
            "target_reports": rec.get("target_reports", 0),
            "health": rec["health"],
            "events": rec["events"],
        }
    ticks.sort(key=lambda r: (r.t, r.vessel))
    transitions.sort(key=lambda r: (r.t, r.vessel))
    plans.sort(key=lambda vr: (vr[1].t, vr[0]))
    if t_end <= 0.0:
        t_end = float(vinfo.get("t_end", 0.0))
    for name, arr in truth.items():
        truth[name] = arr[arr[:, 0] <= t_end + 1e-9] if len(arr) else arr
    values = set(reasons.values())
    stop_reason = (
        "both vessels done"
        if values == {"both vessels done"}
        else "; ".join(f"{role}: {why}" for role, why in reasons.items())
    )
    if any(len(truth[role]) == 0 for role in ROLES):
        why = "; ".join(
            f"{name}: {_child_reason(out / f'{name}.log')}"
            for name in ("port", "starboard", "vehicles")
        )
        raise ConfigError(
            "vehicle_sim",
            exit_codes,
            f"recorded no vehicle states (the nodes never connected): {why} (logs in {final})",
        )
    goal = scenario.local(scenario.goal)
    summary = summarize(
        scenario,
        kind,
        backend,
        records,
        truth,
        transitions,
        stop_reason,
        t_end,
        wall,
        goal,
        seed,
    )
    obj = vinfo.get("object")
    if isinstance(obj, dict) and "rope" in truth:
        summary.with_object(
            object_outcome(truth["rope"], obj, transitions, goal, scenario.goal.radius_m)
        )
    final_speed = {
        role: float(np.hypot(truth[role][-1, 4], truth[role][-1, 5]))
        if len(truth[role])
        else math.nan
        for role in ROLES
    }
    summary.rehearsal = {
        "processes": ["vehicle_sim", "port", "starboard"],
        "network": "UDP on 127.0.0.1 only",
        "command": command,
        "speedup": speedup,
        "achieved_speedup": vinfo.get("achieved_speedup"),
        "exit_codes": exit_codes,
        "killed": killed,
        "nodes": nodes,
        "final_speed_mps": final_speed,
        "rope": (
            "rope and object simulated; object reports relayed as FOLLOW_TARGET; "
            "no load-cell feed-forward (the autopilot closes the loop)"
            if "rope" in truth
            else "no rope"
        ),
        "vehicle_events": vinfo.get("events", []),
        "mavlink": vinfo.get("endpoints", {}),
    }
    if scenario.guidance.mode == "planned":
        summary.replans = replan_rows(plans)
    return MissionResult(scenario, summary, ticks, truth, transitions, plans=plans)
