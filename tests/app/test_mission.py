"""The caging mission end to end in the simulator (default scenario, faults, outputs)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from hqp_caging.app.cli import main
from hqp_caging.app.report import (
    FIGURES,
    FigureWorker,
    mission_series,
    write_figures,
    write_outputs,
)
from hqp_caging.app.results import MissionResult
from hqp_caging.app.runner import run_mission
from hqp_caging.app.scenario import Scenario, default_scenario, parse_scenario
from hqp_caging.errors import OutputError
from hqp_caging.mission.records import TICK_COLUMNS

SUMMARY_KEYS = {
    "controller",
    "solver",
    "success",
    "captured",
    "delivered",
    "lost",
    "duration_s",
    "final_goal_distance_m",
    "min_distance_m",
    "max_distance_m",
    "crossed",
    "max_speed_mps",
    "max_backward_speed_mps",
    "max_sog_mps",
    "transitions",
    "tick_us",
    "wall_s",
    "realtime_factor",
}


@pytest.fixture(scope="module", params=["hqp", "nsb"])
def run(request: pytest.FixtureRequest) -> MissionResult:
    return run_mission(default_scenario(), controller=request.param, seed=0, progress=None)


@pytest.fixture(scope="module", params=["hqp", "nsb"])
def point_run(request: pytest.FixtureRequest) -> MissionResult:
    """The default mission with the paper's point guidance."""
    scn = default_scenario()
    scn = scn.model_copy(update={"guidance": scn.guidance.model_copy(update={"mode": "point"})})
    return run_mission(scn, controller=request.param, seed=0, progress=None)


def test_default_mission_succeeds(run: MissionResult) -> None:
    """Both controllers capture and deliver on the Echo Park Lake scenario, no crossing."""
    s = run.summary
    assert set(s.to_dict()) >= SUMMARY_KEYS
    assert s.success is True
    assert s.captured and s.delivered and not s.lost
    assert not s.crossed
    assert s.stop_reason == "both vessels done"
    phases = [t.state for t in s.transitions if t.vessel == "port"]
    assert phases == ["APPROACH", "OVERTAKE", "TRANSPORT", "RELEASE", "DONE"]


def test_paper_pattern_in_the_time_series(point_run: MissionResult) -> None:
    """Point guidance (the paper's): orientation error settles well before the barycenter
    error; the barycenter error steps up at the OVERTAKE and TRANSPORT switches; the distance
    stays within 8-20 m."""
    run = point_run
    ser = mission_series(run)
    t = ser["t"]
    tr = {r.state: r.t for r in run.transitions if r.vessel == "port"}
    approach = (t >= tr["APPROACH"]) & (t < tr["OVERTAKE"])
    orient_ok = t[approach & (np.abs(ser["orientation_error"]) < 10.0)][0]
    assert orient_ok < 0.5 * (tr["OVERTAKE"] - tr["APPROACH"]) + tr["APPROACH"]
    for phase in ("OVERTAKE", "TRANSPORT"):
        k = int(np.searchsorted(t, tr[phase]))
        assert ser["barycenter_error"][k + 2] > ser["barycenter_error"][k - 2] + 4.0
    moving = (t >= tr["APPROACH"]) & (t < tr["RELEASE"])
    inside = (ser["distance"][moving] >= 8.0) & (ser["distance"][moving] <= 20.0)
    assert inside.mean() > 0.95


def test_vessels_switch_together(run: MissionResult) -> None:
    """Both vessels enter each phase within one link period (0.5 s at 2 Hz) of each other."""
    assert run.summary.max_switch_gap_s <= 1.0 / run.scenario.link.rate_hz


def test_hqp_keeps_hard_bounds() -> None:
    """HQP: commanded speed <= 1.5 m/s and no backward motion in TRANSPORT (<= 0.05 m/s)."""
    s = run_mission(default_scenario(), controller="hqp", seed=3, progress=None).summary
    assert s.max_speed_mps <= 1.5 + 1e-6
    assert s.max_backward_speed_mps <= 0.05
    assert s.success


def silent_scenario() -> Scenario:
    d = default_scenario().model_dump()
    d["origin"] = {"lat": d["origin"][0], "lon": d["origin"][1]}
    d["link"]["silence_after_s"] = 40.0
    d["link"]["silent_vessel"] = "starboard"
    return parse_scenario(d, "silent-starboard")


def test_silent_peer_makes_the_other_hold_and_the_mission_report_it() -> None:
    """The starboard radio dies at 40 s: the port vessel holds, the run stops and says why."""
    res = run_mission(silent_scenario(), controller="hqp", seed=0, progress=None)
    s = res.summary
    assert not s.success
    assert "port lost its peer" in s.stop_reason
    holds = [t for t in s.transitions if t.state == "HOLD"]
    assert holds
    assert holds[0].vessel == "port"
    assert 40.0 < holds[0].t < 40.0 + res.scenario.supervisor.peer_timeout_s + 2.0
    # while holding, the port vessel's commands are slow returns to its hold point
    held = [r for r in res.ticks if r.vessel == "port" and r.phase == "HOLD"]
    assert max(r.cmd_speed for r in held) <= 0.5 * 1.5 + 1e-9


