"""Multi-rate scheduler: each layer at its own rate around a fixed-step world.

A *layer* is a callable ``fn(t) -> row | None`` run periodically at ``rate_hz``;
the rows it returns (tuples of floats whose first entry is t [s], one entry
per column) are appended to that layer's list of rows at the layer's own rate
(amortised O(1), no numpy array grows in the loop) and converted to an
(n, columns) array by :class:`TimeSeries` on demand. A layer may instead keep
its own record and hand the scheduler a function that returns it (the IMU
does: it evaluates its 100 Hz samples with numpy when asked).
Layers are supplied from outside with :meth:`Scheduler.add_layer`: the
simulator's own sensors, estimators and low-level controllers, and the mission
runner's supervisor + merger (1 Hz per boat) and peer link, all the same way.

Two kinds of layer:

* **boundary layers** (``sampling=False``: estimator, merger, controller, peer
  link) may change the world (set actuator commands). They run on the dynamics
  grid, so their period must be a whole number of dynamics steps; layers due
  at the same time run in ``priority`` order (then registration order):
  :data:`Priority.ESTIMATOR` < :data:`Priority.PEER` < :data:`Priority.MISSION`
  < :data:`Priority.CONTROL`, so a controller uses the merger's command of the
  same tick and the estimate of the same tick.
* **sampling layers** (``sampling=True``: GPS, compass, IMU, recorders) only
  read the world. They may run at any rate: after each step, every sampling
  event in (t_k, t_k+1] runs, reading the state at its own time from the hulls'
  dense output (:meth:`hqp_caging.sim.vessel.Vessel.dense`). They run before the
  boundary layers of t_k+1, so a 10 Hz estimator sees the IMU samples up to and
  including its own time. Sampling layers must not depend on one another
  within a step.

Times are counted in integer microseconds, so rates such as 100 Hz and 0.05 s
steps never drift apart; a period that is not a whole number of microseconds
is rounded to the nearest one.

Order of one step: boundary layers due at t_k, then ``world.step()`` to t_k+1,
then sampling layers due in (t_k, t_k+1]. The first :meth:`Scheduler.run_until`
also runs the sampling layers due at the start time first.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError, StateError

__all__ = [
    "TICKS_PER_SECOND",
    "BatchLayerFn",
    "Layer",
    "LayerFn",
    "LayerStats",
    "Priority",
    "Row",
    "Scheduler",
    "Steppable",
    "TimeSeries",
]

#: Scheduler time resolution: 1 microsecond.
TICKS_PER_SECOND = 1_000_000
_NEVER = 1 << 62

#: One recorded row; the first entry is the time [s].
Row = tuple[float, ...]
#: A layer callable: ``fn(t) -> row or None``, t [s].
LayerFn = Callable[[float], Row | None]
#: A batch sampling layer: ``fn(times) -> values``, called once per step with its due
#: times [s]; returns the rows of all times concatenated (len(times) * columns values).
BatchLayerFn = Callable[[list[float]], Sequence[float]]


class Priority:
    """Default priorities of boundary layers due at the same time (lower runs first)."""

    ESTIMATOR = 100
    PEER = 150
    MISSION = 200
    CONTROL = 300
    DEFAULT = 500


class Layer(Protocol):
    """An object that can be registered as a layer (``add_layer(layer.name, rate, layer)``)."""

    name: str
    columns: tuple[str, ...]

    def __call__(self, t: float) -> Row | None:
        """Run at time ``t`` [s]; return a row to record or None."""
        ...


class Steppable(Protocol):
    """What the scheduler needs from the world."""

    dt: float
    t: float

    def step(self) -> None:
        """Advance by one step ``dt`` [s]."""
        ...


@dataclass
class LayerStats:
    """Calls and wall time of one layer (with ``profile=True``).

    Attributes:
        name: layer name.
        calls: number of calls.
        seconds: wall time spent in the layer [s].
    """

    name: str
    calls: int = 0
    seconds: float = 0.0


class TimeSeries:
    """Rows recorded by one layer.

    Args:
        name: layer name.
        columns: column names; the first is ``"t"``.
        rows: the recorded rows (a list of tuples, shared, not copied) or an array
            of shape (n, len(columns)).
    """

    def __init__(self, name: str, columns: Sequence[str], rows: list[Row] | FloatArray) -> None:
        self.name = name
        self.columns = tuple(columns)
        self.rows = rows

    def __len__(self) -> int:
        return len(self.rows)

    def array(self) -> FloatArray:
        """All rows as a float array of shape (n, len(columns)) (a copy)."""
        out = np.array(self.rows, dtype=np.float64)
        return out.reshape(-1, len(self.columns))

    def __getitem__(self, column: str) -> FloatArray:
        """One column as a float array.

        Raises:
            StateError: for an unknown column name.
        """
        try:
            k = self.columns.index(column)
        except ValueError:
            raise StateError("column", column, f"not in {self.columns}") from None
        return self.array()[:, k]

    @property
    def t(self) -> FloatArray:
        """The time column [s]."""
        return self["t"]


@dataclass
class _Entry:
    name: str
    fn: LayerFn
    period: int
    next_tick: int
    priority: int
    sampling: bool
    record: bool
    seq: int
    columns: tuple[str, ...]
    batch: BatchLayerFn | None = None
    series: Callable[[], TimeSeries] | None = None
    rows: list[Row] = field(default_factory=list)
    stats: LayerStats = field(default_factory=lambda: LayerStats(""))


class Scheduler:
    """Runs a world and its layers, each at its own rate.

    Args:
        world: the fixed-step world (:class:`hqp_caging.sim.world.World`).
        profile: measure the wall time of every layer and of the world steps.

    Raises:
        ConfigError: if the world's step is not a whole number of microseconds.
    """

    def __init__(self, world: Steppable, *, profile: bool = False) -> None:
        self.world = world
        ticks = world.dt * TICKS_PER_SECOND
        if not (math.isfinite(ticks) and ticks >= 1.0 and abs(ticks - round(ticks)) < 1e-6):
            raise ConfigError("dt", world.dt, "must be a whole number of microseconds >= 1 us")
        self._dt_ticks = round(ticks)
        self._now = round(world.t * TICKS_PER_SECOND)
        self._boundary: list[_Entry] = []
        self._sampling: list[_Entry] = []
        self._by_name: dict[str, _Entry] = {}
        self._started = False
        self._next_boundary = self._now
        self._next_sampling = self._now
        self.profile = profile
        self.world_stats = LayerStats("world")

    # ------------------------------------------------------------ layers
    def add_layer(
        self,
        name: str,
        rate_hz: float,
        fn: LayerFn,
        *,
        columns: Sequence[str] = ("t",),
        priority: int = Priority.DEFAULT,
        sampling: bool = False,
        phase: float = 0.0,
        record: bool = True,
        series: Callable[[], TimeSeries] | None = None,
    ) -> None:
        """Register a layer.

        Args:
            name: unique name, e.g. ``"port.merger"``.
            rate_hz: call rate [Hz].
            fn: ``fn(t) -> row | None``; rows are recorded when ``record``.
            columns: names of the row entries (first ``"t"``).
            priority: order among boundary layers due at the same time (lower first).
            sampling: True for read-only layers that may run between dynamics steps.
            phase: time of the first call after t = 0 [s], in [0, period).
            record: keep the rows the layer returns.
            series: for a layer that keeps its own record: returns its time series
                (then :meth:`series` asks it instead of the scheduler's rows).

        Raises:
            ConfigError: naming the field, for a duplicate name, a rate that is not
                > 0, a phase outside [0, period), or a boundary layer whose period
                (or phase) is not a whole number of dynamics steps.
        """
        if name in self._by_name:
            raise ConfigError("layer.name", name, "duplicate layer name")
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ConfigError(f"{name}.rate_hz", rate_hz, "must be a finite rate > 0 [Hz]")
        period = round(TICKS_PER_SECOND / rate_hz)
        if period < 1:
            raise ConfigError(f"{name}.rate_hz", rate_hz, "period below 1 us")
        if not (math.isfinite(phase) and 0.0 <= phase * TICKS_PER_SECOND < period):
            raise ConfigError(f"{name}.phase", phase, "must be in [0, period) [s]")
        phase_ticks = round(phase * TICKS_PER_SECOND)
        if not sampling and (period % self._dt_ticks or phase_ticks % self._dt_ticks):
            raise ConfigError(
                f"{name}.rate_hz",
                rate_hz,
                f"a boundary layer's period and phase must be whole multiples of the dynamics "
                f"step {self.world.dt} s (only sampling layers may run between steps)",
            )
        now = self._now
        k = max(0, -(-(now - phase_ticks) // period))
        next_tick = phase_ticks + k * period
        entry = _Entry(
            name=name,
            fn=fn,
            period=period,
            next_tick=next_tick,
            priority=int(priority),
            sampling=sampling,
            record=record,
            seq=len(self._by_name),
            columns=tuple(columns),
            series=series,
            stats=LayerStats(name),
        )
        self._by_name[name] = entry
        if sampling:
            self._sampling.append(entry)
            self._next_sampling = min(e.next_tick for e in self._sampling)
        else:
            self._boundary.append(entry)
            self._boundary.sort(key=lambda e: (e.priority, e.seq))
            self._next_boundary = min(e.next_tick for e in self._boundary)

    def add_batch_layer(
        self,
        name: str,
        rate_hz: float,
        fn: BatchLayerFn,
        *,
        columns: Sequence[str] = ("t",),
        phase: float = 0.0,
        record: bool = True,
        series: Callable[[], TimeSeries] | None = None,
    ) -> None:
        """Register a sampling layer that handles all its due times of a step in one call.

        Same timing as ``add_layer(..., sampling=True)``: ``fn`` receives the list
        of its due times in (t_k, t_k+1] [s], in order, and returns one row per
        time, concatenated (or keeps its own record, see ``series`` in
        :meth:`add_layer`). This saves one call per sample for fast sensors (the
        100 Hz IMU).

        Raises:
            ConfigError: as :meth:`add_layer`.
        """

        def _single(t: float) -> Row | None:
            values = fn([t])
            return tuple(values) if len(values) else None

        self.add_layer(
            name,
            rate_hz,
            _single,
            columns=columns,
            sampling=True,
            phase=phase,
            record=record,
            series=series,
        )
        self._by_name[name].batch = fn

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the registered layers, in registration order."""
        return tuple(self._by_name)

    @property
    def t(self) -> float:
        """Current time [s]."""
        return self._now / TICKS_PER_SECOND

    def series(self, name: str) -> TimeSeries:
        """Time series recorded by layer ``name``.

        Raises:
            ConfigError: if no layer has that name.
        """
        entry = self._by_name.get(name)
        if entry is None:
            raise ConfigError("layer", name, f"no such layer; have {list(self._by_name)}")
        if entry.series is not None:
            return entry.series()
        return TimeSeries(name, entry.columns, entry.rows)

    def stats(self) -> list[LayerStats]:
        """Profiling counters: the world first, then every layer."""
        return [self.world_stats, *(e.stats for e in self._by_name.values())]

    # ------------------------------------------------------------- running
    def run(self, duration: float) -> None:
        """Run for ``duration`` [s] (rounded down to whole steps)."""
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ConfigError("duration", duration, "must be a finite time >= 0 [s]")
        self.run_until(self.t + duration)

    def run_until(self, t_end: float) -> None:
        """Run until the world time reaches ``t_end`` [s] (whole steps; see module docstring)."""
        if not math.isfinite(t_end):
            raise ConfigError("t_end", t_end, "must be finite [s]")
        end = round(t_end * TICKS_PER_SECOND)
        if not self._started:
            self._started = True
            if self._sampling and self._next_sampling <= self._now:
                self._run_sampling(self._now)
        world = self.world
        dt_ticks = self._dt_ticks
        profile = self.profile
        while self._now + dt_ticks <= end:
            if self._now >= self._next_boundary:
                self._run_boundary(self._now)
            if profile:
                t0 = time.perf_counter()
                world.step()
                self.world_stats.seconds += time.perf_counter() - t0
                self.world_stats.calls += 1
            else:
                world.step()
            self._now += dt_ticks
            if self._now >= self._next_sampling:
                self._run_sampling(self._now)

    def _call(self, e: _Entry, tick: int) -> None:
        t = tick / TICKS_PER_SECOND
        if self.profile:
            t0 = time.perf_counter()
            row = e.fn(t)
            e.stats.seconds += time.perf_counter() - t0
            e.stats.calls += 1
        else:
            row = e.fn(t)
        if row is not None and e.record:
            self._store(e, row)

    @staticmethod
    def _store(e: _Entry, row: Sequence[float]) -> None:
        if len(row) != len(e.columns):
            raise StateError(f"{e.name}.row", row, f"expected {len(e.columns)} values {e.columns}")
        e.rows.append(tuple(row))

    def _run_boundary(self, now: int) -> None:
        nxt = _NEVER
        profile = self.profile
        t = now / TICKS_PER_SECOND
        for e in self._boundary:
            if e.next_tick <= now:
                if profile:
                    self._call(e, now)
                else:
                    row = e.fn(t)
                    if row is not None and e.record:
                        if len(row) != len(e.columns):
                            self._store(e, row)  # raises
                        e.rows.append(row)
                e.next_tick += e.period
                if e.next_tick <= now:  # a late layer: skip to the next slot
                    e.next_tick += -(-(now + 1 - e.next_tick) // e.period) * e.period
            if e.next_tick < nxt:
                nxt = e.next_tick
        self._next_boundary = nxt

    def _run_sampling(self, now: int) -> None:
        nxt = _NEVER
        profile = self.profile
        tps = TICKS_PER_SECOND
        store = self._store
        for e in self._sampling:
            tick = e.next_tick
            period = e.period
            if tick <= now:
                if e.batch is not None:
                    times = [k / tps for k in range(tick, now + 1, period)]
                    tick += len(times) * period
                    if profile:
                        t0 = time.perf_counter()
                        values = e.batch(times)
                        e.stats.seconds += time.perf_counter() - t0
                        e.stats.calls += len(times)
                    else:
                        values = e.batch(times)
                    if values and e.record and e.series is None:
                        if len(values) != len(times) * len(e.columns):
                            raise StateError(
                                f"{e.name}.rows",
                                len(values),
                                f"expected {len(times)} rows of {len(e.columns)} values",
                            )
                        ncols = len(e.columns)
                        e.rows.extend(
                            tuple(values[i : i + ncols]) for i in range(0, len(values), ncols)
                        )
                elif profile:
                    while tick <= now:
                        self._call(e, tick)
                        tick += period
                else:
                    fn = e.fn
                    record = e.record
                    ncols = len(e.columns)
                    rows = e.rows
                    while tick <= now:
                        row = fn(tick / tps)
                        if record and row is not None:
                            if len(row) != ncols:
                                store(e, row)  # raises
                            rows.append(row)
                        tick += period
                e.next_tick = tick
            if tick < nxt:
                nxt = tick
        self._next_sampling = nxt
