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
    with pytest.raises(ConfigError, match="scenario: cannot read file"):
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
