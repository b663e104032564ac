"""Scenario's [guidance], [[obstacles]] and [boundary]: validation, exit status, clearance."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hqp_caging.app.builders import build_supervisor
from hqp_caging.app.cli import main
from hqp_caging.app.runner import run_mission
from hqp_caging.app.scenario import (
    default_scenario,
    guidance_setup,
    load_scenario,
    parse_scenario,
    scenario_warnings,
)
from hqp_caging.errors import ConfigError, GuidanceError
from hqp_caging.guidance import Pose, formation_pose
from hqp_caging.guidance.planner import heading_candidates, plan_with
from hqp_caging.mission.supervisor.guided import plan_approach

ROOT = Path(__file__).resolve().parents[2]

BASE = """
[port]
x = -5.0
y = 0.0
[starboard]
x = 5.0
y = 0.0
[target]
x = 0.0
y = 30.0
[goal]
x = 20.0
y = 60.0
"""


#: A lake whose north room, holding the goal, opens through a channel 6 m wide
#: (the formation needs 2 x 9 m).
POCKET = (
    "[boundary]\nvertices = [[-40.0, -30.0], [80.0, -30.0], [80.0, 45.0], [23.0, 45.0], "
    "[23.0, 50.0], [40.0, 50.0], [40.0, 80.0], [0.0, 80.0], [0.0, 50.0], [17.0, 50.0], "
    "[17.0, 45.0], [-40.0, 45.0]]\n"
)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scn.toml"
    path.write_text(BASE + text)
    return path


def test_default_guidance_is_planned_and_point_is_one_switch(tmp_path: Path) -> None:
    """The default scenario flies planned paths; mode = "point" is the paper's."""
    scn = default_scenario()
    assert scn.guidance.mode == "planned"
    assert scn.obstacles == ()
    assert scn.boundary is None
    assert build_supervisor(scn, "port").setup.guidance.planned
    point = load_scenario(write(tmp_path, '[guidance]\nmode = "point"\n'))
    assert not build_supervisor(point, "port").setup.guidance.planned


