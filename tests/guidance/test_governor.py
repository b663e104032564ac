"""The reference governor keeps the boat velocities the references imply within the bound."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hqp_caging.errors import ConfigError
from hqp_caging.guidance import governor_scales


def boats(
    vb: tuple[float, float], omega: float, d: tuple[float, float]
) -> tuple[tuple[float, float], tuple[float, float]]:
    """(port, starboard) velocities [m/s] that meet the barycenter and orientation tasks."""
    hx, hy = -0.5 * omega * d[1], 0.5 * omega * d[0]
    return (vb[0] - hx, vb[1] - hy), (vb[0] + hx, vb[1] + hy)


def test_feasible_references_are_left_alone() -> None:
    assert governor_scales((0.8, 0.0), 0.02, (0.0, -10.0), 1.2) == (1.0, 1.0)
    assert governor_scales((0.0, 0.0), 0.0, (0.0, -10.0), 1.2) == (1.0, 1.0)


def test_a_turn_on_the_spot_too_fast_for_the_boats_is_slowed_and_the_barycenter_held() -> None:
    # 0.3 rad/s with the boats 10 m apart: each boat 1.5 m/s sideways
    alpha, beta = governor_scales((1.0, 0.0), 0.3, (0.0, -10.0), 1.2)
    assert alpha == 0.0
    assert beta == pytest.approx(1.2 / 1.5)


def test_straight_ahead_too_fast_is_scaled_to_the_bound() -> None:
    alpha, beta = governor_scales((2.0, 0.0), 0.0, (0.0, -10.0), 1.2)
    assert alpha == pytest.approx(0.6)
    assert beta == 1.0


def test_the_outer_boat_of_a_turn_ends_exactly_on_the_bound() -> None:
    vb, omega, d = (1.2, 0.0), 0.1, (0.0, -10.0)  # east, turning left: starboard boat outside
    alpha, beta = governor_scales(vb, omega, d, 1.2)
    assert beta == 1.0
    port, stbd = boats((alpha * vb[0], alpha * vb[1]), omega, d)
    assert math.hypot(*stbd) == pytest.approx(1.2)
    assert math.hypot(*port) < 1.2


@given(
    vx=st.floats(-3.0, 3.0),
    vy=st.floats(-3.0, 3.0),
    omega=st.floats(-0.5, 0.5),
    angle=st.floats(-math.pi, math.pi),
    r=st.floats(0.5, 20.0),
    v_max=st.floats(0.2, 2.0),
)
def test_the_scaled_references_never_ask_a_boat_for_more_than_the_bound(
    vx: float, vy: float, omega: float, angle: float, r: float, v_max: float
) -> None:
    d = (r * math.cos(angle), r * math.sin(angle))
    alpha, beta = governor_scales((vx, vy), omega, d, v_max)
    assert 0.0 <= alpha <= 1.0
    assert 0.0 < beta <= 1.0
    for v in boats((alpha * vx, alpha * vy), beta * omega, d):
        assert math.hypot(*v) <= v_max * (1.0 + 1e-9) + 1e-12
    if alpha < 1.0 and beta == 1.0:  # as large as fits: one boat on the bound
        speeds = [math.hypot(*v) for v in boats((alpha * vx, alpha * vy), omega, d)]
        assert max(speeds) == pytest.approx(v_max, rel=1e-6)


def test_a_non_positive_bound_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"governor\.v_max"):
        governor_scales((1.0, 0.0), 0.0, (0.0, -10.0), 0.0)
