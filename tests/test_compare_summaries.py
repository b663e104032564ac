"""experiments/compare_summaries.py: timing keys left out, every other difference named."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "compare_summaries.py"


def _run(tmp_path: Path, a: object, b: object) -> subprocess.CompletedProcess[str]:
    pa, pb = tmp_path / "a.json", tmp_path / "b.json"
    pa.write_text(json.dumps(a))
    pb.write_text(json.dumps(b))
    cmd = [sys.executable, str(SCRIPT), str(pa), str(pb)]
    return subprocess.run(cmd, capture_output=True, text=True, check=False)


def test_timing_keys_are_ignored_and_other_differences_named(tmp_path: Path) -> None:
    base = {"success": True, "tick_us": 300.0, "wall_s": 1.2, "node": {"merge_us": 9.0, "x": 1}}
    timing_only = {
        "success": True,
        "tick_us": 99.0,
        "wall_s": 7.0,
        "node": {"merge_us": 1.0, "x": 1},
    }
    same = _run(tmp_path, base, timing_only)
    assert same.returncode == 0 and same.stdout.strip() == "IDENTICAL"
    changed = {**timing_only, "node": {"merge_us": 1.0, "x": 2}, "transitions": [{"t": 1.0}]}
    diff = _run(tmp_path, {**base, "transitions": [{"t": 2.0}]}, changed)
    assert diff.returncode == 1
    assert sorted(diff.stdout.split("\n")[:-1]) == [
        "DIFF node.x: 1 != 2",
        "DIFF transitions[0].t: 2.0 != 1.0",
    ]


def test_unreadable_input_exits_2(tmp_path: Path) -> None:
    (tmp_path / "a.json").write_text("{not json")
    (tmp_path / "b.json").write_text("{}")
    cmd = [sys.executable, str(SCRIPT), str(tmp_path / "a.json"), str(tmp_path / "b.json")]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
