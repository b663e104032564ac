import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from hqp_caging.app.campaign.campaign import run_campaign
from hqp_caging.app.campaign.compare import CompareOptions, compare
from hqp_caging.app.campaign.executor import LocalPoolExecutor
from hqp_caging.app.campaign.runner import RunSpec
from hqp_caging.app.campaign.store import COLUMNS, IDENTITY_COLUMNS, ResultStore, identity_digest
from tests.app.campaign.conftest import SHORT_S

ROOT = Path(__file__).resolve().parents[2]


def _opts(out: Path, **kw: object) -> CompareOptions:
    base: dict[str, object] = {
        "generator": "robustness",
        "count": 5,
        "generator_seed": 3,
        "duration_s": SHORT_S,
        "out": out,
        "workers": 1,
        "figures": False,
    }
    base.update(kw)
    return CompareOptions(**base)  # type: ignore[arg-type]


def test_rerun_with_the_same_seeds_gives_an_identical_table(tmp_path: Path) -> None:
    """Two fresh campaigns with the same seeds: equal identity columns, equal digest."""
    a = compare(_opts(tmp_path / "a", workers=2), progress=None, log=None)
    b = compare(_opts(tmp_path / "b", workers=2), progress=None, log=None)
    assert len(a.table) == 10
    assert a.digest == b.digest
    cols = list(IDENTITY_COLUMNS)
    pd.testing.assert_frame_equal(a.table[cols], b.table[cols])
    on_disk = pd.read_parquet(tmp_path / "a" / "results.parquet")
    assert list(on_disk.columns) == list(COLUMNS)
    assert identity_digest(on_disk) == a.digest
    csv = pd.read_csv(tmp_path / "a" / "results.csv")
    assert len(csv) == 10 and list(csv.columns) == list(COLUMNS)
    assert a.report is not None and a.report.exists()


def _session_members(sid: int) -> list[int]:
    """Live (not zombie) processes of session ``sid``, from /proc."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[3]) == sid and fields[0] != "Z":  # fields: state ppid pgrp session
            out.append(int(entry.name))
    return out


def _leftovers(sid: int, within_s: float) -> list[int]:
    """Processes of session ``sid`` still alive after ``within_s`` seconds."""
    deadline = time.monotonic() + within_s
    while (left := _session_members(sid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


def test_resume_after_a_killed_campaign_skips_finished_runs(tmp_path: Path) -> None:
    """Kill a compare process mid-way: its pool exits; resuming runs only the rest; same table."""
    out = tmp_path / "killed"
    cmd = [
        sys.executable, "-m", "hqp_caging", "compare", "--generator", "robustness",
        "--count", "5", "--generator-seed", "3", "--duration", str(SHORT_S),
        "--workers", "1", "--no-figures", "--out", str(out),
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its pool processes share the session id proc.pid
    )
    journal = out / "runs.jsonl"
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        if journal.exists() and len(journal.read_text().splitlines()) >= 3:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)  # as a crash or a lost machine would
    proc.wait()
    assert _leftovers(proc.pid, within_s=10.0) == []  # no orphaned pool process lingers
    with journal.open("a") as fh:
        fh.write('{"row": {"run_key": "cut sh')  # a line cut short by the kill
    done_before = ResultStore(out).finished()
    assert 3 <= len(done_before) < 10
    resumed = compare(_opts(out), progress=None, log=None)
    assert resumed.stats.skipped == len(done_before)
    assert resumed.stats.executed == 10 - len(done_before)
    fresh = compare(_opts(tmp_path / "fresh"), progress=None, log=None)
    assert resumed.digest == fresh.digest
    assert len(resumed.table) == 10 and resumed.table["run_key"].is_unique


def test_partial_campaign_then_resume_runs_each_run_once(
    short_specs: list[RunSpec], tmp_path: Path
) -> None:
    """A campaign stopped after 3 runs resumes with the other 5; nothing is run twice."""
    store = ResultStore(tmp_path)
    with LocalPoolExecutor(workers=1) as ex:
        first = run_campaign(short_specs, ex, store, 60.0, progress=None, limit=3)
        assert (first.executed, first.skipped) == (3, 0)
        store = ResultStore(tmp_path)  # a new session reads the journal
        assert store.has_results() and len(store.finished()) == 3
        second = run_campaign(short_specs, ex, store, 60.0, progress=None)
    assert (second.executed, second.skipped) == (5, 3)
    lines = (tmp_path / "runs.jsonl").read_text().splitlines()
    keys = [json.loads(x)["row"]["run_key"] for x in lines]
    assert len(keys) == 8 and len(set(keys)) == 8
    assert set(keys) == {s.key for s in short_specs}


def test_results_table_alone_is_enough_to_resume(tmp_path: Path) -> None:
    """A directory with results.parquet but no journal: its runs count as finished."""
    a = compare(_opts(tmp_path, count=2), progress=None, log=None)
    (tmp_path / "runs.jsonl").unlink()
    again = compare(_opts(tmp_path, count=2, resume=True), progress=None, log=None)
    assert again.stats.executed == 0 and again.stats.skipped == 4
    assert again.digest == a.digest


def test_fresh_discards_earlier_results(tmp_path: Path) -> None:
    """--fresh runs everything again."""
    compare(_opts(tmp_path, count=1), progress=None, log=None)
    again = compare(_opts(tmp_path, count=1, fresh=True), progress=None, log=None)
    assert again.stats.executed == 2 and again.stats.skipped == 0


@pytest.mark.parametrize("bad", ["not json\n", '{"row": {}}\n'])
def test_unreadable_journal_lines_are_skipped(tmp_path: Path, bad: str) -> None:
    """A damaged journal line is skipped (and counted), the rest is read."""
    good = {"row": {"run_key": "k1", "status": "ok"}, "path": None}
    (tmp_path / "runs.jsonl").write_text(json.dumps(good) + "\n" + bad)
    store = ResultStore(tmp_path)
    assert store.finished() == {"k1"}
    assert store.skipped_lines == 1
