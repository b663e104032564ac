"""The solver benchmark and its command line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hqp_caging.app.bench import CATEGORIES, make_states
from hqp_caging.app.cli import main
from hqp_caging.control.hqp import available_backends


def test_states_are_seeded_and_cover_every_category() -> None:
    """Same seed, same states; every activation category is present."""
    a, b = make_states(200, seed=5), make_states(200, seed=5)
    assert [s.p.tolist() for s in a] == [s.p.tolist() for s in b]
    assert {s.category for s in a} == set(CATEGORIES)


def test_bench_command_writes_the_documented_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`hqp-caging bench --json FILE` prints a table and writes nsb/hqp/deviation keys."""
    out = tmp_path / "bench.json"
    assert main(["bench", "--states", "45", "--seed", "1", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert set(report["nsb"]) >= {
        "median_us",
        "p95_us",
        "max_dev_vs_reference",
        "failures",
        "over_raw",
    }
    assert report["daqp_raw_median_us"] > 0.0
    assert report["nsb"]["over_raw"] == pytest.approx(
        report["nsb"]["median_us"] / report["daqp_raw_median_us"]
    )
    assert set(report["hqp_default_chain"]) >= {"over_raw", "p95_over_median"}
    assert set(report["hqp"]) == set(available_backends())
    for row in report["hqp"].values():
        assert set(row) == {
            "median_us",
            "p95_us",
            "max_dev_vs_reference",
            "failures",
            "solver_median_us",
            "merge_over_solver",
        }
        assert row["median_us"] > 0.0
        # every backend's merge includes its solver's time
        assert row["merge_over_solver"] >= 1.0
    assert report["max_nsb_hqp_dev_unconstrained"] <= 1e-6
    assert report["n_unconstrained"] > 0
    assert report["hqp_default_chain"]["max_dev_vs_reference"] <= 1e-5
    text = capsys.readouterr().out
    assert "| NSB (analytic) |" in text
    assert "| bare daqp.solve on the default backend's rows (floor) |" in text
