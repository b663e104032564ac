"""Software in the loop: the MAVLink vehicle simulator and two boat nodes as three processes.

They talk only over UDP on 127.0.0.1 (ephemeral ports); every process is
stopped at the end, whatever happens (see :func:`boats.rehearse.rehearse`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from boats.rehearse import RehearsalOptions, parse_kill, rehearse
from hqp_caging.app.logio import read_lines, read_mcap
from hqp_caging.app.report import FIGURES
from hqp_caging.errors import ConfigError
from tests.scenario_text import scenario_toml

pytest.importorskip("pymavlink")


#: Rejections that depend on the pacing, not on the datagrams: at a speed-up of
#: K a node busy for t seconds of wall time holds its peer's datagrams K t
#: seconds of mission time, so a rare one reads as stale (counted, rejected).
TIMING_REJECTS = ("stale", "future")

#: The rehearsals' speed-up. Every wall-clock stall of a node (a busy host, a
#: plan) is SPEEDUP times longer in vehicle time, against vehicle-time bounds
#: (the autopilot's 3 s guided and 5 s GCS timeouts, the 2 s link freshness):
#: at 20x a shared two-core host stalled a node past the GCS failsafe; 10x is
#: the speed-up the documented rehearsal runs use.
SPEEDUP = 10.0


def _all_zero(counts: dict[str, int]) -> bool:
    return all(v == 0 for v in counts.values())


def _link_clean(link: dict[str, object]) -> bool:
    """No datagram rejected for what it held; at most 1 % rejected for its timing."""
    rejected = link["rejected"]
    accepted = link["accepted"]
    assert isinstance(rejected, dict) and isinstance(accepted, int)
    integrity = {k: v for k, v in rejected.items() if k not in TIMING_REJECTS}
    timing = sum(rejected.get(k, 0) for k in TIMING_REJECTS)
    return _all_zero(integrity) and timing <= 0.01 * accepted


#: The built-in scenario, with the run capped at 250 s (a normal run takes 110-280 s).
SCENARIO = scenario_toml(extra="[mission]\nduration_s = 250.0\n")


@pytest.mark.filterwarnings("ignore:No artists with labels")
def test_rehearsal_runs_the_mission(tmp_path: Path) -> None:
    """The default mission (rope, object) over MAVLink and UDP: nodes in step, capture, clean exit,
    into a directory that holds a previous run's node records.

    Whether the formation also delivers without crossing varies from run to
    run with the timing (see docs/boats.md); the plumbing must not.
    """
    scenario = tmp_path / "echo.toml"
    scenario.write_text(SCENARIO)
    # a previous rehearsal's records in the same directory must not read as this run's
    for role in ("port", "starboard"):
        (tmp_path / "out" / role).mkdir(parents=True)
        (tmp_path / "out" / role / "node.json").write_text('{"stale": true}')
    res = rehearse(scenario, tmp_path / "out", RehearsalOptions(speedup=SPEEDUP, timeout_s=240.0))
    s = res.summary
    assert res.exit_codes == {"vehicle_sim": 0, "port": 0, "starboard": 0}
    assert s.captured, s.stop_reason
    assert s.stop_reason in (
        "both vessels done",
        "port: time limit reached; starboard: time limit reached",
    )
    assert s.max_switch_gap_s <= 2.0 or any(
        tr.state in ("EMERGENCY", "HOLD") for tr in s.transitions
    )
    assert s.max_speed_mps <= 1.5 + 1e-9
    r = s.rehearsal
    assert r is not None
    assert r["network"] == "UDP on 127.0.0.1 only"
    for role in ("port", "starboard"):
        node = r["nodes"][role]
        assert node["link"]["accepted"] > 100 and _link_clean(node["link"])
        assert node["safety"] is None
        assert node["health"]["rejected"] == 0  # every MAVLink message was validly signed
        assert r["mavlink"][role]["address"][0] == "127.0.0.1"
        assert r["mavlink"][role]["stats"].get("bad_signature", 0) == 0
    # paced, never ahead of the requested speed-up (how close it gets depends on the load)
    assert 0.0 < r["achieved_speedup"] <= SPEEDUP * 1.05
    # rope and object in the vehicle simulator; the object's fixes reach both nodes
    assert "rope" in res.mission.truth and "rope_nodes" in res.mission.truth
    assert s.object is not None and s.object.max_rope_tension_n > 0.0
    assert any(e["event"] == "captured" for e in s.object.capture_events), s.object
    for role in ("port", "starboard"):
        assert r["nodes"][role]["target_reports"] >= 0.8 * s.duration_s  # 1 Hz reports
    written = {f.name for f in res.files}
    assert {"summary.json", "timeseries.csv", "log.mcap", *FIGURES} <= written
    on_disk = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert on_disk["captured"] is True and on_disk["controller"] == "hqp"
    for role in ("port", "starboard"):  # each node logged like the simulator
        assert (tmp_path / "out" / role / "summary.json").exists()
        assert (tmp_path / "out" / role / "log.mcap").exists()
    # planned guidance: each node's paths reach its own log and the merged result
    assert s.replans is not None
    planned = {(vessel, r.phase.name) for vessel, r in res.mission.plans if r.points}
    assert {("port", "APPROACH"), ("starboard", "APPROACH")} <= planned
    assert {("port", "TRANSPORT"), ("starboard", "TRANSPORT")} <= planned
    for role in ("port", "starboard"):
        msgs, _ = read_mcap(tmp_path / "out" / role / "log.mcap")
        logged = [json.loads(m.data) for m in msgs if m.topic == "/guidance/plan"]
        assert logged and {m["vessel"] for m in logged} == {role}
        lines = read_lines(tmp_path / "out" / role / "node.jsonl")
        assert len([r for r in lines if r["type"] == "plan"]) == len(logged)


@pytest.mark.filterwarnings("ignore:No artists with labels")
def test_killed_node_makes_the_peer_hold_and_stop(tmp_path: Path) -> None:
    """SIGKILL the starboard node: the port node holds and stops its boat; both stop; reported."""
    res = rehearse(
        None,
        tmp_path,
        RehearsalOptions(speedup=SPEEDUP, kill=("starboard", 30.0), timeout_s=240.0),
    )
    s = res.summary
    assert res.exit_codes["starboard"] == -9 and res.exit_codes["port"] == 0
    assert s.success is False
    assert "starboard: killed at vehicle time" in s.stop_reason
    assert "port lost its peer" in s.stop_reason
    assert "held position for 30 s" in s.stop_reason
    assert s.rehearsal is not None
    killed_at = s.rehearsal["killed"]["starboard"]
    hold = [tr for tr in s.transitions if tr.vessel == "port" and tr.state == "HOLD"]
    assert hold and killed_at < hold[0].t < killed_at + 10.0  # peer_timeout_s = 5 s
    events = s.rehearsal["vehicle_events"]
    stbd = [e["text"] for e in events if e["vehicle"] == "starboard" and e["t"] > killed_at]
    assert any("Guided: target timeout" in x for x in stbd)  # its autopilot stopped it
    port = [e["text"] for e in events if e["vehicle"] == "port"]
    assert "Mode HOLD" in port and "Disarming motors" in port  # the node stopped its boat
    with np.load(tmp_path / "vehicles" / "vehicles.npz") as npz:
        for role in ("port", "starboard"):
            end = npz[role][-1]
            assert abs(end[7]) < 0.05 and abs(end[8]) < 0.05  # both motors off


def test_parse_kill() -> None:
    """``ROLE@T`` parses; anything else names the option."""
    assert parse_kill("port@12.5") == ("port", 12.5)
    with pytest.raises(ConfigError, match="--kill"):
        parse_kill("bow@3")
