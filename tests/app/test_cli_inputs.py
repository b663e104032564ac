"""Broken inputs, as a new user would try them, through the real command line.

Every case runs ``python -m hqp_caging ...`` as a subprocess in a fresh
directory and must exit with status 2, print exactly one line on stderr that
names the scenario field or the option, print no traceback, and create
nothing (no output directory, no staging directory, no ``runs/``). The cases
run in parallel: validation exits before anything heavy is imported.

A few unusual but valid scenarios must run and print one warning naming the
field.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tests.scenario_text import scenario_toml

ROOT = Path(__file__).resolve().parents[2]

#: A valid scenario; each case edits it.
GOOD = scenario_toml()


def _with(*tables: str) -> bytes:
    """GOOD plus extra TOML tables."""
    return (GOOD + "\n".join(tables) + "\n").encode()


def _edit(old: str, new: str) -> bytes:
    assert old in GOOD
    return GOOD.replace(old, new, 1).encode()


@dataclass(frozen=True)
class Case:
    """One broken input: the arguments, the files to create first, the name expected."""

    id: str
    args: tuple[str, ...]
    needle: str
    files: dict[str, bytes] = field(default_factory=dict)
    dirs: tuple[str, ...] = ()


def scenario(id: str, text: bytes, needle: str, command: str = "run") -> Case:
    """``hqp-caging <command> scn.toml`` with ``text`` as the file."""
    return Case(id, (command, "scn.toml"), needle, files={"scn.toml": text})


def option(
    id: str,
    *args: str,
    needle: str,
    files: dict[str, bytes] | None = None,
    dirs: tuple[str, ...] = (),
) -> Case:
    """A command line with an invalid option (``files``, ``dirs``: made first)."""
    return Case(id, args, needle, files=files or {}, dirs=dirs)


CATALOGUE: list[Case] = [
    # --- the file itself
    scenario("binary", b"\xff\xfe\x00\x01binary\x00\x9c", "scenario"),
    scenario(
        "latin1-byte", GOOD.replace("[goal]", "# caf\xe9\n[goal]").encode("latin-1"), "scenario"
    ),
    scenario("utf8-bom", b"\xef\xbb\xbf" + GOOD.encode(), "scenario"),
    scenario("invalid-toml", _with("[[broken"), "scenario"),
    scenario("empty-file", b"", "port"),
    scenario("nested-too-deep", b"a = " + b"[" * 100_000 + b"]" * 100_000 + b"\n", "scenario"),
    scenario("integer-too-long", _edit("x = -5.0", "x = 1" + "0" * 5000), "scenario"),
    Case("directory", ("run", "adir"), "scenario", dirs=("adir",)),
    Case("missing-path", ("run", "nope.toml"), "scenario"),
    Case("device", ("run", "/dev/zero"), "scenario"),
    scenario("huge-file", b"# " + b"x" * (2 << 20) + b"\n" + GOOD.encode(), "scenario"),
    # --- types: booleans and strings are not numbers, floats are not integers
    scenario("x-true", _edit("x = -5.0", "x = true"), "port.x"),
    scenario("x-string", _edit("x = -5.0", 'x = "5"'), "port.x"),
    scenario("x-nan", _edit("x = -5.0", "x = nan"), "port.x"),
    scenario("x-inf", _edit("x = -5.0", "x = -inf"), "port.x"),
    scenario(
        "polygon-huge-int",
        _with("[controller]", "polygon_sides = 99999999999999999999"),
        "controller.polygon_sides",
    ),
    scenario(
        "polygon-float", _with("[controller]", "polygon_sides = 16.0"), "controller.polygon_sides"
    ),
    scenario("segments-float", _with("[rope]", "segments = 2.5"), "rope.segments"),
    scenario("rope-enabled-int", _with("[rope]", "enabled = 1"), "rope.enabled"),
    scenario("gain-true", _with("[gains]", "barycenter = true"), "gains.barycenter"),
    scenario(
        "supervisor-int-float", _with("[supervisor]", "lost_ticks = 3.5"), "supervisor.lost_ticks"
    ),
    scenario(
        "current-bool", _with("[environment]", "current = [true, 0.0]"), "environment.current"
    ),
    scenario("current-short", _with("[environment]", "current = [0.1]"), "environment.current"),
    scenario("unknown-key", _with("[mission]", "speed = 3"), "mission.speed"),
    scenario("unknown-table", _with("[bogus]", "a = 1"), "bogus"),
    scenario(
        "table-is-number",
        _edit("[port]\nx = -5.0\ny = 0.0\nheading_deg = 0.0\n", "port = 5\n"),
        "port",
    ),
    scenario("name-escapes", b'name = "../../escaped"\n' + GOOD.encode(), "name"),
    # --- ranges
    scenario("x-1e300", _edit("x = -5.0", "x = 1e300"), "port.x"),
    scenario(
        "target-far-geo",
        _edit("[target]\nx = 8.0\ny = 40.0", "[target]\nlat = 10.0\nlon = 10.0"),
        "target.lon",
    ),
    scenario("origin-lat-95", _with("[origin]", "lat = 95.0", "lon = 0.0"), "origin.lat"),
    scenario("origin-lon-999", _with("[origin]", "lat = 34.0", "lon = 999.0"), "origin.lon"),
    scenario("origin-lat-bool", _with("[origin]", "lat = true", "lon = 0.0"), "origin.lat"),
    scenario("origin-no-lon", _with("[origin]", "lat = 34.0"), "origin"),
    scenario("heading-huge", _edit("heading_deg = 0.0", "heading_deg = 1e9"), "port.heading_deg"),
    scenario("v-max-1e6", _with("[controller]", "v_max = 1e6"), "controller.v_max"),
    scenario("v-max-zero", _with("[controller]", "v_max = 0.0"), "controller.v_max"),
    scenario(
        "compass-noise",
        _with("[sensors]", "compass_noise_deg = 500.0"),
        "sensors.compass_noise_deg",
    ),
    scenario("link-loss", _with("[link]", "loss = 1.5"), "link.loss"),
    scenario("gps-dropout-1", _with("[sensors]", "gps_dropout = 1.0"), "sensors.gps_dropout"),
    scenario("noise-negative", _edit("[target]\n", "[target]\nnoise_m = -1.0\n"), "target.noise_m"),
    scenario(
        "solver-unknown", _with("[controller]", 'solver = "nonexistent"'), "controller.solver"
    ),
    scenario(
        "nsb-solver-unknown",
        _with("[controller]", 'kind = "nsb"', 'solver = "nonexistent"'),
        "controller.solver",
    ),
    scenario("kind-unknown", _with("[controller]", 'kind = "pid"'), "controller.kind"),
    scenario(
        "cone-without-clarabel",
        _with("[controller]", 'speed_model = "cone"'),
        "controller.speed_model",
    ),
    # --- geometry: start, rope, target, goal
    scenario("boats-30m-apart", _edit("x = 5.0", "x = 25.0"), "rope.length_m"),
    scenario("boats-22m-apart", _edit("x = 5.0", "x = 17.0"), "rope.length_m"),
    scenario("boats-100m-apart", _edit("x = 5.0", "x = 95.0"), "rope.length_m"),
    scenario("boats-on-top", _edit("x = 5.0", "x = -4.5"), "starboard"),
    scenario("rope-shorter-than-gap", _with("[rope]", "length_m = 8.0"), "rope.length_m"),
    scenario(
        "rope-shorter-than-distance-task", _with("[rope]", "length_m = 12.0"), "rope.length_m"
    ),
    scenario("target-equals-goal", _edit("x = 40.0\ny = 75.0", "x = 8.0\ny = 40.0"), "goal"),
    scenario("target-on-a-boat", _edit("x = 8.0\ny = 40.0", "x = 5.0\ny = 0.5"), "target"),
    scenario(
        "object-too-big", _edit("[target]\n", "[target]\nradius_m = 4.0\n"), "target.radius_m"
    ),
    scenario(
        "object-thinner-than-rope",
        _edit("[target]\n", "[target]\nradius_m = 1e-300\n"),
        "target.radius_m",
    ),
    scenario(
        "object-too-heavy", _edit("[target]\n", "[target]\nmass_kg = 1e30\n"), "target.mass_kg"
    ),
    scenario(
        "peer-timeout-below-link-period",
        _with("[supervisor]", "peer_timeout_s = 0.1"),
        "supervisor.peer_timeout_s",
    ),
    scenario(
        "rope-sinks", _with("[rope]", "mass_per_length_kg_m = 1.0"), "rope.mass_per_length_kg_m"
    ),
    scenario(
        "rope-too-stiff", _with("[rope]", "axial_stiffness_n = 1e9"), "rope.axial_stiffness_n"
    ),
    scenario(
        "rope-rubber-band", _with("[rope]", "axial_stiffness_n = 5.0"), "rope.axial_stiffness_n"
    ),
    scenario(
        "rope-segments-thin", _with("[rope]", "segments = 150", "diameter_m = 0.2"), "rope.segments"
    ),
    # --- current and wind the boats cannot make way against
    scenario("current-5", _with("[environment]", "current = [5.0, 0.0]"), "environment.current"),
    scenario(
        "current-50-no-rope",
        _with("[environment]", "current = [50.0, 0.0]", "[rope]", "enabled = false"),
        "environment.current",
    ),
    scenario("wind-500", _with("[environment]", "wind = [500.0, 0.0]"), "environment.wind"),
    scenario(
        "current-variation",
        _with("[environment]", "current_variation = 1.0"),
        "environment.current_variation",
    ),
    # --- the simulator's clock, rates and the mission's work
    scenario("dt-1e-5", _with("[mission]", "dt = 1e-5"), "mission.dt"),
    scenario("dt-1e-7", _with("[mission]", "dt = 1e-7"), "mission.dt"),
    scenario("dt-0.03", _with("[mission]", "dt = 0.03"), "mission.dt"),
    scenario("dt-0.5", _with("[mission]", "dt = 0.5"), "mission.dt"),
    scenario("dt-subnormal", _with("[mission]", "dt = 5e-324"), "mission.dt"),
    scenario("link-rate-subnormal", _with("[link]", "rate_hz = 5e-324"), "link.rate_hz"),
    scenario(
        "merger-rate-subnormal",
        _with("[mission]", "merger_rate_hz = 5e-324"),
        "mission.merger_rate_hz",
    ),
    scenario(
        "overtake-past-1e300",
        _with("[supervisor]", "overtake_past_m = 1e300"),
        "supervisor.overtake_past_m",
    ),
    scenario(
        "rope-featherweight",
        _with("[rope]", "mass_per_length_kg_m = 1e-300"),
        "rope.mass_per_length_kg_m",
    ),
    scenario(
        "boundary-closed-ring",
        _with(
            "[boundary]",
            "vertices = [[-45.0, -20.0], [95.0, -20.0], [95.0, 125.0], [-45.0, 125.0],"
            " [-45.0, -20.0]]",
        ),
        "boundary.vertices: repeats a vertex",
    ),
    scenario("duration-1e9", _with("[mission]", "duration_s = 1e9"), "mission.duration_s"),
    scenario(
        "goal-100-km-1e9-s",
        _edit("x = 40.0\ny = 75.0", "x = 40.0\ny = 100000.0") + b"[mission]\nduration_s = 1e9\n",
        "goal.y",
    ),
    scenario("duration-below-merge", _with("[mission]", "duration_s = 0.5"), "mission.duration_s"),
    scenario(
        "control-rate-huge", _with("[mission]", "control_rate_hz = 1e9"), "mission.control_rate_hz"
    ),
    scenario(
        "control-rate-slow", _with("[mission]", "control_rate_hz = 0.5"), "mission.control_rate_hz"
    ),
    scenario(
        "merger-too-slow", _with("[mission]", "merger_rate_hz = 0.2"), "mission.merger_rate_hz"
    ),
    scenario("link-rate-off-grid", _with("[link]", "rate_hz = 3.0"), "link.rate_hz"),
    scenario("link-rate-below-timeout", _with("[link]", "rate_hz = 0.1"), "link.rate_hz"),
    scenario("link-latency", _with("[link]", "latency_s = 10.0"), "link.latency_s"),
    scenario(
        "stop-speed-above-vmax",
        _with("[mission]", "stop_speed_mps = 2.0"),
        "mission.stop_speed_mps",
    ),
    scenario(
        "report-rate",
        _edit("[target]\n", "[target]\nreport_rate_hz = 100.0\n"),
        "target.report_rate_hz",
    ),
    scenario("gps-latency", _with("[sensors]", "gps_latency_s = 700.0"), "sensors.gps_latency_s"),
    # --- run options
    option("run-seed-negative", "run", "--seed", "-1", needle="--seed"),
    option("run-seed-text", "run", "--seed", "x1", needle="--seed"),
    option("run-out-file", "run", "--out", "afile", needle="--out", files={"afile": b"x"}),
    option("run-out-proc", "run", "--out", "/proc/hqp-x", needle="--out"),
    option(
        "run-out-under-file", "run", "--out", "afile/sub", needle="--out", files={"afile": b"x"}
    ),
    option(
        "run-out-holds-dir-timeseries",
        "run",
        "--out",
        "prev",
        needle="--out",
        dirs=("prev/timeseries.csv",),
    ),
    option(
        "run-out-holds-foreign",
        "run",
        "--out",
        "prev",
        needle="--out",
        files={"prev/notes.txt": b"mine"},
    ),
    option("run-out-cwd", "run", "--out", ".", needle="--out"),
    option("run-solver", "run", "--solver", "nope", needle="--solver"),
    option("run-controller", "run", "--controller", "pid", needle="--controller"),
    # --- bench and compare options
    option("bench-states-0", "bench", "--states", "0", needle="--states"),
    option("bench-states-negative", "bench", "--states", "-5", needle="--states"),
    option("bench-seed-negative", "bench", "--seed", "-1", needle="--seed"),
    option("bench-json-dir", "bench", "--json", "adir", needle="--json", dirs=("adir",)),
    option("bench-json-proc", "bench", "--json", "/proc/hqp-x/r.json", needle="--json"),
    option("compare-out-file", "compare", "--out", "afile", needle="--out", files={"afile": b"x"}),
    option("compare-out-proc", "compare", "--out", "/proc/hqp-x", needle="--out"),
    option("compare-max-runs", "compare", "--max-runs", "-1", needle="--max-runs"),
    option("compare-seeds-0", "compare", "--seeds", "0", needle="--seeds"),
    option("compare-timeout-0", "compare", "--timeout", "0", needle="--timeout"),
    # --- rehearse: its own checks, before any process starts
    scenario("rehearse-binary", b"\x00\x01\x02\xff", "scenario", command="rehearse"),
    scenario("rehearse-x-true", _edit("x = -5.0", "x = true"), "port.x", command="rehearse"),
    option("rehearse-out-proc", "rehearse", "--out", "/proc/hqp-x", needle="--out"),
    option(
        "rehearse-out-file", "rehearse", "--out", "afile", needle="--out", files={"afile": b"x"}
    ),
    option("rehearse-solver", "rehearse", "--solver", "nope", needle="--solver"),
    option("rehearse-timeout-0", "rehearse", "--timeout", "0", needle="--timeout"),
    option("rehearse-outage-open", "rehearse", "--gps-outage", "port:5", needle="--gps-outage"),
    option("rehearse-outage-role", "rehearse", "--gps-outage", "bow:1:2", needle="--gps-outage"),
    option("rehearse-silence-text", "rehearse", "--silence", "port:x", needle="--silence"),
    option("rehearse-silence-reversed", "rehearse", "--silence", "port:5:3", needle="--silence"),
    option("rehearse-seed-negative", "rehearse", "--seed", "-1", needle="--seed"),
    option("rehearse-kill", "rehearse", "--kill", "port@-1", needle="--kill"),
    option("rehearse-speedup-0", "rehearse", "--speedup", "0", needle="--speedup"),
    option("rehearse-speedup-tiny", "rehearse", "--speedup", "1e-300", needle="--speedup"),
    # --- boat
    option(
        "boat-listen",
        "boat",
        "--role",
        "port",
        "--driver",
        "sim",
        "--peer",
        "127.0.0.1:1",
        "--listen",
        "nowhere",
        needle="--listen",
    ),
    # --- boat --config: the scenario file's reader and type rules
    *(
        option(
            f"boat-config-{name}",
            "boat",
            "--role",
            "port",
            "--driver",
            "sim",
            "--peer",
            "127.0.0.1:1",
            "--listen",
            "127.0.0.1:0",
            "--config",
            "boat.toml",
            needle=needle,
            files={"boat.toml": text},
        )
        for name, text, needle in (
            ("binary", b"\xff\xfe\x00\x01binary", "--config"),
            ("latin1", "# caf\xe9\n".encode("latin-1"), "--config"),
            ("nested", b"a = " + b"[" * 100_000 + b"]" * 100_000 + b"\n", "--config"),
            ("string-number", b'[link]\nmax_age_s = "5"\n', "link.max_age_s"),
            ("bool-id", b"[driver]\nsource_system = true\n", "driver.source_system"),
            ("float-id", b"[driver]\ntarget_systems = [7.0]\n", "driver.target_systems.0"),
            ("string-flag", b'[driver]\narm = "yes"\n', "driver.arm"),
            ("string-rate", b'[driver.stream_rates_hz]\nATTITUDE = "10"\n', "ATTITUDE"),
        )
    ),
]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _snapshot(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@dataclass
class Outcome:
    """What one case's process did."""

    code: int
    stderr: str
    created: set[str]


