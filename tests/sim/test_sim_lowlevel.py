"""Low-level controller: heading steps, the +-pi seam, surge tracking, safety behaviour."""

from __future__ import annotations

import logging
import math
import re
from typing import Any

import numpy as np
import pytest

from hqp_caging.control.lowlevel import LowLevelConfig, LowLevelController, Mode
from hqp_caging.errors import ConfigError
from hqp_caging.sim import (
    STOP,
    ConstantCurrent,
    Environment,
    StateEstimate,
    qboat_params,
)
from tests.sim.simtools import heading_error_deg, run_closed_loop, settling_time

P = qboat_params()


def _estimate(
    psi: float = 0.0, vx: float = 0.0, vy: float = 0.0, r: float = 0.0, t: float = 0.0
) -> StateEstimate:
    return StateEstimate(t, 0.0, 0.0, psi, vx, vy, r, 0.0, 0.0, False)


def _cruising(u: float) -> tuple[float, float, float]:
    return (u, 0.0, 0.0)


def test_ninety_degree_step_settles_within_ten_seconds() -> None:
    """A 90 deg heading step at 1 m/s settles within 10 s.

    Cruising east at 1 m/s, a command north (90 deg step) brings the heading within 5 deg of
    north in less than 10 s, overshooting by less than 5 deg, and the speed back to 1 m/s.
    """
    sim = run_closed_loop(lambda t: (0.0, 1.0), 40.0, nu=_cruising(1.0))
    tr = sim.series("boat.truth").array()
    err = heading_error_deg(tr[:, 3], math.pi / 2)
    assert settling_time(tr[:, 0], err, 5.0) < 10.0
    assert -err.min() < 5.0
    assert tr[-1, 4] == pytest.approx(1.0, abs=0.02)


def test_ninety_degree_step_from_rest_settles_within_twelve_seconds() -> None:
    """From rest, heading east, a 1 m/s command north: heading within 5 deg in < 12 s."""
    sim = run_closed_loop(lambda t: (0.0, 1.0), 40.0)
    tr = sim.series("boat.truth").array()
    assert settling_time(tr[:, 0], heading_error_deg(tr[:, 3], math.pi / 2), 5.0) < 12.0


def test_step_across_the_seam_turns_the_short_way() -> None:
    """A step from 170 deg to -170 deg turns 20 deg the short way.

    Heading 170 deg, command toward -170 deg: the boat turns 20 deg to port (the unwrapped
    heading goes from 170 to 190 deg), never 340 deg the long way round, and is within 5 deg
    of the target in less than 6 s.
    """
    start = math.radians(170.0)
    target = math.radians(-170.0)
    sim = run_closed_loop(
        lambda t: (math.cos(target), math.sin(target)),
        30.0,
        eta=(0.0, 0.0, start),
        nu=_cruising(1.0),
    )
    tr = sim.series("boat.truth").array()
    unwrapped = np.degrees(np.unwrap(tr[:, 3]))
    assert unwrapped.min() > 170.0 - 1.0
    assert unwrapped.max() < 190.0 + 5.0
    assert unwrapped[-1] == pytest.approx(190.0, abs=1.0)
    assert settling_time(tr[:, 0], heading_error_deg(tr[:, 3], target), 5.0) < 6.0


@pytest.mark.parametrize("start_deg", [-179.0, 179.0, 0.0, 90.0])
def test_heading_error_is_wrapped(start_deg: float) -> None:
    """The controller's heading error is wrapped to (-180, 180] deg for any start heading."""
    ctrl = LowLevelController(P)
    ctrl.set_command(0.0, -1.0, 0.0)  # course 180 deg
    ctrl.update(0.0, _estimate(psi=math.radians(start_deg)))
    e = math.degrees(ctrl.telemetry[4])
    assert -180.0 < e <= 180.0
    assert e == pytest.approx(math.remainder(180.0 - start_deg, 360.0), abs=1e-9)


def test_a_pure_sway_request_turns_the_boat_instead() -> None:
    """A pure sway request yields turning, not sway.

    Heading east at rest, asked to move north: the hull cannot move sideways; it turns (yaw
    rate up, heading toward north) with little sway, then goes north.
    """
    sim = run_closed_loop(lambda t: (0.0, 0.8), 30.0)
    tr = sim.series("boat.truth").array()
    t, psi, u, v, r = tr[:, 0], tr[:, 3], tr[:, 4], tr[:, 5], tr[:, 6]
    early = t <= 3.0
    assert r[early].max() > 0.2
    assert np.abs(v[early]).max() < 0.1
    assert np.abs(v).max() < 0.4 * np.abs(u).max()
    ll = sim.series("boat.lowlevel").array()
    assert ll[0, 5] < 0.05  # speed reference ~0 while the heading error is ~90 deg
    assert math.degrees(psi[-1]) == pytest.approx(90.0, abs=3.0)
    assert tr[-1, 2] > 5.0  # it went north


