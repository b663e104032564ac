"""Outputs are complete or absent: staging, kills, failures, divergence.

``hqp-caging run`` writes into a hidden staging directory beside ``--out``
and renames it into place at the end. Whatever stops it (SIGKILL at start-up,
in the mission, while writing; an error; a diverging simulation), no
directory is left that reads as a finished run, and an older run's results
in the same ``--out`` never survive to look current.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hqp_caging.app import cli
from hqp_caging.app.outdir import StagedOutput, check_run_dir
from hqp_caging.errors import ConfigError, StateError

ROOT = Path(__file__).resolve().parents[2]

#: The built-in geometry, 90 s: long enough to be killed in the middle.
MISSION = """\
[port]
x = -5.0
y = 0.0
[starboard]
x = 5.0
y = 0.0
[target]
x = 8.0
y = 40.0
[goal]
x = 40.0
y = 75.0
[mission]
duration_s = 90.0
"""


#: ``hqp-caging run scn.toml --controller nsb`` in a new interpreter.
RUN = (sys.executable, "-m", "hqp_caging", "run", "scn.toml", "--controller", "nsb")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _summaries(root: Path) -> dict[Path, dict[str, Any]]:
    """Every ``summary.json`` under ``root``, hidden directories included."""
    return {p: json.loads(p.read_text()) for p in root.rglob("summary.json")}


def _finished(root: Path) -> list[Path]:
    """Directories under ``root`` whose summary reads as a finished run."""
    return [p.parent for p, s in _summaries(root).items() if s.get("complete") is not False]


def _old_run(out: Path) -> None:
    """A finished earlier run in ``out``."""
    out.mkdir()
    (out / "summary.json").write_text(json.dumps({"success": True, "scenario": "old"}))
    (out / "timeseries.csv").write_text("t\n0\n")


def _spawn(cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*RUN, "--out", "out"],
        cwd=cwd,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )


def _wait_for(pred: Any, proc: subprocess.Popen[str], what: str, limit_s: float = 300.0) -> None:
    t_end = time.monotonic() + limit_s
    while not pred():
        assert proc.poll() is None, f"the run ended before {what}"
        assert time.monotonic() < t_end, f"no {what} within {limit_s} s"
        time.sleep(0.005)


def _started(proc: subprocess.Popen[str]) -> bool:
    assert proc.stdout is not None
    return proc.stdout.readline().startswith("hqp-caging run:")


def _kill(proc: subprocess.Popen[str]) -> None:
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    assert proc.returncode == -signal.SIGKILL


def _staging(cwd: Path) -> list[Path]:
    return sorted(cwd.glob(".out.*.partial"))


@pytest.mark.filterwarnings("ignore:No artists with labels")
def test_sigkill_never_leaves_a_run_that_reads_finished(tmp_path: Path) -> None:
    """SIGKILL at start-up, after the start line, mid-mission and while writing; then a full run.

    After each kill nothing under the directory reads as a finished run
    (every ``summary.json`` says ``"complete": false``), and the older run
    that was in ``--out`` is gone; the uninterrupted run ends complete and
    clears the earlier runs' staging directories.
    """
    (tmp_path / "scn.toml").write_text(MISSION)
    out = tmp_path / "out"

    # 1. at start-up (the interpreter is still loading): nothing at all is left
    proc = _spawn(tmp_path)
    _kill(proc)
    assert not out.exists() and not _staging(tmp_path)

    # 2. right after the start line (staging made, the older run removed)
    _old_run(out)
    proc = _spawn(tmp_path)
    _wait_for(lambda: _started(proc), proc, "start line")
    _kill(proc)
    assert not out.exists()
    assert _staging(tmp_path) and not _finished(tmp_path)

    # 3. in the middle of the mission (its log streaming, before any output file)
    _old_run(out)
    before = set(_staging(tmp_path))
    proc = _spawn(tmp_path)
    _wait_for(lambda: _started(proc), proc, "start line")

    def flying() -> list[Path]:
        return [
            p
            for p in set(_staging(tmp_path)) - before
            if (p / "log.mcap").exists() and not (p / "timeseries.csv").exists()
        ]

    _wait_for(flying, proc, "the mission's streamed log")
    new = flying()
    _kill(proc)
    assert new and not out.exists() and not _finished(tmp_path)

    # 4. while writing the results (the time series is there, the summary not yet)
    before = set(_staging(tmp_path))
    proc = _spawn(tmp_path)

    def writing() -> bool:
        return any((p / "timeseries.csv").exists() for p in set(_staging(tmp_path)) - before)

    _wait_for(writing, proc, "output files")
    _kill(proc)
    assert not out.exists() and not _finished(tmp_path)
    for path, summary in _summaries(tmp_path).items():
        assert summary["complete"] is False and "did not finish" in summary["reason"], path

    # 5. uninterrupted: complete, in place, and the killed runs' staging is cleared
    done = subprocess.run(
        [*RUN, "--out", "out"],
        cwd=tmp_path,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert _finished(tmp_path) == [out]
    assert (out / "log.mcap").is_file() and (out / "paths.png").is_file()
    assert not _staging(tmp_path)
    assert oct(out.stat().st_mode & 0o777) == oct(0o777 & ~_umask())


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def test_failed_run_is_marked_incomplete_and_replaces_the_older_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """An error in the mission: exit 2, one line, ``--out`` holds ``complete: false`` + reason."""
    import hqp_caging.app.runner as runner

    def broken(*args: object, **kwargs: object) -> None:
        raise StateError("port.estimate", math.nan, "simulated failure")

    monkeypatch.setattr(runner, "run_mission", broken)
    out = tmp_path / "out"
    _old_run(out)
    code = cli.main(["run", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "simulated failure" in err[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and "simulated failure" in summary["reason"]
    assert not (out / "timeseries.csv").exists()  # the older run's files are gone
    assert not list(tmp_path.glob(".out.*"))


class _NanCurrent:
    """A current that turns to NaN at ``t_bad`` [s] (a diverging simulation)."""

    def __init__(self, t_bad: float) -> None:
        self.t_bad = t_bad

    def sample(self, t: float, x: float, y: float) -> tuple[float, float, float, float]:
        v = math.nan if t >= self.t_bad else 0.0
        return (v, v, 0.0, 0.0)

    def advance(self, t: float, h: float) -> None:
        pass


@pytest.mark.parametrize("rope", [False, True])
@pytest.mark.filterwarnings("ignore:No artists with labels")
def test_divergence_stops_at_once_and_exits_nonzero(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    rope: bool,
) -> None:
    """A vessel state turning non-finite stops the run within a control period, names it in
    ``stop_reason``, exits 3, and leaves no NaN position or distance in the summary."""
    import hqp_caging.app.runner as runner
    from hqp_caging.sim.environment import ConstantWind, Environment

    monkeypatch.setattr(
        runner,
        "scenario_environment",
        lambda scn, seed: Environment(current=_NanCurrent(20.0), wind=ConstantWind()),
    )
    scn = tmp_path / "scn.toml"
    scn.write_text(MISSION + f"[rope]\nenabled = {'true' if rope else 'false'}\n")
    out = tmp_path / "out"
    code = cli.main(["run", str(scn), "--controller", "nsb", "--out", str(out)])
    err = capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert code == cli.EXIT_DIVERGED, err
    assert summary["stop_reason"].startswith("diverged at t = 2")
    assert 20.0 <= summary["duration_s"] <= 20.0 + 1.0
    for key in ("final_goal_distance_m", "min_distance_m", "max_distance_m", "max_sog_mps"):
        assert summary[key] is not None and math.isfinite(summary[key]), key
    if rope:
        assert summary["object_final_goal_distance_m"] is not None


def test_staged_output_refuses_what_it_must_not_replace(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A directory with foreign files, the current directory, a symlink, a file: refused, intact."""
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    monkeypatch.chdir(tmp_path)
    link = tmp_path / "link"
    link.symlink_to(foreign)
    (tmp_path / "afile").write_text("x")
    for path in (foreign, tmp_path, link, tmp_path / "afile", tmp_path / "afile" / "sub"):
        with pytest.raises(ConfigError) as info:
            check_run_dir(path, "--out")
        assert info.value.field == "--out"
    assert (foreign / "notes.txt").read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "link", "mine"]


def test_staged_output_commit_and_fail(tmp_path: Path) -> None:
    """Prepare marks the staging incomplete and removes the older run; commit puts it in place;
    fail marks the reason; parents are created only when the run starts."""
    out = tmp_path / "a" / "b" / "out"
    staged = StagedOutput.prepare(out)
    assert json.loads((staged.path / "summary.json").read_text())["complete"] is False
    assert staged.path.parent == out.parent and staged.path.name.startswith(".out.")
    (staged.path / "summary.json").write_text('{"success": true}')
    staged.commit()
    assert json.loads((out / "summary.json").read_text()) == {"success": True}
    again = StagedOutput.prepare(out)
    assert not out.exists()  # the older run is gone as soon as a new one starts
    again.fail("boom\nsecond line")
    summary = json.loads((out / "summary.json").read_text())
    assert summary == summary | {"complete": False, "reason": "boom second line"}
    assert [p.name for p in out.parent.iterdir()] == ["out"]
