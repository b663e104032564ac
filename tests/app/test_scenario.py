"""Scenario files: schema, geographic positions, validation errors, CLI exit status."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hqp_caging.app.cli import main
from hqp_caging.app.scenario import default_scenario, load_scenario, parse_scenario
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geodesy import ECHO_PARK_LAKE, GeoOrigin
from hqp_caging.mission.config import GainConfig, SupervisorConfig

GOOD = """
[port]
x = -5.0
y = 0.0
heading_deg = 0.0
[starboard]
x = 5.0
y = 0.0
[target]
x = 0.0
y = 30.0
[goal]
x = 20.0
y = 60.0
[environment]
current = [0.1, 0.0]
wind = [0.0, 2.0]
[controller]
kind = "hqp"
solver = "quadprog"
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scn.toml"
    path.write_text(text)
    return path


def test_default_scenario_is_echo_park_lake() -> None:
    """The built-in scenario sits at the paper's lake with the paper's gains and thresholds."""
    scn = default_scenario()
    assert scn.geo_origin == ECHO_PARK_LAKE
    assert scn.origin[0] == pytest.approx(34 + 4 / 60 + 22.06 / 3600)
    assert scn.origin[1] == pytest.approx(-(118 + 15 / 60 + 38.74 / 3600))
    assert scn.gains.barycenter == 0.1
    assert scn.gains.cross == 0.2
    assert scn.supervisor.distance_bound_m == 14.0
    assert scn.supervisor.collision_bound_m == 8.0


def test_toml_file_loads(tmp_path: Path) -> None:
    """A complete file loads; its name is the file stem; values are kept."""
    scn = load_scenario(write(tmp_path, GOOD))
    assert scn.name == "scn"
    assert scn.controller.solver == "quadprog"
    assert scn.local(scn.goal) == (20.0, 60.0)
    assert scn.environment.current == (0.1, 0.0)


def test_positions_may_be_geographic(tmp_path: Path) -> None:
    """lat/lon positions are converted to the local frame of the origin."""
    lat, lon = ECHO_PARK_LAKE.to_geodetic(12.0, -7.0)
    text = GOOD.replace("[target]\nx = 0.0\ny = 30.0", f"[target]\nlat = {lat!r}\nlon = {lon!r}")
    scn = load_scenario(write(tmp_path, text))
    x, y = scn.local(scn.target)
    assert x == pytest.approx(12.0, abs=1e-6)
    assert y == pytest.approx(-7.0, abs=1e-6)