def test_write_figures_draws_only_the_named_ones(run: MissionResult, tmp_path: Path) -> None:
    """``only`` selects figures by file name, returned in the order of FIGURES."""
    paths = write_figures(run, tmp_path, only=("distance.png", "paths.png"))
    assert [p.name for p in paths] == ["paths.png", "distance.png"]
    assert sorted(f.name for f in tmp_path.iterdir()) == ["distance.png", "paths.png"]
    with pytest.raises(OutputError, match="unknown figures"):
        write_figures(run, tmp_path, only=("paths",))


def test_figure_child_ends_when_its_parent_goes_silent() -> None:
    """A parent that closes its end without a word (as a killed one does) lets the child end."""
    worker = FigureWorker()
    assert worker._conn is not None  # fork is available on every platform the tests run on
    worker._conn.close()
    worker._proc.join(timeout=60.0)
    assert worker._proc.exitcode == 0


def test_outputs_are_written_and_readable(run: MissionResult, tmp_path: Path) -> None:
    """summary.json, timeseries.csv, the four figures and an MCAP log with boat fixes."""
    files = write_outputs(run, tmp_path)
    names = {f.name for f in files}
    assert {"summary.json", "timeseries.csv", "log.mcap", *FIGURES} <= names
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["success"] is True
    with (tmp_path / "log.mcap").open("rb") as fh:
        topics = [ch.topic for _, ch, _ in make_reader(fh).iter_messages()]
    assert topics.count("/port/fix") > 100
    assert "/mission/transitions" in topics
    lines = (tmp_path / "timeseries.csv").read_text().splitlines()
    assert len(lines) == len(run.ticks) + 1
    assert lines[0].split(",") == list(TICK_COLUMNS)
    # summary.json is the typed summary's dict, transitions included
    assert list(summary) == list(run.summary.to_dict())
    assert summary["transitions"] == [tr.as_dict() for tr in run.transitions]
    assert run.summary.link is not None and summary["link"]["sent"] == run.summary.link.sent


def test_tick_and_merge_times_are_both_reported(run: MissionResult) -> None:
    """tick_us times the supervisor + merger tick, merge_us the merge alone: both are
    medians of positive times, and a merge is part of its tick."""
    s = run.summary
    merges = [r.merge_us for r in run.ticks if math.isfinite(r.merge_us)]
    assert merges and s.merge_us == pytest.approx(float(np.median(merges)))
    assert 0.0 < s.merge_us < s.tick_us


def test_cli_run_writes_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`hqp-caging run --controller nsb --out DIR` exits 0 and writes summary.json."""
    code = main(["run", "--controller", "nsb", "--seed", "2", "--out", str(tmp_path)])
    assert code == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["controller"] == "nsb"
    assert "success=" in capsys.readouterr().out


def test_nan_estimate_gives_a_safe_stop_not_an_exception() -> None:
    """An agent whose estimate turns NaN mid-mission commands zero velocity and logs why."""
    from hqp_caging.control.nsb import NSBMerger
    from hqp_caging.interfaces.estimate import StateEstimate
    from hqp_caging.interfaces.peer import PeerMessage
    from hqp_caging.interfaces.phase import Phase
    from hqp_caging.mission.agent import Agent
    from hqp_caging.mission.supervisor import Supervisor

    est = {"x": -5.0}
    commands: list[tuple[float, float, float]] = []
    sent: list[PeerMessage] = []

    def estimate() -> StateEstimate:
        return StateEstimate(0.0, est["x"], 0.0, math.pi / 2, 0, 0, 0, 0.1, 0.1, False)

    agent = Agent(
        "port",
        estimate=estimate,
        command=lambda t, vx, vy: commands.append((t, vx, vy)),
        send=lambda t, m: sent.append(m),
        supervisor=Supervisor(role="port", goal=(0.0, 80.0)),
        merger=NSBMerger(),
        target=(0.0, 40.0),
    )
    peer = PeerMessage("starboard", 1, 0.0, (5.0, 0.0), (0.0, 0.0), math.pi / 2, Phase.INIT, True)
    agent.receive([peer], 0.0)
    agent.tick(0.0)
    agent.tick(1.0)
    assert agent.supervisor.phase is Phase.APPROACH
    assert math.hypot(commands[-1][1], commands[-1][2]) > 0.1
    est["x"] = math.nan
    agent.tick(2.0)
    assert commands[-1][1:] == (0.0, 0.0)
    assert agent.ticks[-1].note == "belief not used: own.position is not finite; stop"
    assert agent.supervisor.phase is Phase.APPROACH  # the phase stays
    assert sent  # the phase change was announced to the peer
