"""Estimator: accuracy with the default sensors, staleness, rejection of bad readings."""

from __future__ import annotations

import logging
import math
import re
from typing import Any

import numpy as np
import pytest

from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.errors import ConfigError, StateError
from hqp_caging.sim import Estimator, EstimatorConfig, GpsConfig, Simulation
from hqp_caging.sim.sensors import ImuSample
from tests.sim.simtools import run_closed_loop


def _manoeuvre(t: float) -> tuple[float, float]:
    """East for 30 s, then north, then a slow circle."""
    if t < 30.0:
        return 1.0, 0.0
    if t < 60.0:
        return 0.0, 1.0
    return math.cos(t / 20.0), math.sin(t / 20.0)


def test_estimate_tracks_the_true_state() -> None:
    """The estimate tracks the true state with the default sensors.

    With the default GPS (0.3 m white + 0.5 m wander, 0.2 s latency), compass (1 deg) and
    IMU, over a 120 s manoeuvre: position RMS error < 1 m, heading RMS error < 1 deg,
    velocity RMS error < 0.1 m/s, and the estimate is never stale after the first fix.
    """
    sim = run_closed_loop(_manoeuvre, 120.0, perfect_state=False, seed=4)
    truth = sim.series("boat.truth").array()
    est = sim.series("boat.estimator").array()
    assert truth.shape[0] == est.shape[0] + 1  # truth also at t = 120 s
    tr = truth[:-1]
    pos = np.hypot(tr[:, 1] - est[:, 1], tr[:, 2] - est[:, 2])
    dpsi = np.array(
        [math.remainder(a - b, 2 * math.pi) for a, b in zip(tr[:, 3], est[:, 3], strict=True)]
    )
    c, s = np.cos(tr[:, 3]), np.sin(tr[:, 3])
    vx = c * tr[:, 4] - s * tr[:, 5]
    vy = s * tr[:, 4] + c * tr[:, 5]
    vel = np.hypot(vx - est[:, 4], vy - est[:, 5])
    assert np.sqrt(np.mean(pos**2)) < 1.0
    assert math.degrees(np.sqrt(np.mean(dpsi**2))) < 1.0
    assert np.sqrt(np.mean(vel[20:] ** 2)) < 0.1
    assert not est[est[:, 0] >= 1.0, 9].any()


def test_estimate_goes_stale_during_a_gps_outage_and_recovers() -> None:
    """The estimate goes stale during a GPS outage and recovers after it.

    A 10 s GPS outage makes the estimate stale once no fix has been measured for longer than
    gps_timeout (2 s), keeps dead-reckoning meanwhile, and is fresh again after the outage.
    """
    sim = Simulation(seed=1)
    boat = sim.add_boat(
        "a",
        (0.0, 0.0, 0.0),
        gps=GpsConfig(outages=((20.0, 30.0),)),
        controller=LowLevelController.factory(),
    )
    boat.command(0.0, 1.0, 0.0)

    def keep_going(t: float) -> None:
        boat.command(t, 1.0, 0.0)

    sim.add_layer("m", 1.0, keep_going)
    sim.run(25.0)
    est = boat.estimate
    assert est.stale
    assert est.position_age == pytest.approx(est.t - 19.5, abs=1e-9)  # last fix at 19.5 s
    x_true = boat.vessel.eta[0]
    assert abs(est.x - x_true) < 3.0
    sim.run(10.0)
    assert not boat.estimate.stale
    assert boat.estimate.position_age < 1.0
    series = sim.series("a.estimator").array()
    t, stale = series[:, 0], series[:, 9]
    assert not stale[(t > 1.0) & (t < 21.5)].any()
    assert stale[(t > 21.6) & (t < 30.0)].all()


def test_no_fix_at_all_is_stale_from_the_start() -> None:
    """Without any reading the estimate is stale (infinite ages) but keeps the initial guess."""
    est = Estimator(initial=(1.0, 2.0, 0.5))
    out = est.update(1.0)
    assert out.stale
    assert math.isinf(out.position_age)
    assert (out.x, out.y, out.psi) == (1.0, 2.0, 0.5)


def test_non_finite_readings_are_rejected_with_a_logged_reason(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """NaN/inf GPS and compass readings are rejected with a logged reason.

    NaN/inf GPS and compass readings are rejected (False), logged, and do not reach the
    estimate, which stays finite.
    """
    est = Estimator(initial=(0.0, 0.0, 0.0))
    with caplog.at_level(logging.WARNING):
        assert est.on_gps(0.0, 0.0, math.nan, 1.0) is False
        assert est.on_compass(0.0, 0.0, math.inf) is False
    assert "GPS fix" in caplog.text
    assert "compass heading" in caplog.text
    assert est.on_gps(0.0, 0.0, 1.0, 1.0) is True
    out = est.update(0.1)
    assert all(math.isfinite(v) for v in (out.x, out.y, out.psi, out.vx, out.vy, out.r))


def test_non_finite_imu_interval_is_rejected(caplog: pytest.LogCaptureFixture) -> None:
    """An IMU interval whose mean is NaN is rejected with a logged reason.

    An IMU interval whose mean is NaN is ignored with a logged reason: the heading is not
    corrupted.
    """

    class BrokenImu:
        def take(self) -> ImuSample:
            return ImuSample(10, math.nan, 0.0, 0.0, 0.1)

    est = Estimator(imu=BrokenImu(), initial=(0.0, 0.0, 0.3))
    with caplog.at_level(logging.WARNING):
        out = est.update(0.1)
    assert out.psi == pytest.approx(0.3)
    assert "IMU interval rejected" in caplog.text


def test_heading_filter_corrects_across_the_seam() -> None:
    """Compass corrections take the short way across the +-pi seam.

    A compass reading of 190 deg-compass while the estimate says -99 deg ENU pulls the
    estimate the short way across +-pi, not around the circle.
    """
    est = Estimator(EstimatorConfig(heading_gain=0.5), initial=(0.0, 0.0, math.radians(175.0)))
    # compass 270 deg = ENU 180 deg; estimate 175 deg -> innovation +5 deg
    est.on_compass(0.0, 0.0, 270.0 + 10.0)  # ENU 170 deg: innovation -5 deg
    out = est.update(0.1)
    assert math.degrees(out.psi) == pytest.approx(172.5, abs=1e-6)
    est.on_compass(0.1, 0.1, 270.0 - 10.0)  # ENU -170 deg = 190: innovation +17.5 deg
    out = est.update(0.2)
    assert math.degrees(out.psi) == pytest.approx(-178.75, abs=1e-6)


def test_time_going_backwards_is_a_state_error() -> None:
    """update() with an earlier time than the last raises StateError naming t."""
    est = Estimator(initial=(0.0, 0.0, 0.0))
    est.update(1.0)
    with pytest.raises(StateError, match="t"):
        est.update(0.5)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"gps_timeout": 0.0}, "estimator.gps_timeout"),
        ({"heading_gain": 1.5}, "estimator.heading_gain"),
        ({"gps_sigma": -1.0}, "estimator.gps_sigma"),
    ],
)
def test_invalid_estimator_settings_name_the_field(kwargs: dict[str, Any], field: str) -> None:
    """Zero timeout, gain > 1, negative noise: ConfigError naming the field."""
    with pytest.raises(ConfigError, match=re.escape(field)):
        EstimatorConfig(**kwargs)
