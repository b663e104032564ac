"""Frames and angle conventions."""

import math

import numpy as np
import pytest

from hqp_caging.errors import StateError
from hqp_caging.interfaces.geometry import (
    compass_deg_to_yaw,
    formation_angle,
    validate_positions,
    wrap_angle,
    yaw_to_compass_deg,
)


@pytest.mark.parametrize(
    ("angle", "expected"),
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (2 * math.pi + 0.1, 0.1),
        (-2 * math.pi - 0.1, -0.1),
    ],
)
def test_wrap_angle_lands_in_half_open_interval(angle: float, expected: float) -> None:
    """wrap_angle maps to (-pi, pi] and keeps the angle modulo 2 pi."""
    assert wrap_angle(angle) == pytest.approx(expected, abs=1e-12)
    assert -math.pi < wrap_angle(angle) <= math.pi


def test_compass_and_yaw_are_inverse() -> None:
    """North (0 deg) is +y, east (90 deg) is +x, and the two conversions invert."""
    assert compass_deg_to_yaw(0.0) == pytest.approx(math.pi / 2)
    assert compass_deg_to_yaw(90.0) == pytest.approx(0.0)
    for deg in (0.0, 45.0, 180.0, 271.5):
        assert yaw_to_compass_deg(compass_deg_to_yaw(deg)) == pytest.approx(deg)


def test_formation_angle_points_left_of_port_to_starboard() -> None:
    """Starboard east of port: the formation advances north (paper eq. 9)."""
    assert formation_angle(np.array([0.0, 0.0, 10.0, 0.0])) == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("bad", [[0.0, 0.0, 1.0], [0.0, math.nan, 1.0, 2.0], [math.inf, 0, 0, 0]])
def test_validate_positions_rejects_bad_input(bad: list[float]) -> None:
    """Wrong shape, NaN or inf raise StateError naming the field."""
    with pytest.raises(StateError, match="p"):
        validate_positions(np.asarray(bad, dtype=float))