def _setup(case: Case, base: Path) -> tuple[Path, set[str]]:
    cwd = base / case.id
    cwd.mkdir()
    for d in case.dirs:
        (cwd / d).mkdir(parents=True)
    for name, data in case.files.items():
        (cwd / name).parent.mkdir(parents=True, exist_ok=True)
        (cwd / name).write_bytes(data)
    return cwd, _snapshot(cwd)


def _fresh(case: Case, base: Path) -> Outcome:
    """``python -m hqp_caging ...`` in a new interpreter."""
    cwd, before = _setup(case, base)
    proc = subprocess.run(
        [sys.executable, "-m", "hqp_caging", *case.args],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    return Outcome(proc.returncode, proc.stderr, _snapshot(cwd) - before)


def _forked(cases: list[Case], base: Path) -> dict[str, Outcome]:
    """Every case in its own process forked from one driver subprocess (tests/app/cli_driver.py)."""
    setups = {c.id: _setup(c, base) for c in cases}
    request = [{"id": c.id, "cwd": str(setups[c.id][0]), "args": list(c.args)} for c in cases]
    proc = subprocess.run(
        [sys.executable, str(Path(__file__).with_name("cli_driver.py"))],
        input=json.dumps(request),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    return {
        r["id"]: Outcome(r["code"], r["stderr"], _snapshot(setups[r["id"]][0]) - setups[r["id"]][1])
        for r in json.loads(proc.stdout)
    }


#: Cases also run in a fresh interpreter, as a user types them (one of each kind).
FRESH = (
    "binary",
    "x-true",
    "boats-30m-apart",
    "current-5",
    "dt-1e-5",
    "run-seed-negative",
    "run-out-proc",
    "bench-states-0",
    "compare-max-runs",
    "rehearse-outage-open",
)


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Outcome]:
    """Every case of the catalogue, in two drivers in parallel."""
    base = tmp_path_factory.mktemp("catalogue")
    halves = [CATALOGUE[0::2], CATALOGUE[1::2]]
    with ThreadPoolExecutor(max_workers=2) as pool:
        parts = list(pool.map(lambda cases: _forked(cases, base), halves))
    return {k: v for part in parts for k, v in part.items()}


@pytest.fixture(scope="module")
def fresh_outcomes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Outcome]:
    """The :data:`FRESH` cases, each in a new interpreter."""
    base = tmp_path_factory.mktemp("fresh")
    cases = [c for c in CATALOGUE if c.id in FRESH]
    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(FRESH, pool.map(lambda c: _fresh(c, base), cases), strict=True))


