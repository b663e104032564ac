"""Derived QBoat-I coefficients: the derivation's physical consequences."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.hull import hull_resistance
from hqp_caging.sim import HullFigures, derive_params, qboat_params

P = qboat_params()


def test_full_thrust_balances_drag_at_top_speed() -> None:
    """Full thrust balances drag at the 1.5 m/s top speed.

    Two thrusters at full forward thrust equal the surge drag at 1.5 m/s, which equals the
    estimated hull resistance there.
    """
    assert 2.0 * P.thrust_forward == pytest.approx(P.surge_drag(1.5), rel=1e-12)
    assert P.surge_drag(1.5) == pytest.approx(hull_resistance(HullFigures(), 1.5), rel=1e-12)


def test_surge_damping_fit_follows_the_resistance_curve() -> None:
    """The surge damping fit follows the resistance estimate.

    The linear + quadratic surge damping stays within 0.1 N of the resistance estimate
    between 0.3 and 1.5 m/s, and both coefficients are positive.
    """
    fig = HullFigures()
    assert P.surge_linear > 0.0
    assert P.surge_quadratic > 0.0
    for u in np.linspace(0.3, 1.5, 13):
        assert abs(P.surge_drag(float(u)) - hull_resistance(fig, float(u))) < 0.1


def test_mass_and_inertia_from_the_hull_figures() -> None:
    """I_z is the uniform elliptic water plane's; added masses are positive and sway > surge."""
    assert P.inertia_z == pytest.approx(48.0 * (2.1**2 + 0.7**2) / 16.0)
    assert 0.0 < P.added_mass_surge < P.added_mass_sway < P.mass
    assert 0.0 < P.added_inertia_yaw < P.inertia_z


def test_damping_is_dissipative() -> None:
    """The sway-yaw lift damping matrix is positive definite, so damping only removes energy."""
    d = np.array([[P.lift_vv, P.lift_vr], [P.lift_rv, P.lift_rr]])
    assert np.all(np.linalg.eigvalsh(0.5 * (d + d.T)) > 0.0)


@pytest.mark.parametrize("u0", [0.2, 0.75, 1.5])
def test_hull_is_straight_line_stable(u0: float) -> None:
    """The hull is straight-line stable over the speed range.

    The sway-yaw motion linearised about straight running at u0 has only decaying modes
    (Munk moment included).
    """
    ul = u0 + P.linear_floor_speed
    a_u, a_v = P.added_mass_surge, P.added_mass_sway
    a = np.array(
        [
            [-ul * P.lift_vv / P.m22, (-ul * P.lift_vr - (P.mass + a_u) * u0) / P.m22],
            [(-ul * P.lift_rv + (a_u - a_v) * u0) / P.m33, -ul * P.lift_rr / P.m33],
        ]
    )
    assert np.all(np.linalg.eigvals(a).real < 0.0)


def test_reverse_thrust_is_weaker() -> None:
    """Full reverse thrust is 60 % of full forward thrust."""
    assert P.thrust_reverse == pytest.approx(0.6 * P.thrust_forward)


def test_rudder_gives_more_yaw_moment_than_thrusters_at_speed() -> None:
    """At 1.5 m/s and full rudder, the rudder's yaw moment exceeds full differential thrust."""
    rudder_moment = P.rudder_lift_gain * P.rudder_max_angle * 1.5**2 * abs(P.rudder_x)
    assert rudder_moment > 2.0 * P.max_yaw_moment_thrusters


def test_a_heavier_hull_needs_more_thrust() -> None:
    """Deriving from a heavier hull (deeper draft, more wetted surface) gives more full thrust."""
    heavy = derive_params(HullFigures(mass=60.0))
    assert heavy.thrust_forward > P.thrust_forward
    assert heavy.surge_drag(1.5) == pytest.approx(2.0 * heavy.thrust_forward)


@pytest.mark.parametrize(
    ("field", "value"),
    [("mass", -48.0), ("length", 0.0), ("top_speed", math.inf), ("block_coefficient", 1.5)],
)
def test_invalid_hull_figures_name_the_field(field: str, value: float) -> None:
    """Negative mass, zero length, infinite speed, C_B > 1 raise ConfigError naming the field."""
    with pytest.raises(ConfigError, match=re.escape(f"hull.{field}")) as info:
        dataclasses.replace(HullFigures(), **{field: value})
    assert info.value.field == f"hull.{field}"