def test_guidance_table_sets_the_mode_and_parameters(tmp_path: Path) -> None:
    """[guidance] mode and GuidanceConfig keys reach the supervisor's guidance setup."""
    scn = load_scenario(write(tmp_path, '[guidance]\nmode = "planned"\nturning_radius_m = 25.0\n'))
    g = build_supervisor(scn, "starboard").setup.guidance
    assert g.planned
    assert g.config.turning_radius_m == 25.0
    assert g.current == scn.environment.current


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('[guidance]\nmode = "orbit"\n', "guidance.mode"),
        ("[guidance]\nturning_radius_m = -1.0\n", "guidance.turning_radius_m: must be > 0"),
        ("[guidance]\nwobble = 1.0\n", "guidance.wobble"),
        ("[guidance]\nfinal_leg_m = 1e9\n", "guidance.final_leg_m: must be <= 5000 m"),
        (
            "[guidance]\ncruise_speed_mps = 1e300\n",
            "guidance.cruise_speed_mps: must be <= the hull",
        ),
        ("[guidance]\ncheck_step_m = 1e-6\n", "guidance.check_step_m: must be >= 0.01 m"),
        (
            "[guidance]\ntransport_distance_m = 8.0\n",
            "guidance.transport_distance_m: must be > supervisor.collision_bound_m (8.0 m)",
        ),
        (
            "[supervisor]\ncollision_bound_m = 12.0\n",
            "guidance.transport_distance_m: must be > supervisor.collision_bound_m (12.0 m)",
        ),
        ("[guidance]\ntransport_distance_m = 0.0\n", "guidance.transport_distance_m"),
        # the table's parameters are as strict as every other table's numbers and flags
        (
            '[guidance]\ncruise_speed_mps = "0.8"\n',
            "guidance.cruise_speed_mps: must be a number, not str",
        ),
        (
            "[guidance]\ntransport_distance_m = true\n",
            "guidance.transport_distance_m: must be a number, not bool",
        ),
        ("[guidance]\nvia_angles = 12.0\n", "guidance.via_angles: must be an integer"),
        (
            "[guidance]\nreference_governor = 1\n",
            "guidance.reference_governor: must be true or false",
        ),
        ("[guidance]\nsearch_budget = 10\n", "guidance.search_budget: must be >= 1000"),
        (
            "[[obstacles]]\nx = 20.0\ny = 61.0\nradius_m = 2.0\n",
            "obstacles[0]: obstacle covers the goal",
        ),
        (
            "[[obstacles]]\nx = 0.0\ny = 30.0\nradius_m = 1.0\n",
            "obstacles[0]: obstacle covers the target",
        ),
        ("[[obstacles]]\nx = -5.0\ny = 1.0\nradius_m = 2.0\n", "obstacle covers the port start"),
        ("[[obstacles]]\nx = 0.0\ny = -0.5\nradius_m = 0.0\n", "obstacles.0.radius_m"),
        (
            "[boundary]\nvertices = [[-20.0, 10.0], [50.0, 10.0], [50.0, 90.0], [-20.0, 90.0]]\n",
            "boundary.vertices: does not contain the port start",
        ),
        (
            "[boundary]\nvertices = [[-20.0, -10.0], [50.0, -10.0], [50.0, 50.0], [-20.0, 50.0]]\n",
            "boundary.vertices: does not contain the goal",
        ),
        # 6 m past the goal along the default final leg (into the object's free drift,
        # heading 167.5 degrees): the barycenter's end is blocked on every heading tried
        ("[[obstacles]]\nx = 14.1\ny = 61.3\nradius_m = 1.0\n", "goal: goal unreachable"),
        (POCKET, "goal: goal unreachable: no passage 18.0 m wide"),
    ],
)
def test_bad_guidance_input_exits_2_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, needle: str
) -> None:
    """`hqp-caging run BAD.toml` exits with status 2 and one line naming the field."""
    code = main(["run", str(write(tmp_path, text)), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert needle in err


def test_obstacles_are_checked_with_point_guidance_too() -> None:
    """An obstacle on the goal is refused whatever the mode."""
    data = {
        "port": {"x": -5.0, "y": 0.0},
        "starboard": {"x": 5.0, "y": 0.0},
        "target": {"x": 0.0, "y": 30.0},
        "goal": {"x": 20.0, "y": 60.0},
        "obstacles": [{"x": 20.0, "y": 60.0, "radius_m": 1.0}],
    }
    with pytest.raises(ConfigError) as exc:
        parse_scenario(data)
    assert exc.value.field == "obstacles[0]"


def test_shipped_obstacle_scenario_paths_keep_clearance() -> None:
    """scenarios/obstacles.toml, 60 s: every planned path keeps the clearance, inside the shore."""
    scn = load_scenario(ROOT / "scenarios" / "obstacles.toml")
    assert scn.guidance.mode == "planned"
    assert scn.obstacles
    assert scn.boundary is not None
    short = scn.model_copy(update={"mission": scn.mission.model_copy(update={"duration_s": 60.0})})
    result = run_mission(short, controller="nsb", progress=None)
    g = build_supervisor(scn, "port").setup.guidance
    drawn = [r for _, r in result.plans if r.points]
    assert {v for v, _ in result.plans} == {"port", "starboard"}
    assert drawn
    need = g.config.clearance_m - 0.5 * 1.0  # the polyline's spacing
    for rec in drawn:
        pts = np.asarray(rec.points, dtype=float)
        for ob in scn.obstacles:
            gaps = np.hypot(pts[:, 0] - ob.x, pts[:, 1] - ob.y) - ob.radius_m
            assert gaps.min() >= need
        assert g.boundary is not None
        assert g.boundary.contains(pts).all()
    for role in ("port", "starboard"):
        xy = result.truth[role][:, 1:3]
        for ob in scn.obstacles:
            assert np.hypot(xy[:, 0] - ob.x, xy[:, 1] - ob.y).min() > ob.radius_m
    assert isinstance(result.summary.replans, list)
    assert math.isfinite(result.summary.duration_s)
    # both buoys' obstacle tasks in one priority list: every tick merged
    assert not [r.t for r in result.ticks if r.note.startswith("tick failed")]
    assert {n for r in result.ticks for n in r.active.split(",") if n.startswith("obstacle")} <= {
        f"obstacle {i}" for i in range(len(scn.obstacles))
    }


def test_point_guidance_with_obstacles_warns_and_keeps_the_obstacle_tasks() -> None:
    """Point guidance, a buoy in each boat's way: a warning, both tasks engaged, every tick merged.

    Point guidance does not plan around the buoys; the obstacle tasks (the
    merger's safety net) engage, named apart, and hold the boats off the
    buoys' centres (under-actuated boats heading straight at a buoy graze it).
    """
    data = tomllib.loads(BASE)
    data["obstacles"] = [
        {"x": -5.0, "y": 14.0, "radius_m": 1.5},
        {"x": 5.0, "y": 14.0, "radius_m": 1.5},
    ]
    data["mission"] = {"duration_s": 40.0}
    data["guidance"] = {"mode": "point"}
    scn = parse_scenario(data)
    assert scn.guidance.mode == "point"
    assert "guidance.mode" in [w.field for w in scenario_warnings(scn)]
    result = run_mission(scn, controller="hqp", progress=None)
    assert not [r.t for r in result.ticks if r.note.startswith("tick failed")]
    active = {n for r in result.ticks for n in r.active.split(",")}
    assert {"obstacle 0", "obstacle 1"} <= active
    for role in ("port", "starboard"):
        xy = result.truth[role][:, 1:3]
        for ob in scn.obstacles:
            assert np.hypot(xy[:, 0] - ob.x, xy[:, 1] - ob.y).min() > 0.5 * ob.radius_m


def test_goal_reachable_from_another_heading_at_the_target_is_not_refused() -> None:
    """The shipped obstacle scenario loads although its approach heading is a dead end.

    The approach leg, on the bearing target -> goal, points the formation at
    the buoy on that line, too close to turn past at the towing radius and
    the full clearance: no transport path from there keeps it. The goal is
    reachable (from other headings at the target, or with the planner's way
    out past the buoy), so the check must not refuse it.
    """
    scn = load_scenario(ROOT / "scenarios" / "obstacles.toml")
    assert scn.guidance.params.approach_turning_radius_m == 12.0
    g = guidance_setup(scn)
    p = np.array([*scn.local(scn.port), *scn.local(scn.starboard)], dtype=float)
    target, goal = scn.local(scn.target), scn.local(scn.goal)
    h = plan_approach(g, formation_pose(p), target, goal).approach_heading
    past = scn.supervisor.overtake_past_m
    start = Pose(target[0] + past * math.cos(h), target[1] + past * math.sin(h), h)
    found = 0
    for heading in heading_candidates(h, g.config.heading_step_rad, math.pi):
        for leg in (1.0, 0.5, 0.25):
            try:
                plan_with(
                    g.config,
                    start,
                    goal,
                    heading,
                    g.obstacles,
                    g.boundary,
                    final_leg_m=leg * g.config.final_leg_m,
                )
                found += 1
            except GuidanceError:
                pass
    assert found == 0  # from the approach's own heading: no transport at the full clearance


def test_goal_check_tries_the_other_headings_at_the_target(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A transport refused from the approach's heading only does not refuse the goal.

    The planner is replaced by one that refuses every start heading but those
    listed, so the check's own logic is what is tested: refused from every
    heading -> ``goal`` error; accepted from one other heading -> loads.
    """
    import hqp_caging.mission.supervisor.guided as guided

    real = guided.plan_transport
    scn_data = tomllib.loads((ROOT / "scenarios" / "obstacles.toml").read_text())
    allowed: list[float] = []
    tried: list[float] = []

    def fake(g: object, start: Pose, *args: object, **kw: object) -> object:
        tried.append(start.heading)
        if any(abs(start.heading - h) < 1e-9 for h in allowed):
            return real(g, start, *args, **kw)  # type: ignore[arg-type]
        raise GuidanceError(start.as_tuple(), (0.0, 0.0), "blocked (test)")

    monkeypatch.setattr(guided, "plan_transport", fake)
    with pytest.raises(ConfigError) as exc:
        parse_scenario(scn_data)
    assert exc.value.field == "goal"
    assert "goal unreachable from every heading at the target: blocked (test)" in str(exc.value)
    assert len(tried) == len(heading_candidates(0.0, math.pi / 12.0, math.pi))
    allowed.append(tried[5])
    tried.clear()
    parse_scenario(scn_data)
    assert len(tried) == 6


def test_guidance_speed_above_v_max_warns_naming_it() -> None:
    """Possible (the merger's bound clips it) but not what the user meant: one warning each."""
    data = tomllib.loads(BASE)
    data["controller"] = {"v_max": 1.1}
    data["guidance"] = {"boat_speed_mps": 1.2, "approach_speed_mps": 1.0, "cruise_speed_mps": 0.8}
    fields = [w.field for w in scenario_warnings(parse_scenario(data))]
    assert "guidance.boat_speed_mps" in fields
    assert "guidance.cruise_speed_mps" not in fields and "guidance.approach_speed_mps" not in fields


def test_the_short_leg_rule_is_off_unless_a_scenario_sets_it() -> None:
    """``[guidance] short_leg_max_turn_rad``: absent (None, off) by default; a value survives
    the scenario's round trip through its overrides."""
    from hqp_caging.app.campaign.generators import generate

    (plain,) = generate("sweep", 1, 0)
    assert plain.guidance.params.short_leg_max_turn_rad is None
    (ruled,) = generate("sweep", 1, 0, {"guidance": {"short_leg_max_turn_rad": 1.5708}})
    assert ruled.guidance.params.short_leg_max_turn_rad == 1.5708
    assert ruled.guidance.params.short_leg_rule_on_miss is False
