"""Water current and wind acting on the hulls.

Frame: world ENU (x east, y north) [m]. Current and wind are given as the
velocity of the water / air over ground, the direction they flow *toward*
[m/s]. Meteorological "wind from" directions belong at the I/O boundary:
:func:`wind_velocity_from` converts them.

The current enters the hull model through the relative velocity
nu_r = nu - nu_c (and its time derivative, for the added-mass term); the wind
as a force and a moment that depend on the hull's velocity relative to the air
(:class:`hqp_caging.sim.vessel.Vessel`). Fields are uniform in space here;
models take the position so that a spatial field can replace them.

The world calls :meth:`Environment.advance` once per dynamics step and samples
the fields at each hull's position at the start of the step (zero-order hold
over the step: the fields vary over seconds to minutes, the step is 0.1 s).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from hqp_caging.errors import ConfigError
from hqp_caging.errors import require_finite as _finite
from hqp_caging.errors import require_nonnegative as _nonnegative
from hqp_caging.errors import require_positive as _positive
from hqp_caging.sim.noise import NoiseStream, make_rng

__all__ = [
    "ConstantCurrent",
    "ConstantWind",
    "CurrentModel",
    "Environment",
    "GustyWind",
    "HullEnv",
    "VaryingCurrent",
    "WindModel",
    "wind_velocity_from",
]


#: Fields held over one step at one hull: current (vx, vy) [m/s], its rate of change
#: (dvx/dt, dvy/dt) [m/s^2], wind (vx, vy) [m/s], current present, wind present.
HullEnv = tuple[float, float, float, float, float, float, bool, bool]


def wind_velocity_from(speed: float, from_compass_deg: float) -> tuple[float, float]:
    """World velocity (vx, vy) [m/s] of a wind of ``speed`` [m/s] blowing *from* a compass bearing.

    Args:
        speed: wind speed [m/s].
        from_compass_deg: direction the wind comes from, degrees clockwise from north.
    """
    toward = math.radians(90.0 - from_compass_deg) + math.pi
    return speed * math.cos(toward), speed * math.sin(toward)


class CurrentModel(Protocol):
    """A water-current field."""

    def sample(self, t: float, x: float, y: float) -> tuple[float, float, float, float]:
        """Current (vx, vy) [m/s] and its time derivative (dvx/dt, dvy/dt) [m/s^2] at (x, y) [m]."""
        ...

    def advance(self, t: float, h: float) -> None:
        """Move any internal random state from time ``t`` to ``t + h`` [s]."""
        ...


class WindModel(Protocol):
    """A wind field."""

    def sample(self, t: float, x: float, y: float) -> tuple[float, float]:
        """Wind velocity (vx, vy) [m/s] at (x, y) [m] and time ``t`` [s]."""
        ...

    def advance(self, t: float, h: float) -> None:
        """Move any internal random state (gusts) from ``t`` to ``t + h`` [s]."""
        ...


class ConstantCurrent:
    """A uniform, steady current.

    Args:
        vx: east component [m/s].
        vy: north component [m/s].
    """

    def __init__(self, vx: float = 0.0, vy: float = 0.0) -> None:
        self._v = (_finite("current.vx", vx), _finite("current.vy", vy), 0.0, 0.0)

    @property
    def velocity(self) -> tuple[float, float]:
        """The current (vx, vy) [m/s] (fixed at construction)."""
        return self._v[0], self._v[1]

    def sample(self, t: float, x: float, y: float) -> tuple[float, float, float, float]:
        """Current (vx, vy) [m/s] and zero rate of change."""
        return self._v

    def advance(self, t: float, h: float) -> None:
        """Nothing to advance."""


class VaryingCurrent:
    """A uniform current that drifts slowly around a mean, seeded.

    Each world axis adds ``components`` sinusoids with random phases and
    periods drawn log-uniformly in [min_period, max_period]; their amplitudes
    make the standard deviation of each axis equal to ``sigma``. The rate of
    change is exact (needed by the added-mass term M_A nu_c_dot).

    Args:
        vx: mean east component [m/s].
        vy: mean north component [m/s].
        sigma: standard deviation of each axis around the mean [m/s].
        min_period: shortest period [s].
        max_period: longest period [s].
        components: sinusoids per axis.
        seed: seed of the phases and periods.
    """

    def __init__(
        self,
        vx: float = 0.0,
        vy: float = 0.0,
        *,
        sigma: float = 0.05,
        min_period: float = 120.0,
        max_period: float = 600.0,
        components: int = 3,
        seed: int | np.random.SeedSequence | None = 0,
    ) -> None:
        self.vx = _finite("current.vx", vx)
        self.vy = _finite("current.vy", vy)
        self.sigma = _nonnegative("current.sigma", sigma)
        lo = _positive("current.min_period", min_period)
        hi = _positive("current.max_period", max_period)
        if hi < lo:
            raise ConfigError("current.max_period", max_period, "must be >= min_period")
        if not (isinstance(components, int) and components >= 1):
            raise ConfigError("current.components", components, "must be an integer >= 1")
        rng = make_rng(seed)
        amp = self.sigma * math.sqrt(2.0 / components)
        self._terms: list[tuple[float, float, float, int]] = []  # (amplitude, omega, phase, axis)
        for axis in (0, 1):
            periods = np.exp(rng.uniform(math.log(lo), math.log(hi), components))
            phases = rng.uniform(0.0, 2.0 * math.pi, components)
            for period, phase in zip(periods.tolist(), phases.tolist(), strict=True):
                self._terms.append((amp, 2.0 * math.pi / period, phase, axis))

    def sample(self, t: float, x: float, y: float) -> tuple[float, float, float, float]:
        """Current (vx, vy) [m/s] and its exact rate of change [m/s^2] at time ``t`` [s]."""
        v = [self.vx, self.vy]
        dv = [0.0, 0.0]
        for amp, omega, phase, axis in self._terms:
            arg = omega * t + phase
            v[axis] += amp * math.sin(arg)
            dv[axis] += amp * omega * math.cos(arg)
        return v[0], v[1], dv[0], dv[1]

    def advance(self, t: float, h: float) -> None:
        """Deterministic in time: nothing to advance."""


class ConstantWind:
    """A uniform, steady wind.

    Args:
        vx: east component of the air velocity [m/s].
        vy: north component of the air velocity [m/s].
    """

    def __init__(self, vx: float = 0.0, vy: float = 0.0) -> None:
        self._v = (_finite("wind.vx", vx), _finite("wind.vy", vy))

    @property
    def velocity(self) -> tuple[float, float]:
        """The wind (vx, vy) [m/s] (fixed at construction)."""
        return self._v

    def sample(self, t: float, x: float, y: float) -> tuple[float, float]:
        """Wind velocity (vx, vy) [m/s]."""
        return self._v

    def advance(self, t: float, h: float) -> None:
        """Nothing to advance."""


class GustyWind:
    """Mean wind plus gusts, seeded.

    Each world axis of the gust is an Ornstein-Uhlenbeck process (first-order
    Gauss-Markov) with standard deviation ``gust_sigma`` and correlation time
    ``gust_time_constant``, advanced with its exact discretisation
    g <- a g + sigma sqrt(1 - a^2) w, a = exp(-h / T_g), w ~ N(0, 1), so its
    statistics do not depend on the step.

    Args:
        vx: mean east component [m/s].
        vy: mean north component [m/s].
        gust_sigma: standard deviation of each gust axis [m/s].
        gust_time_constant: correlation time T_g [s].
        seed: seed of the gust process.
    """

    def __init__(
        self,
        vx: float = 0.0,
        vy: float = 0.0,
        *,
        gust_sigma: float = 1.0,
        gust_time_constant: float = 8.0,
        seed: int | np.random.SeedSequence | None = 0,
    ) -> None:
        self.vx = _finite("wind.vx", vx)
        self.vy = _finite("wind.vy", vy)
        self.gust_sigma = _nonnegative("wind.gust_sigma", gust_sigma)
        self.gust_time_constant = _positive("wind.gust_time_constant", gust_time_constant)
        self._noise = NoiseStream(make_rng(seed))
        # start in the stationary distribution
        self._gx = self.gust_sigma * self._noise.normal()
        self._gy = self.gust_sigma * self._noise.normal()
        self._h = -1.0
        self._a = 0.0
        self._b = 0.0

    def sample(self, t: float, x: float, y: float) -> tuple[float, float]:
        """Mean wind plus the current gust (vx, vy) [m/s]."""
        return self.vx + self._gx, self.vy + self._gy

    def advance(self, t: float, h: float) -> None:
        """Advance the gust process by ``h`` [s]."""
        if h != self._h:
            self._h = h
            self._a = math.exp(-h / self.gust_time_constant)
            self._b = self.gust_sigma * math.sqrt(1.0 - self._a * self._a)
        a, b = self._a, self._b
        self._gx = a * self._gx + b * self._noise.normal()
        self._gy = a * self._gy + b * self._noise.normal()


class Environment:
    """Current and wind together; calm water and still air by default.

    Args:
        current: current field (default: none).
        wind: wind field (default: none).
    """

    def __init__(self, current: CurrentModel | None = None, wind: WindModel | None = None) -> None:
        self.current: CurrentModel = ConstantCurrent() if current is None else current
        self.wind: WindModel = ConstantWind() if wind is None else wind
        self._steady: HullEnv | None = None
        if isinstance(self.current, ConstantCurrent) and isinstance(self.wind, ConstantWind):
            self._steady = self._pack(0.0, 0.0, 0.0)
        #: Fields that do not depend on position are sampled once per time for all hulls.
        self.uniform = isinstance(self.current, (ConstantCurrent, VaryingCurrent)) and isinstance(
            self.wind, (ConstantWind, GustyWind)
        )
        self._cache_t = math.nan
        self._cache: HullEnv = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, False)

    def _pack(self, t: float, x: float, y: float) -> HullEnv:
        cx, cy, dcx, dcy = self.current.sample(t, x, y)
        wx, wy = self.wind.sample(t, x, y)
        return (
            cx,
            cy,
            dcx,
            dcy,
            wx,
            wy,
            cx != 0.0 or cy != 0.0 or dcx != 0.0 or dcy != 0.0,
            wx != 0.0 or wy != 0.0,
        )

    def hull_env(self, t: float, x: float, y: float) -> HullEnv:
        """Fields for one hull over one step at (x, y) [m], time ``t`` [s] (:data:`HullEnv`)."""
        steady = self._steady
        if steady is not None:
            return steady
        if self.uniform:
            if t != self._cache_t:
                self._cache = self._pack(t, x, y)
                self._cache_t = t
            return self._cache
        return self._pack(t, x, y)

    def advance(self, t: float, h: float) -> None:
        """Advance the random parts of both fields from ``t`` to ``t + h`` [s]."""
        self.current.advance(t, h)
        self.wind.advance(t, h)
        self._cache_t = math.nan

    def current_at(self, t: float, x: float, y: float) -> tuple[float, float, float, float]:
        """Current (vx, vy) [m/s] and its rate of change [m/s^2] at (x, y) [m], time ``t`` [s]."""
        return self.current.sample(t, x, y)

    def wind_at(self, t: float, x: float, y: float) -> tuple[float, float]:
        """Wind velocity (vx, vy) [m/s] at (x, y) [m], time ``t`` [s]."""
        return self.wind.sample(t, x, y)
