"""Sensors: rates, noise, latency, dropouts, seeding, IMU consistency."""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np
import pytest

from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.errors import ConfigError
from hqp_caging.sim import (
    Compass,
    CompassConfig,
    Gps,
    GpsConfig,
    Imu,
    ImuConfig,
    Scheduler,
    Simulation,
    Vessel,
    World,
)


class _Inbox:
    """Collects what a sensor delivers."""

    def __init__(self) -> None:
        self.gps: list[tuple[float, float, float, float]] = []
        self.compass: list[tuple[float, float, float]] = []

    def on_gps(self, t_meas: float, t_avail: float, x: float, y: float) -> bool:
        self.gps.append((t_meas, t_avail, x, y))
        return True

    def on_compass(self, t_meas: float, t_avail: float, heading_deg: float) -> bool:
        self.compass.append((t_meas, t_avail, heading_deg))
        return True


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def test_gps_noise_and_latency() -> None:
    """GPS noise has the configured spread and fixes arrive one latency late.

    GPS fixes of a hull at rest scatter with the configured standard deviation around the
    truth and are stamped available one latency after they were taken.
    """
    vessel = Vessel("hull", eta=(10.0, -5.0, 0.0))
    inbox = _Inbox()
    gps = Gps(vessel, inbox, GpsConfig(sigma=0.5, wander_sigma=0.0, latency=0.3), _rng(1))
    for k in range(4000):
        gps(0.5 * k)
    fixes = np.array(inbox.gps)
    assert np.allclose(fixes[:, 1] - fixes[:, 0], 0.3)
    assert fixes[:, 2].mean() == pytest.approx(10.0, abs=0.05)
    assert fixes[:, 3].std() == pytest.approx(0.5, rel=0.05)


def test_gps_dropouts_and_outages() -> None:
    """GPS dropouts and scheduled outages suppress fixes.

    With a 30 % dropout probability about 30 % of fixes are lost; inside an outage window no
    fix is delivered and the recorded rows are marked invalid.
    """
    vessel = Vessel("hull")
    inbox = _Inbox()
    gps = Gps(vessel, inbox, GpsConfig(dropout_probability=0.3, outages=((100.0, 200.0),)), _rng(2))
    rows = [gps(0.5 * k) for k in range(2000)]
    valid = np.array([r[3] for r in rows])
    t = np.array([r[0] for r in rows])
    inside = (t >= 100.0) & (t < 200.0)
    assert not valid[inside].any()
    assert valid[~inside].mean() == pytest.approx(0.7, abs=0.04)
    assert all(not (100.0 <= m[0] < 200.0) for m in inbox.gps)
    assert len(inbox.gps) == int(valid.sum())


def test_compass_reports_compass_degrees() -> None:
    """A hull heading east (psi = 0) reads 90 deg; heading north reads 0 deg (noise-free)."""
    inbox = _Inbox()
    for psi, expected in ((0.0, 90.0), (math.pi / 2, 0.0), (-math.pi / 2, 180.0)):
        compass = Compass(Vessel("hull", eta=(0.0, 0.0, psi)), inbox, CompassConfig(sigma_deg=0.0))
        _, heading = compass(0.0)
        assert heading == pytest.approx(expected, abs=1e-9)


def test_sensors_are_reproducible_for_a_seed() -> None:
    """Two simulations with the same seed record identical sensor series; another seed differs."""

    def record(seed: int) -> tuple[np.ndarray, np.ndarray]:
        sim = Simulation(seed=seed)
        boat = sim.add_boat("a", (0.0, 0.0, 0.0), controller=LowLevelController.factory())
        boat.command(0.0, 1.0, 0.0)
        sim.run(10.0)
        return sim.series("a.gps").array(), sim.series("a.imu").array()

    g1, i1 = record(5)
    g2, i2 = record(5)
    g3, _ = record(6)
    assert np.array_equal(g1, g2)
    assert np.array_equal(i1, i2)
    assert not np.array_equal(g1, g3)


def test_imu_samples_match_the_dense_output() -> None:
    """IMU samples equal the hull's dense output; the estimator's means match.

    Noise-free IMU samples at 100 Hz equal the hull's Hermite dense output (yaw rate and
    specific force u_dot - r v, v_dot + r u), and the means the estimator takes equal the
    means of the recorded samples.
    """
    vessel = Vessel("hull", nu=(0.5, 0.0, 0.0))
    sched = Scheduler(World([vessel], dt=0.1))
    imu = Imu(vessel, ImuConfig(gyro_sigma=0.0, gyro_bias=0.0, accel_sigma=0.0, accel_bias=(0, 0)))
    sched.add_batch_layer("imu", 100.0, imu.batch, columns=Imu.columns, series=imu.series)
    truth: list[tuple[float, float, float, float]] = []
    sched.add_layer(
        "truth", 100.0, lambda t: truth.append((t, *vessel.imu_truth(t))), sampling=True
    )
    means = []
    vessel.set_actuators(1.0, 0.2, math.radians(20.0))
    for _ in range(30):
        sched.run(0.1)
        means.append(imu.take())
    samples = sched.series("imu").array()
    assert samples.shape == (301, 4)
    assert np.allclose(samples, np.array(truth), atol=1e-12)
    # the second take covers the samples in (0.1, 0.2]
    window = samples[11:21]
    assert means[1].n == 10
    assert means[1].gyro_z == pytest.approx(window[:, 1].mean(), abs=1e-12)
    assert means[1].acc_y == pytest.approx(window[:, 3].mean(), abs=1e-12)


def test_imu_noise_has_the_configured_statistics() -> None:
    """At rest the gyro reads its bias plus white noise of the configured standard deviation."""
    vessel = Vessel("hull")
    imu = Imu(vessel, ImuConfig(gyro_sigma=0.01, gyro_bias=0.003), _rng(3))
    for k in range(2000):
        imu.batch([0.01 * (10 * k + j) for j in range(1, 11)])
    g = imu.samples()[:, 1]
    assert g.mean() == pytest.approx(0.003, abs=5e-4)
    assert g.std() == pytest.approx(0.01, rel=0.05)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: GpsConfig(rate_hz=0.0), "gps.rate_hz"),
        (lambda: GpsConfig(latency=-0.1), "gps.latency"),
        (lambda: GpsConfig(dropout_probability=1.5), "gps.dropout_probability"),
        (lambda: GpsConfig(outages=((5.0, 1.0),)), "gps.outages"),
        (lambda: CompassConfig(sigma_deg=math.nan), "compass.sigma_deg"),
        (lambda: ImuConfig(rate_hz=-100.0), "imu.rate_hz"),
    ],
)
def test_invalid_sensor_settings_name_the_field(make: Callable[[], object], field: str) -> None:
    """Zero rate, negative latency, probability > 1, reversed outage, NaN noise: ConfigError."""
    with pytest.raises(ConfigError, match=re.escape(field)):
        make()
