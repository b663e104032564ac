"""The scenario files shipped in scenarios/ are valid."""

from __future__ import annotations

from pathlib import Path

import pytest

from hqp_caging.app.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("path", sorted((ROOT / "scenarios").glob("*.toml")), ids=lambda p: p.name)
def test_example_scenarios_load(path: Path) -> None:
    """Every example scenario passes validation and places the target away from the start."""
    scn = load_scenario(path)
    port = scn.local(scn.port)
    target = scn.local(scn.target)
    assert abs(target[1] - port[1]) + abs(target[0] - port[0]) > 10.0
