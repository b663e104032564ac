"""Simulated navigation sensors: GPS (2 Hz), compass (5 Hz), IMU (100 Hz), seeded.

Rates and devices follow the paper (section V, Figure 7): a uBlox EKF-5H GPS
at 2 Hz, a PNI TCM-2 compass at 5 Hz and a 3DM-GX3-25 / ISIS IMU at 100 Hz.
Each sensor is a *sampling layer* of the scheduler
(:mod:`hqp_caging.sim.scheduler`): called at its own rate with the time t [s],
it reads the true state at t from the hull's dense output, adds its errors,
hands the reading to its sink (the estimator) and returns a row to record.

* GPS: local-frame position (x east, y north) [m] with white noise, a slowly
  wandering error (first-order Gauss-Markov: multipath and atmosphere), a
  latency (the reading becomes available ``latency`` s after it was taken),
  random dropouts and scheduled outages (no fix at all).
* Compass: heading in compass degrees (clockwise from north, the device's own
  convention; the estimator converts it), white noise and a constant bias.
* IMU: yaw rate [rad/s] and body-frame specific force (a_x, a_y) [m/s^2] with
  white noise and constant biases. Like a strapdown IMU that outputs
  delta-angles and delta-velocities, it keeps running sums that the estimator
  reads and resets at its own rate (:meth:`Imu.take`), so the 100 Hz stream
  costs no call per sample downstream.

All randomness comes from a numpy Generator given at construction (the
:class:`hqp_caging.sim.simulation.Simulation` spawns one per sensor from its
seed), so a run is reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import chain
from typing import NamedTuple, Protocol

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import yaw_to_compass_deg
from hqp_caging.sim.noise import NoiseStream
from hqp_caging.sim.scheduler import TimeSeries
from hqp_caging.sim.vessel import Vessel

__all__ = [
    "Compass",
    "CompassConfig",
    "CompassSink",
    "Gps",
    "GpsConfig",
    "GpsSink",
    "Imu",
    "ImuConfig",
    "ImuSample",
    "ImuSource",
]

_NAN = float("nan")


def _require(field: str, value: object, ok: bool, reason: str) -> None:
    if not ok:
        raise ConfigError(field, value, reason)


def _is_num(value: object) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def _check_rate(prefix: str, rate_hz: float) -> None:
    _require(f"{prefix}.rate_hz", rate_hz, _is_num(rate_hz) and rate_hz > 0.0, "must be > 0 [Hz]")


def _check_nonneg(field: str, value: float) -> None:
    _require(field, value, _is_num(value) and value >= 0.0, "must be a finite number >= 0")


@dataclass(frozen=True)
class GpsConfig:
    """GPS errors and timing.

    Attributes:
        rate_hz: fix rate [Hz] (paper: 2).
        sigma: white noise per axis [m].
        wander_sigma: standard deviation of the slowly wandering error per axis [m].
        wander_time_constant: correlation time of the wandering error [s].
        latency: delay between measurement and availability [s].
        dropout_probability: probability that a fix is lost [-].
        outages: time windows [start, end) [s] without any fix.
    """

    rate_hz: float = 2.0
    sigma: float = 0.3
    wander_sigma: float = 0.5
    wander_time_constant: float = 100.0
    latency: float = 0.2
    dropout_probability: float = 0.0
    outages: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        _check_rate("gps", self.rate_hz)
        _check_nonneg("gps.sigma", self.sigma)
        _check_nonneg("gps.wander_sigma", self.wander_sigma)
        _require(
            "gps.wander_time_constant",
            self.wander_time_constant,
            _is_num(self.wander_time_constant) and self.wander_time_constant > 0.0,
            "must be > 0 [s]",
        )
        _check_nonneg("gps.latency", self.latency)
        p = self.dropout_probability
        _require("gps.dropout_probability", p, _is_num(p) and 0.0 <= p <= 1.0, "must be in [0, 1]")
        for window in self.outages:
            ok = (
                len(window) == 2
                and _is_num(window[0])
                and _is_num(window[1])
                and window[0] < window[1]
            )
            _require("gps.outages", window, ok, "each outage must be (start, end) with start < end")


@dataclass(frozen=True)
class CompassConfig:
    """Compass errors and timing.

    Attributes:
        rate_hz: sample rate [Hz] (paper: 5).
        sigma_deg: white noise [deg].
        bias_deg: constant bias [deg] (residual deviation after calibration).
        latency: delay between measurement and availability [s].
    """

    rate_hz: float = 5.0
    sigma_deg: float = 1.0
    bias_deg: float = 0.0
    latency: float = 0.0

    def __post_init__(self) -> None:
        _check_rate("compass", self.rate_hz)
        _check_nonneg("compass.sigma_deg", self.sigma_deg)
        _require("compass.bias_deg", self.bias_deg, _is_num(self.bias_deg), "must be finite")
        _check_nonneg("compass.latency", self.latency)


@dataclass(frozen=True)
class ImuConfig:
    """IMU errors and rate.

    Attributes:
        rate_hz: sample rate [Hz] (paper: 100).
        gyro_sigma: yaw-rate white noise per sample [rad/s].
        gyro_bias: constant yaw-rate bias [rad/s].
        accel_sigma: specific-force white noise per sample and axis [m/s^2].
        accel_bias: constant specific-force bias (x, y) [m/s^2].
    """

    rate_hz: float = 100.0
    gyro_sigma: float = 0.005
    gyro_bias: float = 0.002
    accel_sigma: float = 0.05
    accel_bias: tuple[float, float] = (0.02, -0.01)

    def __post_init__(self) -> None:
        _check_rate("imu", self.rate_hz)
        _check_nonneg("imu.gyro_sigma", self.gyro_sigma)
        _require("imu.gyro_bias", self.gyro_bias, _is_num(self.gyro_bias), "must be finite")
        _check_nonneg("imu.accel_sigma", self.accel_sigma)
        ok = len(self.accel_bias) == 2 and all(_is_num(b) for b in self.accel_bias)
        _require("imu.accel_bias", self.accel_bias, ok, "must be two finite numbers")


class GpsSink(Protocol):
    """Receiver of GPS fixes."""

    def on_gps(self, t_meas: float, t_avail: float, x: float, y: float) -> bool:
        """A fix of position (x, y) [m] taken at ``t_meas``, usable from ``t_avail`` [s]."""
        ...


class CompassSink(Protocol):
    """Receiver of compass readings."""

    def on_compass(self, t_meas: float, t_avail: float, heading_deg: float) -> bool:
        """A heading [deg, clockwise from north] taken at ``t_meas``, usable at ``t_avail`` [s]."""
        ...


def _hermite(p0: float, p1: float, m0: float, m1: float) -> tuple[float, float, float, float]:
    """Power-basis coefficients (a, b, c, d) of the cubic Hermite p(s), s in [0, 1].

    p(0) = p0, p(1) = p1, p'(0) = m0, p'(1) = m1 (slopes already scaled by the step).
    """
    return p0, m0, 3.0 * (p1 - p0) - 2.0 * m0 - m1, 2.0 * (p0 - p1) + m0 + m1


class Gps:
    """GPS receiver on one hull.

    Args:
        vessel: the hull carrying it (truth source).
        sink: where fixes go (the estimator), or None.
        config: errors and timing.
        rng: the sensor's own random generator.
    """

    columns = ("t", "x", "y", "valid")

    def __init__(
        self,
        vessel: Vessel,
        sink: GpsSink | None,
        config: GpsConfig | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.vessel = vessel
        self.sink = sink
        self.config = GpsConfig() if config is None else config
        self.name = f"{vessel.name}.gps"
        self._noise = NoiseStream(np.random.default_rng() if rng is None else rng)
        c = self.config
        self._a = math.exp(-1.0 / (c.rate_hz * c.wander_time_constant))
        self._b = c.wander_sigma * math.sqrt(1.0 - self._a * self._a)
        self._wx = c.wander_sigma * self._noise.normal()
        self._wy = c.wander_sigma * self._noise.normal()

    def in_outage(self, t: float) -> bool:
        """True if ``t`` [s] is inside a scheduled outage."""
        return any(start <= t < end for start, end in self.config.outages)

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        """Take a fix at ``t`` [s]; returns the row (t, x, y, valid)."""
        c = self.config
        noise = self._noise
        self._wx = self._a * self._wx + self._b * noise.normal()
        self._wy = self._a * self._wy + self._b * noise.normal()
        if (c.outages and self.in_outage(t)) or (
            c.dropout_probability > 0.0 and noise.uniform() < c.dropout_probability
        ):
            return t, _NAN, _NAN, 0.0
        x, y, _ = self.vessel.dense_pose(t)
        xm = x + self._wx + c.sigma * noise.normal()
        ym = y + self._wy + c.sigma * noise.normal()
        if self.sink is not None:
            self.sink.on_gps(t, t + c.latency, xm, ym)
        return t, xm, ym, 1.0


class Compass:
    """Magnetic compass on one hull.

    Args:
        vessel: the hull carrying it (truth source).
        sink: where readings go (the estimator), or None.
        config: errors and timing.
        rng: the sensor's own random generator.
    """

    columns = ("t", "heading_deg")

    def __init__(
        self,
        vessel: Vessel,
        sink: CompassSink | None,
        config: CompassConfig | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.vessel = vessel
        self.sink = sink
        self.config = CompassConfig() if config is None else config
        self.name = f"{vessel.name}.compass"
        self._noise = NoiseStream(np.random.default_rng() if rng is None else rng)
        self._bias = math.radians(self.config.bias_deg)
        self._sigma = math.radians(self.config.sigma_deg)

    def __call__(self, t: float) -> tuple[float, float]:
        """Read the heading at ``t`` [s]; returns the row (t, heading_deg)."""
        psi = self.vessel.dense_pose(t)[2]
        heading = yaw_to_compass_deg(psi + self._bias + self._sigma * self._noise.normal())
        if self.sink is not None:
            self.sink.on_compass(t, t + self.config.latency, heading)
        return t, heading


class ImuSample(NamedTuple):
    """Summary of the IMU samples since the last :meth:`Imu.take`.

    Attributes:
        n: number of samples.
        gyro_z: mean yaw rate [rad/s] (NaN when n = 0).
        acc_x: mean body x specific force [m/s^2] (NaN when n = 0).
        acc_y: mean body y specific force [m/s^2] (NaN when n = 0).
        t_last: time of the last sample [s] (NaN before the first).
    """

    n: int
    gyro_z: float
    acc_x: float
    acc_y: float
    t_last: float


class ImuSource(Protocol):
    """Something the estimator can read IMU summaries from."""

    def take(self) -> ImuSample:
        """Means of the samples since the last call, then reset."""
        ...


class Imu:
    """Inertial measurement unit on one hull (at the centre of gravity).

    Called once per dynamics step with the sample times that fall in it
    (:meth:`batch`; :meth:`__call__` for one time). Inside a step the true yaw
    rate and surge/sway velocities are the cubic-Hermite polynomials of the
    hull's dense output, r(s) = sum_k r_k s^k with s the step fraction, and the
    accelerations are linear in s, so the sums over the step's samples that
    the estimator needs follow exactly from the power sums P_m = sum_j s_j^m
    (m <= 6, cached per sampling pattern): sum r = sum_k r_k P_k,
    sum r v = sum_{i,k} r_i v_k P_{i+k}, ... The per-sample white noise is drawn
    as usual and summed. The 100 Hz samples themselves (``t, gyro_z, acc_x,
    acc_y``) are evaluated from the stored step polynomials and the same noise
    values only when :meth:`series` is asked for, with numpy: identical to
    evaluating every sample in the loop (a test checks it), without a Python
    loop per sample.

    Args:
        vessel: the hull carrying it (truth source).
        config: errors and rate.
        rng: the sensor's own random generator.
    """

    columns = ("t", "gyro_z", "acc_x", "acc_y")

    def __init__(
        self,
        vessel: Vessel,
        config: ImuConfig | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.vessel = vessel
        self.config = ImuConfig() if config is None else config
        self.name = f"{vessel.name}.imu"
        self._noise = NoiseStream(np.random.default_rng() if rng is None else rng)
        c = self.config
        self._gs, self._gb = c.gyro_sigma, c.gyro_bias
        self._as = c.accel_sigma
        self._bx, self._by = c.accel_bias
        self._n = 0
        self._sr = 0.0
        self._sx = 0.0
        self._sy = 0.0
        self._t_last = _NAN
        self._psums: dict[tuple[int, int, int], tuple[float, ...]] = {}
        # per call of batch(): its times, its noise values, the step polynomials
        self._rec_times: list[list[float]] = []
        self._rec_noise: list[list[float]] = []
        self._rec_steps: list[tuple[float, ...]] = []

    def __call__(self, t: float) -> None:
        """Sample at ``t`` [s] (inside the last dynamics step); recorded internally."""
        self.batch([t])

    def _power_sums(self, times: list[float], t0: float, inv_h: float) -> tuple[float, ...]:
        """P_0 ... P_6 of the step fractions of ``times`` (equally spaced), cached by pattern."""
        n = len(times)
        s0 = (times[0] - t0) * inv_h
        ds = (times[1] - times[0]) * inv_h if n > 1 else 0.0
        key = (n, int(s0 * 1e9 + 0.5), int(ds * 1e9 + 0.5))
        hit = self._psums.get(key)
        if hit is not None:
            return hit
        p = [0.0] * 7
        for t in times:
            sf = (t - t0) * inv_h
            acc = 1.0
            for m in range(7):
                p[m] += acc
                acc *= sf
        out = tuple(p)
        if len(self._psums) < 64:
            self._psums[key] = out
        return out

    def batch(self, times: list[float]) -> list[float]:
        """Sample at each of ``times`` [s] (equally spaced, inside the last dynamics step).

        Returns:
            An empty list: the samples are recorded by the IMU itself (:meth:`series`).
        """
        n = len(times)
        if n == 0:
            return []
        t0, h, x0, x1, k0, k1 = self.vessel.step_data()
        if h > 0.0:
            inv_h = 1.0 / h
            # cubic Hermite p(s) = a + b s + c s^2 + d s^3 (see _hermite), inlined
            ua, va, ra = x0[3], x0[4], x0[5]
            du0, dv0, dr0 = k0[3], k0[4], k0[5]
            du1, dv1, dr1 = k1[3], k1[4], k1[5]
            ub, vb, rb = h * du0, h * dv0, h * dr0
            mu, mv, mr = h * du1, h * dv1, h * dr1
            eu, ev, er = x1[3] - ua, x1[4] - va, x1[5] - ra
            uc = 3.0 * eu - 2.0 * ub - mu
            vc = 3.0 * ev - 2.0 * vb - mv
            rc = 3.0 * er - 2.0 * rb - mr
            ud, vd, rd = ub + mu - 2.0 * eu, vb + mv - 2.0 * ev, rb + mr - 2.0 * er
            ddu, ddv = du1 - du0, dv1 - dv0
            p0, p1, p2, p3, p4, p5, p6 = self._power_sums(times, t0, inv_h)
        else:  # before the first step: the current state, no acceleration
            inv_h = 0.0
            ua, va, ra = x1[3], x1[4], x1[5]
            ub = uc = ud = vb = vc = vd = rb = rc = rd = 0.0
            du0 = dv0 = ddu = ddv = 0.0
            p0, p1, p2, p3, p4, p5, p6 = float(n), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        # sums over the samples of r, r v, r u (polynomial products via the power sums)
        sum_r = ra * p0 + rb * p1 + rc * p2 + rd * p3
        sum_rv = (
            ra * (va * p0 + vb * p1 + vc * p2 + vd * p3)
            + rb * (va * p1 + vb * p2 + vc * p3 + vd * p4)
            + rc * (va * p2 + vb * p3 + vc * p4 + vd * p5)
            + rd * (va * p3 + vb * p4 + vc * p5 + vd * p6)
        )
        sum_ru = (
            ra * (ua * p0 + ub * p1 + uc * p2 + ud * p3)
            + rb * (ua * p1 + ub * p2 + uc * p3 + ud * p4)
            + rc * (ua * p2 + ub * p3 + uc * p4 + ud * p5)
            + rd * (ua * p3 + ub * p4 + uc * p5 + ud * p6)
        )
        noise = self._noise.normals(3 * n)
        self._sr += sum_r + n * self._gb + self._gs * sum(noise[0::3])
        self._sx += du0 * p0 + ddu * p1 - sum_rv + n * self._bx + self._as * sum(noise[1::3])
        self._sy += dv0 * p0 + ddv * p1 + sum_ru + n * self._by + self._as * sum(noise[2::3])
        self._n += n
        self._t_last = times[-1]
        self._rec_times.append(times)
        self._rec_noise.append(noise)
        self._rec_steps.append(
            (t0, inv_h, ua, ub, uc, ud, va, vb, vc, vd, ra, rb, rc, rd, du0, ddu, dv0, ddv, n)
        )
        return []

    def samples(self) -> FloatArray:
        """All samples so far, shape (n, 4): t [s], gyro_z [rad/s], acc_x, acc_y [m/s^2]."""
        if not self._rec_times:
            return np.empty((0, 4))
        t = np.fromiter(chain.from_iterable(self._rec_times), dtype=np.float64)
        z = np.fromiter(chain.from_iterable(self._rec_noise), dtype=np.float64).reshape(-1, 3)
        st = np.array(self._rec_steps, dtype=np.float64)
        idx = np.repeat(np.arange(st.shape[0]), st[:, 18].astype(np.int64))
        c = st[idx]
        sf = (t - c[:, 0]) * c[:, 1]
        u = c[:, 2] + sf * (c[:, 3] + sf * (c[:, 4] + sf * c[:, 5]))
        v = c[:, 6] + sf * (c[:, 7] + sf * (c[:, 8] + sf * c[:, 9]))
        r = c[:, 10] + sf * (c[:, 11] + sf * (c[:, 12] + sf * c[:, 13]))
        out = np.empty((t.size, 4))
        out[:, 0] = t
        out[:, 1] = r + self._gb + self._gs * z[:, 0]
        out[:, 2] = c[:, 14] + sf * c[:, 15] - r * v + self._bx + self._as * z[:, 1]
        out[:, 3] = c[:, 16] + sf * c[:, 17] + r * u + self._by + self._as * z[:, 2]
        return out

    def series(self) -> TimeSeries:
        """The samples as a :class:`~hqp_caging.sim.scheduler.TimeSeries` (see :meth:`samples`)."""
        return TimeSeries(self.name, self.columns, self.samples())

    def take(self) -> ImuSample:
        """Means of the samples since the last call, then reset (see :class:`ImuSample`)."""
        n = self._n
        if n == 0:
            return ImuSample(0, _NAN, _NAN, _NAN, self._t_last)
        inv = 1.0 / n
        out = ImuSample(n, self._sr * inv, self._sx * inv, self._sy * inv, self._t_last)
        self._n = 0
        self._sr = self._sx = self._sy = 0.0
        return out
