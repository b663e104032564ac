"""Tracking the active target from its noisy position reports (boat side).

The floating object's GPS puck reports a fix about once a second with metre
noise and some latency. Each vessel runs a :class:`TargetTracker`: a
constant-velocity Kalman filter per axis (state east/north position [m] and
velocity [m/s], continuous white-acceleration process noise), stepped to each
fix's own measurement time and extrapolated to the time it is asked for, so
the belief neither lags a towed object (a first-order smoother of time
constant tau trails an object moving at v by v * tau) nor carries the report's
latency.

The default process noise ``accel_psd`` was chosen on recorded object tracks
with ``experiments/tracker_study.py`` (its figures are in docs/results.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError

__all__ = ["TargetTracker", "update_all"]


@dataclass
class TargetTracker:
    """Constant-velocity Kalman filter of the target's position (east, north).

    Args:
        noise_m: standard deviation of a report, per axis [m].
        accel_psd: process noise, the power spectral density of the target's
            unmodelled acceleration per axis [m^2/s^3].
        initial_speed_std: prior standard deviation of the velocity [m/s].
        max_extrapolation_s: :meth:`position` extrapolates the last estimate by
            at most this long [s] (a silent puck is not dead-reckoned away).

    Raises:
        ConfigError: a parameter is not finite, or not > 0 (``noise_m`` >= 0; a
            zero is floored at 1 mm, which keeps the filter well posed).
    """

    noise_m: float = 1.0
    accel_psd: float = 0.003
    initial_speed_std: float = 1.0
    max_extrapolation_s: float = 2.0
    t: float = math.nan
    x: FloatArray = field(default_factory=lambda: np.zeros(4))
    cov: FloatArray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        for name in ("accel_psd", "initial_speed_std", "max_extrapolation_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"tracker.{name}", value, "must be a finite number > 0")
        if not (math.isfinite(self.noise_m) and self.noise_m >= 0.0):
            raise ConfigError("tracker.noise_m", self.noise_m, "must be a finite number >= 0")
        self.noise_m = max(self.noise_m, 1e-3)
        self._r = math.nan  # the report variance that _ri holds
        self._ri = np.zeros((2, 2))
        self._f = np.eye(4)
        self._qm = np.zeros((4, 4))

    @property
    def has_fix(self) -> bool:
        """True once a report has been taken."""
        return not math.isnan(self.t)

    def update(self, x: float, y: float, t: float) -> bool:
        """Take a report (x, y) [m] measured at ``t`` [s]; return True if it was used.

        Non-finite reports and reports not newer than the last one are ignored.
        """
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(t)):
            return False
        r = self.noise_m**2
        if not self.has_fix:
            self.x = np.array([x, y, 0.0, 0.0])
            s2 = self.initial_speed_std**2
            self.cov = np.diag([r, r, s2, s2])
            self.t = t
            return True
        dt = t - self.t
        if dt <= 0.0:
            return False
        # the transition and process-noise matrices: their constant entries kept,
        # the dt-dependent ones written in place (the same arrays as built anew)
        f = self._f
        f[0, 2] = f[1, 3] = dt
        q = self.accel_psd
        q11, q12, q22 = q * dt**3 / 3.0, q * dt**2 / 2.0, q * dt
        qm = self._qm
        qm[0, 0] = qm[1, 1] = q11
        qm[0, 2] = qm[1, 3] = qm[2, 0] = qm[3, 1] = q12
        qm[2, 2] = qm[3, 3] = q22
        xp = f @ self.x
        pp = f @ self.cov @ f.T + qm
        if r != self._r:
            self._ri = np.array([[r, 0.0], [0.0, r]])
            self._r = r
        s = pp[:2, :2] + self._ri  # + r I
        gain = pp[:, :2] @ np.linalg.inv(s)
        self.x = xp + gain @ (np.array([x, y]) - xp[:2])
        self.cov = pp - gain @ pp[:2, :]
        self.cov = 0.5 * (self.cov + self.cov.T)
        self.t = t
        return True

    def position(self, t: float) -> tuple[float, float]:
        """Estimated position at ``t`` [s] [m] (extrapolated at most ``max_extrapolation_s``)."""
        h = min(max(t - self.t, 0.0), self.max_extrapolation_s) if self.has_fix else 0.0
        x, y, vx, vy = self.x.tolist()
        return (x + vx * h, y + vy * h)

    def position_and_velocity(self, t: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """:meth:`position` at ``t`` [s] [m] and :attr:`velocity` [m/s], from one state read."""
        h = min(max(t - self.t, 0.0), self.max_extrapolation_s) if self.has_fix else 0.0
        x, y, vx, vy = self.x.tolist()
        return (x + vx * h, y + vy * h), (vx, vy)

    def position_std(self, t: float) -> float:
        """Standard deviation [m] of :meth:`position` at ``t`` [s] along its most uncertain axis.

        The square root of the largest eigenvalue of the position covariance
        extrapolated as :meth:`position` is (the velocity's uncertainty and the
        process noise over the extrapolation added); 0 before the first report.
        """
        if not self.has_fix:
            return 0.0
        h = min(max(t - self.t, 0.0), self.max_extrapolation_s)
        p = self.cov
        qh = self.accel_psd * h**3 / 3.0
        a = p[0, 0] + 2.0 * h * p[0, 2] + h * h * p[2, 2] + qh
        d = p[1, 1] + 2.0 * h * p[1, 3] + h * h * p[3, 3] + qh
        b = p[0, 1] + h * (p[0, 3] + p[2, 1]) + h * h * p[2, 3]
        top = 0.5 * (a + d) + math.sqrt(0.25 * (a - d) ** 2 + b * b)
        return math.sqrt(max(top, 0.0))

    def same_state(self, other: TargetTracker) -> bool:
        """Whether ``other`` has this tracker's parameters and state, bit for bit.

        Two such trackers given the same report end in the same state (the
        update is deterministic): see :func:`update_all`.
        """
        return (
            self.noise_m == other.noise_m
            and self.accel_psd == other.accel_psd
            and self.initial_speed_std == other.initial_speed_std
            and self.max_extrapolation_s == other.max_extrapolation_s
            and (self.t == other.t or (math.isnan(self.t) and math.isnan(other.t)))
            and self.x.tobytes() == other.x.tobytes()
            and self.cov.tobytes() == other.cov.tobytes()
        )

    def copy_state(self, other: TargetTracker) -> None:
        """Take ``other``'s state (time [s], estimate [m, m/s] and covariance), as copies."""
        self.t = other.t
        self.x = other.x.copy()
        self.cov = other.cov.copy()

    @property
    def velocity(self) -> tuple[float, float]:
        """Estimated velocity over ground (east, north) [m/s]."""
        _, _, vx, vy = self.x.tolist()
        return (vx, vy)


def update_all(trackers: Sequence[TargetTracker], x: float, y: float, t: float) -> None:
    """Give every tracker the report (x, y) [m] measured at ``t`` [s].

    A tracker in the same state as the first one (:meth:`TargetTracker.same_state`:
    in the simulator both vessels hear the same puck from the same start)
    takes the first one's new state instead of computing it again: the same
    floats, the update being deterministic.
    """
    if not trackers:
        return
    first, rest = trackers[0], trackers[1:]
    twins = [tracker.same_state(first) for tracker in rest]
    first.update(x, y, t)
    for tracker, twin in zip(rest, twins, strict=True):
        if twin:
            tracker.copy_state(first)
        else:
            tracker.update(x, y, t)
