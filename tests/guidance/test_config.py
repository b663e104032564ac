"""GuidanceConfig: defaults valid, every field validated and named in the error."""

from __future__ import annotations

import dataclasses
import math

import pytest

from hqp_caging.errors import ConfigError
from hqp_caging.guidance.config import (
    MAX_LENGTH_M,
    MAX_VIA_ANGLES,
    MIN_CHECK_STEP_M,
    MIN_HEADING_STEP_RAD,
    GuidanceConfig,
)


def test_defaults_are_valid_and_consistent() -> None:
    """The defaults pass validation; clearance and curvature bound derive from them."""
    cfg = GuidanceConfig()
    assert cfg.clearance_m == pytest.approx(cfg.formation_half_width_m + cfg.clearance_margin_m)
    assert cfg.curvature_max == pytest.approx(1.0 / cfg.turning_radius_m)
    assert cfg.arrival_speed_mps <= cfg.cruise_speed_mps
    assert cfg.slowdown_m <= cfg.final_leg_m


POSITIVE = [
    f.name
    for f in dataclasses.fields(GuidanceConfig)
    if f.name
    not in (
        "formation_half_width_m",
        "clearance_margin_m",
        "current_threshold_mps",
        "heading_max_deviation_rad",
        "heading_cost_m_per_rad",
        "goal_heading_cost_m_per_rad",
        "approach_heading_cost_m_per_rad",
        "max_lead_m",
        "object_steering_lead_m",
        "drift_ramp_s",
        "short_leg_max_turn_rad",
        "final_leg_crab_max_rad",
        "drift_aim_s",
        "final_leg_upstream_mps",
        "via_angles",
        "search_budget",
    )
]


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_positive_fields_reject_non_positive_values(name: str, bad: float) -> None:
    """A zero, negative, NaN or infinite value raises ConfigError naming the field."""
    with pytest.raises(ConfigError, match=name):
        GuidanceConfig(**{name: bad})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "name",
    [
        "formation_half_width_m",
        "clearance_margin_m",
        "current_threshold_mps",
        "heading_cost_m_per_rad",
        "drift_ramp_s",
        "short_leg_max_turn_rad",
        "final_leg_crab_max_rad",
        "drift_aim_s",
    ],
)
def test_nonnegative_fields(name: str) -> None:
    """Zero is accepted, a negative value is not."""
    GuidanceConfig(**{name: 0.0})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=name):
        GuidanceConfig(**{name: -0.1})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"arrival_speed_mps": 0.8, "cruise_speed_mps": 0.5}, "arrival_speed_mps"),
        ({"slowdown_m": 20.0, "final_leg_m": 15.0}, "slowdown_m"),
        ({"heading_max_deviation_rad": 4.0}, "heading_max_deviation_rad"),
        ({"approach_turning_radius_m": 25.0}, "approach_turning_radius_m"),
        ({"approach_boat_speed_mps": 1.0}, "approach_boat_speed_mps"),
        ({"via_angles": 3}, "via_angles"),
        ({"via_angles": True}, "via_angles"),
        ({"via_angles": 8.0}, "via_angles"),
    ],
)
def test_cross_field_rules(kwargs: dict[str, object], field: str) -> None:
    """Arrival <= cruise, slow-down on the final leg, deviation <= pi, approach radius <= towing
    radius, integer via count."""
    with pytest.raises(ConfigError, match=field):
        GuidanceConfig(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [0.0, -1.0, 999.0, math.nan, True, "lots"])
def test_search_budget_is_at_least_a_thousand_checks(bad: object) -> None:
    """The budget is a number >= 1000; inf (unbounded) is allowed."""
    with pytest.raises(ConfigError, match="search_budget"):
        GuidanceConfig(search_budget=bad)  # type: ignore[arg-type]
    assert GuidanceConfig(search_budget=math.inf).search_budget == math.inf


LENGTHS = [f.name for f in dataclasses.fields(GuidanceConfig) if f.name.endswith("_m")]


@pytest.mark.parametrize("name", LENGTHS)
def test_lengths_are_bounded(name: str) -> None:
    """A length beyond MAX_LENGTH_M (a kilometre-long final leg sampled every 0.25 m, say)
    is refused, naming the field, before the planner would try it."""
    assert len(LENGTHS) >= 10
    with pytest.raises(ConfigError, match=name):
        GuidanceConfig(**{name: 2.0 * MAX_LENGTH_M})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("name", "bad"),
    [
        ("check_step_m", 0.5 * MIN_CHECK_STEP_M),
        ("heading_step_rad", 0.5 * MIN_HEADING_STEP_RAD),
        ("via_angles", MAX_VIA_ANGLES + 1),
    ],
)
def test_work_parameters_are_bounded(name: str, bad: float) -> None:
    """The planner's resolution parameters have a finest value."""
    with pytest.raises(ConfigError, match=name):
        GuidanceConfig(**{name: bad})  # type: ignore[arg-type]


def test_the_transport_bound_is_the_closer_of_the_two_or_none() -> None:
    """12 m under the paper's 14 m; None at or above the supervisor's bound, or unset."""
    cfg = GuidanceConfig()
    assert cfg.transport_bound(14.0) == cfg.transport_distance_m == 12.0
    assert cfg.transport_bound(12.0) is None
    assert cfg.transport_bound(10.0) is None
    assert GuidanceConfig(transport_distance_m=None).transport_bound(14.0) is None
