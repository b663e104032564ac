"""Crash-safe outputs: MCAP written as it goes, line logs, atomic files, `hqp-caging run` killed."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hqp_caging.app.logio import (
    LineLog,
    McapStream,
    read_lines,
    read_mcap,
    write_json_atomic,
)
from hqp_caging.app.mcaplog import LOG_EPOCH_S, MissionLog, write_mcap
from hqp_caging.app.runner import run_mission
from hqp_caging.app.scenario import default_scenario, load_scenario
from tests.scenario_text import scenario_toml

ROOT = Path(__file__).resolve().parents[2]


def _stream(path: Path, clock: list[float], n: int) -> McapStream:
    s = McapStream(path, chunk_size=1 << 20, flush_s=1.0, clock=lambda: clock[0])
    schema = s.register_schema("x", "jsonschema", b'{"type":"object"}')
    ch = s.register_channel("/x", "json", schema)
    for i in range(n):
        s.add(ch, i, json.dumps({"i": i}).encode())
        clock[0] += 0.1  # ten messages a second
    return s


def test_mcap_stream_is_on_disk_within_a_second_and_readable_when_cut_anywhere(
    tmp_path: Path,
) -> None:
    """Messages reach the file within flush_s (no close); a copy cut at any byte reads back
    with the standard reader, up to its last complete chunk, and never yields a wrong message."""
    path = tmp_path / "a.mcap"
    clock = [0.0]
    s = _stream(path, clock, 35)  # 3.5 s of messages, never closed
    got, complete = read_mcap(path)
    assert not complete
    assert [json.loads(m.data)["i"] for m in got] == list(range(len(got)))
    assert len(got) >= 30  # all but the last second's
    s.close()
    data = path.read_bytes()
    full, complete = read_mcap(path)
    assert complete and len(full) == 35
    cut_path = tmp_path / "cut.mcap"
    counts = []
    for cut in range(8, len(data), 7):
        cut_path.write_bytes(data[:cut])
        part, _ = read_mcap(cut_path)
        assert [m.data for m in part] == [m.data for m in full[: len(part)]]
        counts.append(len(part))
    assert counts == sorted(counts) and counts[-1] >= 30


def test_line_log_and_atomic_json(tmp_path: Path) -> None:
    """Each line is on disk once written (NaN as null); a partial last line is dropped; an atomic
    write that fails leaves the old file."""
    log = LineLog(tmp_path / "r.jsonl")
    log.write({"t": 1.0, "x": float("nan")})
    log.write({"t": 2.0, "x": 3.0})
    assert read_lines(tmp_path / "r.jsonl") == [{"t": 1.0, "x": None}, {"t": 2.0, "x": 3.0}]
    with (tmp_path / "r.jsonl").open("a") as fh:
        fh.write('{"t": 3.0, "x"')  # a writer killed mid-line
    assert len(read_lines(tmp_path / "r.jsonl")) == 2
    log.close()
    target = tmp_path / "s.json"
    write_json_atomic(target, {"a": 1})
    with pytest.raises(TypeError):
        write_json_atomic(target, {"a": object()}, default=_refuse)
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []


def _refuse(x: object) -> object:
    raise TypeError(type(x).__name__)


def test_mission_log_fed_a_second_at_a_time_equals_the_one_shot_log(tmp_path: Path) -> None:
    """Feeding the log incrementally (as the runner does) writes the messages write_mcap writes."""
    scn = default_scenario()
    scn = scn.model_copy(update={"mission": scn.mission.model_copy(update={"duration_s": 40.0})})
    res = run_mission(scn, controller="nsb", seed=0, progress=None)
    write_mcap(res, tmp_path / "once.mcap")
    log = MissionLog(tmp_path / "fed.mcap", scn, rope=True)
    t_end = res.truth["port"][-1, 0]
    k = 1.0
    while k <= t_end + 1.0:
        part: dict[str, Any] = {
            name: arr[arr[:, 0] <= k] for name, arr in res.truth.items() if name in _FED
        }
        ticks = [r for r in res.ticks if r.t <= k]
        trs = [r for r in res.transitions if r.t <= k]
        log.feed(part, [ticks], [trs])
        k += 1.0
    log.feed(
        {n: a for n, a in res.truth.items() if n in _FED}, [res.ticks], [res.transitions], True
    )
    log.plans(res.plans)  # as the runner does at the end
    log.close()
    once, _ = read_mcap(tmp_path / "once.mcap")
    fed, _ = read_mcap(tmp_path / "fed.mcap")
    assert sorted((m.topic, m.log_time_ns, m.data) for m in once) == sorted(
        (m.topic, m.log_time_ns, m.data) for m in fed
    )


_FED = ("port", "starboard", "rope", "rope_nodes")

#: A mission that takes long enough to be killed in the middle (a far goal).
#: Far longer than the test's few seconds of wall time (a loop at a few hundred
#: times real time would otherwise end a 600 s mission before the kill).
LONG = scenario_toml(
    target=(0.0, 40.0), goal=(0.0, 2000.0), extra="[mission]\nduration_s = 6000.0\n"
)


def test_run_killed_mid_mission_leaves_a_readable_log(tmp_path: Path) -> None:
    """`hqp-caging run` SIGKILLed mid-mission: log.mcap reads back with the standard reader,
    keeps growing at least once a second until the kill, and holds exactly the messages of
    the same run (up to where it stopped)."""
    scn_path = tmp_path / "long.toml"
    scn_path.write_text(LONG)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "hqp_caging", "run", str(scn_path), "--controller", "nsb"]
    proc = subprocess.Popen([*cmd, "--out", str(out)], env=env, stdout=subprocess.DEVNULL)
    log = out / "log.mcap"
    try:
        deadline = time.monotonic() + 120.0
        while True:  # the run writes into its staging directory beside --out
            logs = list(tmp_path.glob(".out.*.partial/log.mcap"))
            if logs and logs[0].stat().st_size > 20_000:
                log = logs[0]
                break
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        shutil.copy(log, tmp_path / "earlier.mcap")
        time.sleep(1.5)
        assert proc.poll() is None, "the run ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait(10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    earlier, _ = read_mcap(tmp_path / "earlier.mcap")
    got, complete = read_mcap(log)
    assert not complete
    assert len(got) > len(earlier) > 0  # flushed again within 1.5 s
    assert [m.data for m in got[: len(earlier)]] == [m.data for m in earlier]
    t_last = max(m.log_time_ns for m in got) * 1e-9 - LOG_EPOCH_S
    scn = load_scenario(scn_path)
    scn = scn.model_copy(
        update={"mission": scn.mission.model_copy(update={"duration_s": t_last + 3.0})}
    )
    full = run_mission(scn, controller="nsb", seed=0, progress=None)
    write_mcap(full, tmp_path / "full.mcap")
    ref, _ = read_mcap(tmp_path / "full.mcap")

    def key(m: Any) -> tuple[str, int, str]:
        data = json.loads(m.data)
        if isinstance(data, dict):
            data.pop("merge_us", None)  # wall-clock timing
        return m.topic, m.log_time_ns, json.dumps(data, sort_keys=True)

    ref_keys = {key(m) for m in ref}
    assert all(key(m) in ref_keys for m in got)
