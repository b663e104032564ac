"""The builders turn a scenario's sections into the layers the simulator and the boats share."""

from __future__ import annotations

import pytest

from hqp_caging.app.builders import MERGERS, build_merger
from hqp_caging.app.scenario import ControllerConfig
from hqp_caging.control.hqp import HQPMerger
from hqp_caging.control.nsb import NSBMerger
from hqp_caging.errors import ConfigError


def test_hqp_merger_takes_the_scenarios_speed_options() -> None:
    """polygon_sides and speed_model reach the HQP merger (not the velocity limits)."""
    cfg = ControllerConfig(kind="hqp", solver="clarabel-cone", polygon_sides=7, speed_model="cone")
    merger = build_merger(cfg)
    assert isinstance(merger, HQPMerger)
    assert merger.backend == "clarabel-cone"
    assert (merger.speed.polygon_sides, merger.speed.speed_model) == (7, "cone")


def test_overrides_replace_the_sections_kind_and_solver() -> None:
    cfg = ControllerConfig(kind="hqp", polygon_sides=5)
    assert isinstance(build_merger(cfg, "nsb"), NSBMerger)
    hqp = build_merger(ControllerConfig(kind="nsb", polygon_sides=5), "hqp", "quadprog")
    assert isinstance(hqp, HQPMerger)
    assert (hqp.backend, hqp.speed.polygon_sides) == ("quadprog", 5)


def test_unknown_controller_names_the_field() -> None:
    with pytest.raises(ConfigError) as info:
        build_merger(ControllerConfig(), "mpc")
    assert "controller.kind" in str(info.value)
    assert sorted(MERGERS) == ["hqp", "nsb"]
