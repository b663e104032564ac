from pathlib import Path

import pandas as pd
import pytest

from hqp_caging.app.cli import main
from tests.app.campaign.conftest import SHORT_S


def _one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("hqp-caging: error: ")
    assert "\n" not in err
    return err


@pytest.mark.parametrize(
    ("extra", "field", "value"),
    [
        (["--metrics", "energy_J,no_such_metric"], "--metrics", "no_such_metric"),
        (["--metrics", "success"], "--metrics", "not a numeric metric"),
        (["--controllers", "nsb,pid"], "--controllers", "pid"),
        (["--controllers", ""], "--controllers", "at least one"),
        (["--solvers", "daqp-hier,gurobo"], "--solvers", "gurobo"),
        (["--generator", "nowhere"], "--generator", "nowhere"),
        (["--generator", "sweep", "--count", "0"], "--count", "0"),
        (["--seeds", "0"], "--seeds", "0"),
    ],
)
def test_bad_option_is_one_line_with_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, extra: list[str], field: str, value: str
) -> None:
    """An unknown metric, controller, solver or generator, or a bad count: one line, exit 2."""
    err = _one_line_error(capsys, ["compare", "--out", str(tmp_path), *extra])
    assert field in err and value in err
    assert not (tmp_path / "runs.jsonl").exists()  # nothing ran


def test_empty_scenario_set_is_one_line_with_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A directory without scenario files is an empty scenario set: one line, exit 2."""
    empty = tmp_path / "no_scenarios"
    empty.mkdir()
    err = _one_line_error(capsys, ["compare", str(empty), "--out", str(tmp_path / "o")])
    assert "SCENARIOS" in err and "empty scenario set" in err


def test_invalid_scenario_file_names_its_field(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A scenario file with a bad field: one line naming the field, exit 2."""
    bad = tmp_path / "bad.toml"
    bad.write_text(
        "[port]\nx = 0.0\ny = 0.0\n[starboard]\nx = 10.0\ny = 0.0\n"
        "[target]\nx = 0.0\ny = 40.0\n[goal]\nx = nan\ny = 80.0\n"
    )
    err = _one_line_error(capsys, ["compare", str(bad), "--out", str(tmp_path / "o")])
    assert "goal.x" in err


def test_unreachable_scheduler_is_one_line_with_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """--scheduler pointing at nothing: one line naming --scheduler, exit 2, nothing ran."""
    err = _one_line_error(
        capsys,
        ["compare", "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "1",
         "--out", str(tmp_path)],
    )  # fmt: skip
    assert "--scheduler" in err and "tcp://127.0.0.1:9" in err
    err = _one_line_error(capsys, ["compare", "--scheduler", "localhost", "--out", str(tmp_path)])
    assert "tcp://host:8786" in err


def test_resume_without_earlier_results_is_an_error(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """--resume in a directory without results: one line, exit 2."""
    err = _one_line_error(capsys, ["compare", "--resume", "--out", str(tmp_path)])
    assert "--resume" in err


def test_compare_writes_tables_report_and_figures(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A small compare from the command line: exit 0, one row per run, report and 4 figures."""
    out = tmp_path / "cmp"
    rc = main(
        ["compare", "--generator", "bearing", "--count", "2", "--duration", str(SHORT_S),
         "--controllers", "nsb,hqp", "--solvers", "daqp-hier,quadprog", "--seeds", "1",
         "--out", str(out), "--metrics", "energy_J,path_length_m,merge_us_p95"],
    )  # fmt: skip
    printed = capsys.readouterr().out
    assert rc == 0
    table = pd.read_parquet(out / "results.parquet")
    assert len(table) == 2 * 3  # 2 scenarios x (nsb, hqp/daqp-hier, hqp/quadprog)
    assert set(table["label"]) == {"nsb", "hqp/daqp-hier", "hqp/quadprog"}
    assert (table["status"] == "ok").all()
    report = (out / "report.md").read_text()
    assert "| hqp/quadprog |" in report and "### NSB vs hqp/quadprog" in report
    for fig in ("boxplots.png", "paths.png", "success_vs_current.png", "success_vs_bearing.png"):
        assert (out / "figures" / fig).stat().st_size > 1000
    assert "table identity" in printed


def test_runs_over_their_budget_are_reported_and_the_campaign_completes(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """Every run timing out: exit 0, each row status timeout with its reason, report lists them."""
    out = tmp_path / "to"
    rc = main(
        ["compare", "--generator", "bearing", "--count", "2", "--timeout", "0.0001",
         "--no-figures", "--out", str(out)],
    )  # fmt: skip
    capsys.readouterr()
    assert rc == 0
    table = pd.read_parquet(out / "results.parquet")
    assert len(table) == 4 and (table["status"] == "timeout").all()
    assert table["reason"].str.contains("timed out").all()
    report = (out / "report.md").read_text()
    assert report.count(": timeout: timed out") == 4