def test_speed_reference_falls_with_the_heading_error() -> None:
    """The speed reference falls linearly to zero as the heading error grows.

    Full speed only with a null heading error: the speed reference is |U| at 0 deg, half at
    30 deg, zero at 60 deg and beyond.
    """
    refs = []
    for e_deg in (0.0, 30.0, 60.0, 120.0):
        ctrl = LowLevelController(P, LowLevelConfig(course_gain=0.0))
        ctrl.set_command(0.0, 1.2, 0.0)
        ctrl.update(0.0, _estimate(psi=math.radians(-e_deg)))
        refs.append(ctrl.telemetry[5])
    assert refs == pytest.approx([1.2, 0.6, 0.0, 0.0], abs=1e-9)


def test_surge_tracks_the_commanded_speed() -> None:
    """A 0.8 m/s command along the heading is tracked within 2 % after 40 s."""
    sim = run_closed_loop(lambda t: (0.8, 0.0), 40.0)
    assert sim.boats["boat"].vessel.nu[0] == pytest.approx(0.8, rel=0.02)


def test_commands_faster_than_top_speed_are_limited() -> None:
    """A 3 m/s command gives full thrust and top speed, not more."""
    sim = run_closed_loop(lambda t: (3.0, 0.0), 60.0)
    assert sim.boats["boat"].vessel.nu[0] == pytest.approx(1.5, rel=0.01)
    ll = sim.series("boat.lowlevel").array()
    assert ll[:, 5].max() == pytest.approx(1.5)


def test_course_is_held_against_a_cross_current() -> None:
    """The course over ground is held against a cross current.

    In a 0.2 m/s cross current the crab-angle loop makes the course over ground converge to
    the commanded course (east) within 2 deg, with the bow pointing up-current.
    """
    env = Environment(current=ConstantCurrent(0.0, -0.2))
    sim = run_closed_loop(lambda t: (1.0, 0.0), 150.0, environment=env)
    vessel = sim.boats["boat"].vessel
    vx, vy = vessel.velocity_world()
    assert math.degrees(math.atan2(vy, vx)) == pytest.approx(0.0, abs=2.0)
    assert vessel.eta[2] > math.radians(5.0)


def test_zero_command_stops_the_boat() -> None:
    """A zero command stops the boat: no thrust at all.

    A zero velocity command gives exactly zero thrust on both motors and a centred rudder,
    and the moving boat coasts to a stop.
    """
    sim = run_closed_loop(lambda t: (0.0, 0.0), 60.0, nu=_cruising(1.0))
    ll = sim.series("boat.lowlevel").array()
    assert np.all(ll[:, 9] == 0.0)
    assert np.all(ll[:, 10] == 0.0)
    assert np.all(ll[:, 11] == 0.0)
    assert np.all(ll[:, 12] == Mode.STOP_ZERO)
    assert sim.boats["boat"].vessel.nu[0] < 0.3


def test_no_command_yet_means_no_thrust() -> None:
    """Before the first command the controller outputs STOP."""
    ctrl = LowLevelController(P)
    assert ctrl.update(0.0, _estimate()) == STOP


def test_stale_command_times_out(caplog: pytest.LogCaptureFixture) -> None:
    """A command older than command_timeout stops the boat, with a logged reason."""
    ctrl = LowLevelController(P, LowLevelConfig(command_timeout=3.0))
    ctrl.set_command(0.0, 1.0, 0.0)
    assert ctrl.update(2.9, _estimate(t=2.9)) != STOP
    with caplog.at_level(logging.WARNING):
        assert ctrl.update(3.1, _estimate(t=3.1)) == STOP
    assert ctrl.telemetry[12] == Mode.STOP_NO_COMMAND
    assert "no valid command" in caplog.text