def test_geodetic_frame_round_trip_and_scale() -> None:
    """One arc-second of latitude is about 30.8 m; local <-> geodetic round-trips."""
    o = GeoOrigin(34.07, -118.26)
    _, y = o.to_local(34.07 + 1 / 3600, -118.26)
    assert y == pytest.approx(30.83, abs=0.05)
    lat, lon = o.to_geodetic(250.0, -120.0)
    assert o.to_local(lat, lon) == pytest.approx((250.0, -120.0), abs=1e-6)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda t: t.replace("[goal]\nx = 20.0\ny = 60.0\n", ""), "goal"),
        (lambda t: t.replace("x = -5.0", 'x = "west"'), "port.x"),
        (lambda t: t.replace("x = -5.0", "x = nan"), "port.x"),
        (lambda t: t.replace("x = 5.0", "x = -4.5"), "starboard"),
        (lambda t: t.replace('solver = "quadprog"', 'solver = "cplex-free"'), "controller.solver"),
        (lambda t: t.replace('kind = "hqp"', 'kind = "pid"'), "controller.kind"),
        (lambda t: t + "\n[link]\nloss = 1.5\n", "link.loss"),
        (lambda t: t + "\n[mission]\nspeed = 3\n", "mission.speed"),
        (lambda t: t.replace("[target]\nx = 0.0", "[target]\nx = 0.0\nlat = 34.0"), "target"),
        (lambda t: t + "\n[[broken", "scenario"),
        (lambda t: t + "\n[supervisor]\nrelease_radius_m = -1.0\n", "supervisor.release_radius_m"),
        (lambda t: t + "\n[supervisor]\nlost_ticks = 0\n", "supervisor.lost_ticks"),
        (lambda t: t + "\n[supervisor]\nlost_ticks = 2.5\n", "supervisor.lost_ticks"),
        (lambda t: t + "\n[supervisor]\nrelease_dwell = 2.0\n", "supervisor.release_dwell"),
        (
            lambda t: t + "\n[supervisor]\ncollision_bound_m = 15.0\n",
            "supervisor.collision_bound_m",
        ),
        (
            lambda t: t + '\n[supervisor]\nno_backward_phases = ["DONE"]\n',
            "supervisor.no_backward_phases",
        ),
        (lambda t: t + "\n[gains]\ncross = nan\n", "gains.cross"),
        (lambda t: t + "\n[gains]\nbarycenter = 0.0\n", "gains.barycenter"),
        # the smallest subnormal float: its period (1 / 5e-324 = inf) overflowed the clock
        (lambda t: t + "\n[link]\nrate_hz = 5e-324\n", "link.rate_hz"),
        (lambda t: t + "\n[mission]\nmerger_rate_hz = 5e-324\n", "mission.merger_rate_hz"),
        (lambda t: t + "\n[mission]\ncontrol_rate_hz = 1e-300\n", "mission.control_rate_hz"),
        (
            lambda t: t.replace("y = 30.0", "y = 30.0\nreport_rate_hz = 5e-324"),
            "target.report_rate_hz",
        ),
        # a step below the clock's microsecond: K dt^2 underflowed to a division by zero
        (lambda t: t + "\n[mission]\ndt = 1e-300\n", "mission.dt"),
        # lengths past the local frame: the planner's arithmetic overflowed on them
        (lambda t: t + "\n[supervisor]\novertake_past_m = 1e300\n", "supervisor.overtake_past_m"),
        (lambda t: t + "\n[supervisor]\nturn_lead_m = 1e7\n", "supervisor.turn_lead_m"),
        # a rope too light for the implicit step: the mission diverged at t = 0 (exit 3)
        (
            lambda t: t + "\n[rope]\nmass_per_length_kg_m = 1e-15\n",
            "rope.mass_per_length_kg_m",
        ),
    ],
)
def test_invalid_scenarios_name_the_field(tmp_path: Path, edit: object, field: str) -> None:
    """A missing key, wrong type, NaN, overlap, unknown solver... is a ConfigError on the field."""
    path = write(tmp_path, edit(GOOD))  # type: ignore[operator]
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.field == field


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (GOOD.replace("x = 5.0", "x = -4.5"), "starboard: vessels on top of each other"),
        (GOOD.replace('solver = "quadprog"', 'solver = "nope"'), "controller.solver: unknown"),
        (GOOD.replace("x = -5.0", "x = nan"), "port.x:"),
        (
            GOOD + "\n[supervisor]\nrelease_radius_m = -1.0\n",
            "supervisor.release_radius_m: must be > 0",
        ),
        (GOOD + "\n[link]\nrate_hz = 5e-324\n", "link.rate_hz: its period is longer"),
        (GOOD + "\n[mission]\ndt = 5e-324\n", "mission.dt:"),
        (
            GOOD + "\n[supervisor]\novertake_past_m = 1e300\n",
            "supervisor.overtake_past_m: must be <=",
        ),
    ],
)
def test_cli_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, needle: str
) -> None:
    """`hqp-caging run BAD.toml` exits with status 2 and one line naming the field."""
    code = main(["run", str(write(tmp_path, text)), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert needle in err


def test_gains_and_supervisor_tables_set_the_configuration(tmp_path: Path) -> None:
    """Values of [gains] and [supervisor] reach the configuration dataclasses (integers
    given for floats become floats); unset keys keep their defaults."""
    text = GOOD + "\n[gains]\ncross = 1\n[supervisor]\nrelease_radius_m = 3\nlost_ticks = 4\n"
    scn = load_scenario(write(tmp_path, text))
    assert scn.gains == GainConfig(cross=1.0)
    assert scn.supervisor == SupervisorConfig(release_radius_m=3.0, lost_ticks=4)
    assert isinstance(scn.supervisor.release_radius_m, float)
    dumped = scn.model_dump(mode="json")
    assert dumped["supervisor"]["no_backward_phases"] == ["APPROACH", "OVERTAKE", "TRANSPORT"]
    assert dumped["gains"] == {
        "barycenter": 0.1,
        "orientation": 1.0,
        "distance": 1.0,
        "collision": 1.0,
        "cross": 1.0,
    }


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    """An unreadable scenario path is a ConfigError on 'scenario'."""
    with pytest.raises(ConfigError, match="scenario: no such file"):
        load_scenario(tmp_path / "nope.toml")


def test_parse_accepts_origin_table() -> None:
    """[origin] with lat and lon moves the local frame."""
    data = {
        "origin": {"lat": 45.0, "lon": 7.0},
        "port": {"x": 0, "y": 0},
        "starboard": {"x": 10, "y": 0},
        "target": {"x": 0, "y": 30},
        "goal": {"x": 0, "y": 60},
    }
    scn = parse_scenario(data)
    assert scn.geo_origin == GeoOrigin(45.0, 7.0)
    assert math.isclose(scn.local(scn.starboard)[0], 10.0)


def _data(**tables: dict[str, object]) -> dict[str, object]:
    """The default geometry with ``tables`` merged in."""
    data: dict[str, object] = {
        "port": {"x": -5.0, "y": 0.0},
        "starboard": {"x": 5.0, "y": 0.0},
        "target": {"x": 8.0, "y": 40.0},
        "goal": {"x": 40.0, "y": 75.0},
    }
    for name, table in tables.items():
        base = data.get(name, {})
        assert isinstance(base, dict)
        data[name] = {**base, **table}
    return data


def test_clock_and_hull_constants_have_one_source() -> None:
    """The schema's clock resolution is the scheduler's; speed and length are the hull's."""
    from hqp_caging.app import scenario as schema
    from hqp_caging.interfaces.hull import qboat_params
    from hqp_caging.sim.scheduler import TICKS_PER_SECOND

    hull = qboat_params()
    assert schema.TICKS_PER_SECOND == TICKS_PER_SECOND
    assert hull.top_speed == schema.TOP_SPEED_MPS
    assert hull.length == schema.HULL_LENGTH_M
    assert pytest.approx(hull.surge_drag(hull.top_speed)) == schema.FULL_THRUST_N


def test_head_wind_speed_falls_to_zero_where_the_wind_outpulls_the_thrusters() -> None:
    """Calm air: just under the calm-water top speed (the hull's own air drag); slower with
    every m/s of head wind; zero where the frontal wind drag at rest equals full thrust."""
    from hqp_caging.app.scenario import FULL_THRUST_N, TOP_SPEED_MPS, head_wind_speed
    from hqp_caging.interfaces.hull import qboat_params

    hull = qboat_params()
    speeds = [head_wind_speed(w) for w in (0.0, 2.0, 4.0, 8.0)]
    assert 0.95 * TOP_SPEED_MPS < speeds[0] < TOP_SPEED_MPS
    assert speeds == sorted(speeds, reverse=True)
    k = 0.5 * hull.rho_air * hull.wind_cx * hull.wind_frontal_area
    stall = math.sqrt(FULL_THRUST_N / k)
    assert head_wind_speed(0.999 * stall) > 0.0
    assert head_wind_speed(stall) == 0.0


def test_current_feasibility_boundary() -> None:
    """A current the boats can just stem is accepted; one they cannot is infeasible."""
    from hqp_caging.app.scenario import DRIFT_SIGMAS, head_wind_speed

    wind = math.hypot(1.5, -1.0) + DRIFT_SIGMAS * 0.5  # the default wind, at its worst
    limit = head_wind_speed(wind) - DRIFT_SIGMAS * 0.02
    parse_scenario(_data(environment={"current": [0.99 * limit, 0.0]}))
    with pytest.raises(ConfigError, match="infeasible") as info:
        parse_scenario(_data(environment={"current": [1.01 * limit, 0.0]}))
    assert info.value.field == "environment.current"


@pytest.mark.parametrize(
    ("gap", "headings", "ok"),
    [
        (20.0, (0.0, 0.0), True),  # side by side: the sterns as far apart as the centres
        (20.01, (0.0, 0.0), False),
        (18.0, (270.0, 90.0), True),  # facing away: sterns 18 - 2.1 m apart
        (18.0, (90.0, 270.0), False),  # facing each other: sterns 18 + 2.1 m apart
    ],
)
def test_stern_gap_at_most_the_rope(gap: float, headings: tuple[float, float], ok: bool) -> None:
    """The rope joins the sterns: their start gap (after the headings) is at most its length."""
    data = _data(
        port={"x": -gap / 2, "heading_deg": headings[0]},
        starboard={"x": gap / 2, "heading_deg": headings[1]},
    )
    if ok:
        parse_scenario(data)
    else:
        with pytest.raises(ConfigError, match=r"rope\.length_m"):
            parse_scenario(data)
        parse_scenario({**data, "rope": {"enabled": False}})  # no rope, no bound


def test_rope_stiffness_bound_scales_with_the_step() -> None:
    """EA below 2 m L / dt^2: a stiffness refused at 0.1 s is accepted at 0.05 s."""
    stiff: dict[str, object] = {"axial_stiffness_n": 3.0e5}
    with pytest.raises(ConfigError, match=r"rope\.axial_stiffness_n"):
        parse_scenario(_data(rope=stiff))
    parse_scenario(_data(rope=stiff, mission={"dt": 0.05}))


def test_type_pass_handles_dataclass_tables() -> None:
    """Booleans, strings and floats-for-ints are refused in a dataclass table as in a model."""
    from dataclasses import dataclass

    from hqp_caging.app.scenario import strict_numbers

    @dataclass(frozen=True)
    class Table:
        gain: float = 1.0
        ticks: int = 3
        limit: float | None = None

    strict_numbers({"gain": 2, "ticks": 4, "limit": 0.5}, Table, "t")
    for bad, field in (
        ({"gain": True}, "t.gain"),
        ({"gain": "2"}, "t.gain"),
        ({"ticks": 4.0}, "t.ticks"),
        ({"limit": False}, "t.limit"),
    ):
        with pytest.raises(ConfigError) as info:
            strict_numbers(bad, Table, "t")
        assert info.value.field == field


def test_warnings_name_the_field() -> None:
    """The default scenario warns of nothing; a strong current, a short mission, a late link
    each warn once, naming the field; none of them is an error."""
    from hqp_caging.app.scenario import scenario_warnings

    assert scenario_warnings(default_scenario()) == []
    for tables, field in (
        ({"environment": {"current": [0.9, 0.0]}}, "environment.current"),
        ({"mission": {"duration_s": 20.0}}, "mission.duration_s"),
        ({"link": {"jitter_s": 1.8}}, "link.jitter_s"),
        ({"sensors": {"gps_noise_m": 12.0}}, "sensors.gps_noise_m"),
    ):
        warnings = scenario_warnings(parse_scenario(_data(**tables)))
        assert [w.field for w in warnings] == [field], warnings


def test_the_lightest_rope_the_loader_accepts_runs() -> None:
    """Just above the implicit step's mass bound the rope steps; just below, the file is refused.

    The bound scales with dt^2 EA / l0: a stiffer rope needs heavier nodes.
    """
    from hqp_caging.app.runner import run_mission

    base = default_scenario().model_dump(exclude_unset=True)

    def with_rope(mu: float, stiffness: float = 1e4) -> dict[str, object]:
        return {
            **base,
            "rope": {"mass_per_length_kg_m": mu, "axial_stiffness_n": stiffness},
            "mission": {"duration_s": 3.0},
        }

    with pytest.raises(ConfigError) as info:
        parse_scenario(with_rope(1e-7))
    assert info.value.field == "rope.mass_per_length_kg_m"
    lightest = float(str(info.value).split("at least ")[1].split(" kg/m")[0])
    scn = parse_scenario(with_rope(1.01 * lightest))
    assert not run_mission(scn, progress=None).diverged
    with pytest.raises(ConfigError) as stiffer:
        parse_scenario(with_rope(1.01 * lightest, stiffness=2e4))
    assert stiffer.value.field == "rope.mass_per_length_kg_m"


def test_an_obstacle_between_the_boats_is_named() -> None:
    """A buoy on the formation's start (clear of both hulls) names the obstacle, not the target.

    Before, the error was ``target: no flyable approach path: start within -3.00 m of
    obstacle 0``: the file's mistake is the obstacle.
    """
    base = default_scenario().model_dump(exclude_unset=True)
    with pytest.raises(ConfigError, match="covers the formation start") as info:
        parse_scenario({**base, "obstacles": [{"x": 0.0, "y": 0.0, "radius_m": 3.0}]})
    assert info.value.field == "obstacles[0]"