def _assert_refused(case: Case, out: Outcome) -> None:
    lines = out.stderr.splitlines()
    assert out.code == 2, out.stderr
    assert len(lines) == 1, out.stderr
    assert "Traceback" not in out.stderr
    assert "error:" in lines[0]
    assert case.needle in lines[0], lines[0]
    # one error, not an error wrapped in another (ConfigError is a ValueError:
    # an `except ValueError` around a check once re-wrapped the check's own error)
    assert lines[0].count("(got ") <= 1, lines[0]
    assert not out.created, out.created


def test_catalogue_is_large_and_distinct() -> None:
    """At least 60 broken inputs, each named once."""
    ids = [c.id for c in CATALOGUE]
    assert len(ids) >= 60
    assert len(set(ids)) == len(ids)
    assert set(FRESH) <= set(ids)


@pytest.mark.parametrize("case", CATALOGUE, ids=lambda c: c.id)
def test_broken_input_is_refused_in_one_line(case: Case, outcomes: dict[str, Outcome]) -> None:
    """Exit 2, exactly one stderr line naming the field or option, no traceback, nothing made."""
    _assert_refused(case, outcomes[case.id])


@pytest.mark.parametrize("case", [c for c in CATALOGUE if c.id in FRESH], ids=lambda c: c.id)
def test_fresh_interpreter_refuses_the_same(case: Case, fresh_outcomes: dict[str, Outcome]) -> None:
    """``python -m hqp_caging`` started afresh behaves as the forked case: one line, exit 2."""
    _assert_refused(case, fresh_outcomes[case.id])