@pytest.mark.parametrize("bad", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, math.nan)])
def test_non_finite_command_is_rejected_and_the_previous_one_held(
    bad: tuple[float, float], caplog: pytest.LogCaptureFixture
) -> None:
    """A NaN/inf command is rejected with a logged reason and the last one held.

    A NaN/inf velocity command is rejected with a logged reason; the controller keeps the
    previous command and its output stays finite.
    """
    ctrl = LowLevelController(P)
    ctrl.set_command(0.0, 1.0, 0.0)
    with caplog.at_level(logging.WARNING):
        assert ctrl.set_command(0.5, *bad) is False
    assert "rejected" in caplog.text
    assert ctrl.command == (1.0, 0.0)
    out = ctrl.update(1.0, _estimate(t=1.0))
    assert all(math.isfinite(v) for v in out)
    assert out.port > 0.0


def test_non_finite_estimate_is_held_then_stops(caplog: pytest.LogCaptureFixture) -> None:
    """A NaN estimate is held with a logged reason, then the boat stops.

    A NaN estimate is rejected with a logged reason: the last valid one is used for up to
    estimate_timeout (1 s), then the boat stops; a valid estimate resumes control.
    """
    ctrl = LowLevelController(P)
    ctrl.set_command(0.0, 1.0, 0.0)
    good = ctrl.update(0.0, _estimate(vx=0.5))
    bad = StateEstimate(0.5, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, True)
    with caplog.at_level(logging.WARNING):
        held = ctrl.update(0.5, bad)
    assert "rejected" in caplog.text
    assert ctrl.telemetry[12] == Mode.HOLD_ESTIMATE
    assert held.port == pytest.approx(good.port, rel=0.2)
    assert ctrl.update(1.5, bad) == STOP
    assert ctrl.telemetry[12] == Mode.STOP_NO_ESTIMATE
    assert ctrl.update(1.6, _estimate(t=1.6)) != STOP


def test_speed_integrator_does_not_wind_up() -> None:
    """The surge integrator does not wind up while thrust is saturated.

    Held back by a 3 N tow for 60 s while asked for 1.4 m/s (thrust saturated), the boat
    does not overshoot 1.4 m/s by more than 5 % after the tow is released.
    """
    released = {"t": 60.0}

    def tow(
        t: float, eta: tuple[float, float, float], nu: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        return (-3.0, 0.0, 0.0) if t < released["t"] else (0.0, 0.0, 0.0)

    from hqp_caging.sim import Simulation

    sim = Simulation()
    boat = sim.add_boat(
        "boat",
        (0.0, 0.0, 0.0),
        perfect_state=True,
        external_force=tow,
        controller=LowLevelController.factory(),
    )
    sim.add_layer("m", 1.0, lambda t: (t,) if boat.command(t, 1.4, 0.0) else None)
    sim.run(120.0)
    tr = sim.series("boat.truth").array()
    held = tr[(tr[:, 0] > 40.0) & (tr[:, 0] < 60.0), 4]
    assert held.max() < 1.35  # could not reach the reference while towed
    after = tr[tr[:, 0] > 60.0, 4]
    assert after.max() < 1.4 * 1.05
    assert after[-1] == pytest.approx(1.4, abs=0.02)


def test_actuator_commands_stay_within_limits() -> None:
    """Actuator commands stay within their limits.

    Over an aggressive manoeuvre every motor command is in [-1, 1] and the rudder within its
    angle limit.
    """

    def zigzag(t: float) -> tuple[float, float]:
        a = math.radians(120.0) * math.copysign(1.0, math.sin(t / 5.0))
        return 1.5 * math.cos(a), 1.5 * math.sin(a)

    sim = run_closed_loop(zigzag, 60.0)
    ll = sim.series("boat.lowlevel").array()
    assert np.all(np.abs(ll[:, 9:11]) <= 1.0)
    assert np.all(np.abs(ll[:, 11]) <= P.rudder_max_angle + 1e-12)
    assert np.abs(ll[:, 9:11]).max() == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"heading_omega": 0.0}, "lowlevel.heading_omega"),
        ({"speed_kp": -1.0}, "lowlevel.speed_kp"),
        ({"command_timeout": math.nan}, "lowlevel.command_timeout"),
        ({"max_speed": -1.0}, "lowlevel.max_speed"),
    ],
)
def test_invalid_controller_settings_name_the_field(kwargs: dict[str, Any], field: str) -> None:
    """Zero bandwidth, negative gain, NaN timeout, negative speed limit: ConfigError naming it."""
    with pytest.raises(ConfigError, match=re.escape(field)):
        LowLevelConfig(**kwargs)
