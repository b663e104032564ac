"""State estimation at the control rate: position, velocity, heading, yaw rate, staleness.

:class:`Estimator` fuses the three sensors of :mod:`hqp_caging.sim.sensors`:

* heading: a complementary filter. The yaw rate r = gyro - b is integrated
  between compass readings; each compass reading (converted from compass
  degrees to ENU yaw at this boundary) corrects the heading by a fixed
  fraction ``heading_gain`` of the wrapped innovation and the gyro bias b by
  ``gyro_bias_gain`` times it (time constant of the heading correction
  T_compass / heading_gain = 1 s at 5 Hz);
* position and velocity: a Kalman filter per world axis with states
  (position, velocity, acceleration bias), driven by the IMU specific force
  rotated to the world frame with the estimated heading, and corrected by
  GPS fixes. The bias state is a random walk: it absorbs the accelerometer
  bias (which would otherwise integrate into a velocity error of a tenth of
  a m/s) and follows it slowly as the hull turns. A fix taken at t_m and
  used at t is moved forward by the estimated velocity, z + v (t - t_m)
  (latency compensation). Both axes share one covariance (six numbers).

Readings go into an inbox (:meth:`Estimator.on_gps`, :meth:`Estimator.on_compass`)
stamped with the time they become available; :meth:`Estimator.update` uses those
available by its time. NaN or infinite readings are rejected with a logged
reason. The estimate is *stale* when no GPS fix has been measured for longer
than ``gps_timeout`` or no compass reading for ``compass_timeout`` (and until
the first of each arrives); it is still produced (dead reckoning), and the
consumer decides what to do with the flag.

:class:`PerfectEstimator` returns the true state with the same interface (for
controller tests and studies without sensor errors).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from hqp_caging.errors import ConfigError, StateError
from hqp_caging.interfaces.estimate import ESTIMATE_COLUMNS, StateEstimate
from hqp_caging.interfaces.geometry import compass_deg_to_yaw, wrap_angle
from hqp_caging.logutil import EpisodeLogger
from hqp_caging.sim.sensors import ImuSource
from hqp_caging.sim.vessel import Vessel

__all__ = [
    "ESTIMATE_COLUMNS",
    "Estimator",
    "EstimatorConfig",
    "PerfectEstimator",
    "StateEstimate",
]

logger = logging.getLogger(__name__)

_INF = float("inf")
_NAN = float("nan")
_PI = math.pi
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class EstimatorConfig:
    """Filter tuning and staleness thresholds.

    Attributes:
        gps_sigma: position noise the filter assumes per axis [m].
        accel_sigma: acceleration uncertainty of the motion model [m/s^2].
        accel_bias_sigma: random-walk rate of the acceleration bias [m/s^2/sqrt(s)].
        initial_accel_bias_sigma: initial acceleration-bias uncertainty [m/s^2].
        heading_gain: fraction of the compass innovation applied per reading, in (0, 1].
        gyro_bias_gain: gyro-bias correction per radian of compass innovation [1/s].
        gps_timeout: position is stale after this long without a fix [s].
        compass_timeout: heading is stale after this long without a reading [s].
        use_accelerometers: drive the motion model with the IMU specific force.
        initial_position_sigma: initial position uncertainty [m] (launch pose, GPS-grade).
        initial_velocity_sigma: initial velocity uncertainty [m/s] (launched at rest).
    """

    gps_sigma: float = 0.6
    accel_sigma: float = 0.1
    accel_bias_sigma: float = 0.005
    initial_accel_bias_sigma: float = 0.05
    heading_gain: float = 0.2
    gyro_bias_gain: float = 0.002
    gps_timeout: float = 2.0
    compass_timeout: float = 1.0
    use_accelerometers: bool = True
    initial_position_sigma: float = 1.0
    initial_velocity_sigma: float = 0.1

    def __post_init__(self) -> None:
        for name in (
            "gps_sigma",
            "accel_sigma",
            "accel_bias_sigma",
            "initial_accel_bias_sigma",
            "gps_timeout",
            "compass_timeout",
            "initial_position_sigma",
            "initial_velocity_sigma",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f"estimator.{name}", value, "must be a finite number > 0")
        if not (math.isfinite(self.heading_gain) and 0.0 < self.heading_gain <= 1.0):
            raise ConfigError("estimator.heading_gain", self.heading_gain, "must be in (0, 1]")
        if not (math.isfinite(self.gyro_bias_gain) and self.gyro_bias_gain >= 0.0):
            raise ConfigError("estimator.gyro_bias_gain", self.gyro_bias_gain, "must be >= 0")


class Estimator:
    """GPS + compass + IMU estimator of one vessel (see the module docstring).

    Args:
        config: tuning.
        imu: IMU to read at each update (None: no IMU, constant-velocity model).
        initial: initial guess (x [m], y [m], psi [rad]), e.g. the launch pose; if
            None, the first fix and the first compass reading initialise the
            filter and the estimate is NaN until then.
        t0: time of the initial guess [s].
        name: used in log messages.
    """

    columns = ESTIMATE_COLUMNS

    def __init__(
        self,
        config: EstimatorConfig | None = None,
        imu: ImuSource | None = None,
        initial: Sequence[float] | None = None,
        t0: float = 0.0,
        name: str = "estimator",
    ) -> None:
        self.config = EstimatorConfig() if config is None else config
        self.imu = imu
        self.name = name
        self._log = EpisodeLogger(logger, name)
        self._gps: deque[tuple[float, float, float, float]] = deque()
        self._compass: deque[tuple[float, float, float]] = deque()
        c = self.config
        self._t = float(t0)
        self._last_fix = -_INF
        self._last_heading = -_INF
        self._bias = 0.0
        self._r = 0.0
        self._vx = 0.0
        self._vy = 0.0
        self._bx = 0.0
        self._by = 0.0
        # shared covariance of (position, velocity, bias): p00 p01 p02 p11 p12 p22
        self._cov = (
            c.initial_position_sigma**2,
            0.0,
            0.0,
            c.initial_velocity_sigma**2,
            0.0,
            c.initial_accel_bias_sigma**2,
        )
        self._r_gps = c.gps_sigma**2
        if initial is None:
            self._x = self._y = self._psi = _NAN
            self._have_position = self._have_heading = False
        else:
            if len(initial) != 3 or not all(math.isfinite(v) for v in initial):
                raise ConfigError("estimator.initial", initial, "expected finite (x, y, psi)")
            self._x, self._y = float(initial[0]), float(initial[1])
            self._psi = wrap_angle(float(initial[2]))
            self._have_position = self._have_heading = True
        self.estimate = self._make_estimate(self._t)

    # ------------------------------------------------------------- inbox
    def on_gps(self, t_meas: float, t_avail: float, x: float, y: float) -> bool:
        """Queue a GPS fix (x, y) [m] measured at ``t_meas`` and usable from ``t_avail`` [s].

        Returns:
            False (and logs why) if any value is NaN or infinite.
        """
        if not (
            math.isfinite(x)
            and math.isfinite(y)
            and math.isfinite(t_meas)
            and math.isfinite(t_avail)
        ):
            self._log.report("gps", "GPS fix (%r, %r) at t=%r rejected: not finite", x, y, t_meas)
            return False
        if self._log.episodes:
            self._log.clear("gps")
        self._gps.append((t_avail, t_meas, x, y))
        return True

    def on_compass(self, t_meas: float, t_avail: float, heading_deg: float) -> bool:
        """Queue a compass heading [deg, clockwise from north] measured at ``t_meas`` [s].

        Returns:
            False (and logs why) if any value is NaN or infinite.
        """
        if not (math.isfinite(heading_deg) and math.isfinite(t_meas) and math.isfinite(t_avail)):
            self._log.report(
                "compass", "compass heading %r at t=%r rejected: not finite", heading_deg, t_meas
            )
            return False
        if self._log.episodes:
            self._log.clear("compass")
        self._compass.append((t_avail, t_meas, compass_deg_to_yaw(heading_deg)))
        return True

    # ------------------------------------------------------------ update
    def update(self, t: float) -> StateEstimate:
        """Propagate to ``t`` [s], fuse the readings available by then, return the estimate.

        Raises:
            StateError: if ``t`` is not finite or goes backwards.
        """
        if not math.isfinite(t) or t < self._t:
            raise StateError("t", t, f"must be finite and >= the last update time {self._t}")
        c = self.config
        dt = t - self._t
        self._t = t
        # ---- IMU
        ax = ay = 0.0
        imu = self.imu
        if imu is not None:
            n, g, mx, my, _ = imu.take()
            if n:
                if math.isfinite(g + mx + my):
                    if self._log.episodes:
                        self._log.clear("imu")
                    self._r = g - self._bias
                    if c.use_accelerometers:
                        ax, ay = mx, my
                else:
                    self._log.report(
                        "imu", "IMU interval rejected: not finite (%r, %r, %r)", g, mx, my
                    )
        # ---- heading: integrate the gyro, correct with the compass
        psi = self._psi
        r = self._r
        if self._have_heading:
            psi += r * dt
            if psi > _PI or psi <= -_PI:
                psi = wrap_angle(psi)
        q = self._compass
        while q and q[0][0] <= t:
            _, t_meas, yaw = q.popleft()
            if not self._have_heading:
                psi = yaw
                self._have_heading = True
            else:
                e = math.remainder(yaw - (psi - r * (t - t_meas)), _TWO_PI)
                psi = wrap_angle(psi + c.heading_gain * e)
                self._bias -= c.gyro_bias_gain * e
            if t_meas > self._last_heading:
                self._last_heading = t_meas
        self._psi = psi
        # ---- position / velocity / bias: predict
        x, y, vx, vy, bx, by = self._x, self._y, self._vx, self._vy, self._bx, self._by
        if self._have_position and dt > 0.0:
            if not self._have_heading:
                psi = 0.0
            cs = math.cos(psi)
            sn = math.sin(psi)
            awx = cs * ax - sn * ay - bx
            awy = sn * ax + cs * ay - by
            half = 0.5 * dt * dt
            x += vx * dt + half * awx
            y += vy * dt + half * awy
            vx += awx * dt
            vy += awy * dt
            p00, p01, p02, p11, p12, p22 = self._cov
            a00 = p00 + dt * p01 - half * p02
            a01 = p01 + dt * p11 - half * p12
            a02 = p02 + dt * p12 - half * p22
            a11 = p11 - dt * p12
            a12 = p12 - dt * p22
            qa = c.accel_sigma**2
            self._cov = (
                a00 + dt * a01 - half * a02 + qa * half * half,
                a01 - dt * a02 + qa * half * dt,
                a02,
                a11 - dt * a12 + qa * dt * dt,
                a12,
                p22 + c.accel_bias_sigma**2 * dt,
            )
        # ---- GPS: correct
        q2 = self._gps
        while q2 and q2[0][0] <= t:
            _, t_meas, zx, zy = q2.popleft()
            if not self._have_position:
                x, y = zx, zy
                self._have_position = True
            else:
                lag = t - t_meas
                ex = zx + vx * lag - x
                ey = zy + vy * lag - y
                p00, p01, p02, p11, p12, p22 = self._cov
                s_inv = 1.0 / (p00 + self._r_gps)
                k0, k1, k2 = p00 * s_inv, p01 * s_inv, p02 * s_inv
                x += k0 * ex
                y += k0 * ey
                vx += k1 * ex
                vy += k1 * ey
                bx += k2 * ex
                by += k2 * ey
                self._cov = (
                    p00 - k0 * p00,
                    p01 - k0 * p01,
                    p02 - k0 * p02,
                    p11 - k1 * p01,
                    p12 - k1 * p02,
                    p22 - k2 * p02,
                )
            if t_meas > self._last_fix:
                self._last_fix = t_meas
        self._x, self._y, self._vx, self._vy, self._bx, self._by = x, y, vx, vy, bx, by
        self.estimate = est = self._make_estimate(t)
        return est

    def _make_estimate(self, t: float) -> StateEstimate:
        c = self.config
        position_age = t - self._last_fix
        heading_age = t - self._last_heading
        stale = position_age > c.gps_timeout or heading_age > c.compass_timeout
        return StateEstimate(
            t,
            self._x,
            self._y,
            self._psi,
            self._vx if self._have_position else _NAN,
            self._vy if self._have_position else _NAN,
            self._r,
            position_age,
            heading_age,
            stale,
        )

    @property
    def gyro_bias(self) -> float:
        """Estimated gyro bias [rad/s]."""
        return self._bias

    @property
    def accel_bias(self) -> tuple[float, float]:
        """Estimated acceleration bias in the world frame (x, y) [m/s^2]."""
        return self._bx, self._by

    def __call__(self, t: float) -> tuple[float, ...]:
        """Scheduler layer: update at ``t`` [s] and return the estimate's row."""
        return self.update(t).row()


class PerfectEstimator:
    """The true state of a vessel, with the :class:`Estimator` interface; never stale.

    Args:
        vessel: the hull whose state is reported.
    """

    columns = ESTIMATE_COLUMNS

    def __init__(self, vessel: Vessel) -> None:
        self.vessel = vessel
        self.name = f"{vessel.name}.estimator"
        self.estimate = self.update(0.0)

    def update(self, t: float) -> StateEstimate:
        """The true state at ``t`` [s] (dense output inside the last step)."""
        x, y, psi, u, v, r = self.vessel.dense(t)
        c = math.cos(psi)
        s = math.sin(psi)
        self.estimate = est = StateEstimate(
            t, x, y, psi, c * u - s * v, s * u + c * v, r, 0.0, 0.0, False
        )
        return est

    def __call__(self, t: float) -> tuple[float, ...]:
        """Scheduler layer: update at ``t`` [s] and return the estimate's row."""
        return self.update(t).row()