#: A short mission: target 8 m ahead, goal 6 m beyond (14 m at 1.5 m/s), 12 s.
SHORT = """\
[port]
x = -5.0
y = 0.0
[starboard]
x = 5.0
y = 0.0
[target]
x = 0.0
y = 8.0
[goal]
x = 0.0
y = 14.0
[mission]
duration_s = 12.0
"""

UNUSUAL: list[tuple[str, str, str]] = [
    ("strong-current", "[environment]\ncurrent = [0.9, 0.0]\n", "environment.current"),
    ("heavy-object", "[target]\n", "target.mass_kg"),
    ("late-link", "[link]\njitter_s = 1.8\n", "link.jitter_s"),
]


def _unusual_text(table: str) -> str:
    if table == "[target]\n":  # 300 kg on a 0.4 m disc: 0.6 m deep
        return SHORT.replace("[target]\n", "[target]\nmass_kg = 300.0\n")
    return SHORT + table


@pytest.mark.filterwarnings("ignore:No artists with labels")
def test_unusual_values_run_with_one_warning(tmp_path: Path) -> None:
    """Possible but unusual values run (exit 0, results written) and warn once, naming the field."""

    def run(item: tuple[str, str, str]) -> tuple[str, subprocess.CompletedProcess[str]]:
        name, table, _ = item
        cwd = tmp_path / name
        cwd.mkdir()
        (cwd / "scn.toml").write_text(_unusual_text(table))
        proc = subprocess.run(
            [sys.executable, "-m", "hqp_caging", "run", "scn.toml", "--controller", "nsb",
             "--out", "out"],
            cwd=cwd, env=_env(), capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        return name, proc

    with ThreadPoolExecutor(max_workers=3) as pool:
        done = dict(pool.map(run, UNUSUAL))
    for name, _, needle in UNUSUAL:
        proc = done[name]
        warnings = [ln for ln in proc.stderr.splitlines() if "warning:" in ln]
        assert proc.returncode == 0, proc.stderr
        assert len(warnings) == 1 and needle in warnings[0], proc.stderr
        assert (tmp_path / name / "out" / "summary.json").is_file()
