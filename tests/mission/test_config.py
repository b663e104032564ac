"""The supervisor's configuration dataclasses: defaults, validation, normalisation."""

from __future__ import annotations

import math

import pytest

from hqp_caging.errors import ConfigError, require_int_range
from hqp_caging.interfaces.phase import MOVING_PHASES, Phase
from hqp_caging.mission.config import GainConfig, SupervisorConfig, SupervisorTuning


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: SupervisorConfig(release_radius_m=-1.0), "release_radius_m"),
        (lambda: SupervisorConfig(release_radius_m=math.nan), "release_radius_m"),
        (lambda: SupervisorConfig(cross_margin_m=-0.1), "cross_margin_m"),
        (lambda: SupervisorConfig(peer_timeout_s=math.inf), "peer_timeout_s"),
        (lambda: SupervisorConfig(lost_ticks=0), "lost_ticks"),
        (lambda: SupervisorConfig(lost_ticks=2.0), "lost_ticks"),  # type: ignore[arg-type]
        (lambda: SupervisorConfig(caged_confirm_ticks=True), "caged_confirm_ticks"),
        (lambda: SupervisorConfig(collision_bound_m=14.0), "collision_bound_m"),
        (lambda: SupervisorConfig(no_backward_phases=("DONE",)), "no_backward_phases"),
        (lambda: GainConfig(cross=0.0), "cross"),
        (lambda: GainConfig(barycenter="fast"), "barycenter"),  # type: ignore[arg-type]
        (lambda: SupervisorTuning(twist_confirm_ticks=0), "twist_confirm_ticks"),
        (lambda: SupervisorTuning(hold_gain_per_s=-0.2), "hold_gain_per_s"),
        (lambda: SupervisorTuning(cage_front_m=-0.5), "cage_front_m"),
    ],
)
def test_an_invalid_value_is_a_config_error_naming_the_field(build: object, field: str) -> None:
    """Out of range, non-finite, a non-integer count or unordered bounds: ConfigError(field)."""
    with pytest.raises(ConfigError) as info:
        build()  # type: ignore[operator]
    assert info.value.field == field


def test_integer_floats_are_stored_as_floats_and_zero_is_allowed_where_documented() -> None:
    """An int given for a float is stored as a float; margins and holds may be zero."""
    cfg = SupervisorConfig(release_radius_m=3, release_hold_s=0, lost_margin_m=0)
    assert isinstance(cfg.release_radius_m, float)
    assert cfg.release_hold_s == 0.0
    assert SupervisorTuning(cage_front_m=0, hold_deadband_m=0).hold_deadband_m == 0.0


def test_no_backward_phases_default_to_the_moving_phases() -> None:
    """The no-backward bound is on in every moving phase by default; a subset may be given."""
    assert SupervisorConfig().backward_bounded == frozenset(MOVING_PHASES)
    assert SupervisorConfig(no_backward_phases=("TRANSPORT",)).backward_bounded == {Phase.TRANSPORT}
    assert SupervisorConfig(no_backward_phases=()).backward_bounded == frozenset()


def test_require_int_range() -> None:
    """Integers within the bounds pass; bools, floats and values outside do not."""
    assert require_int_range("n", 3, 1) == 3
    assert require_int_range("n", 5, 1, 5) == 5
    for bad in (0, 6, 2.0, True, "3"):
        with pytest.raises(ConfigError, match=r"^n: "):
            require_int_range("n", bad, 1, 5)
