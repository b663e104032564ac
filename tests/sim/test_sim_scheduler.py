"""Multi-rate scheduler: rates, ordering, sampling between steps, recording, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hqp_caging.errors import ConfigError, StateError
from hqp_caging.sim import Priority, Scheduler, Vessel, World
from hqp_caging.sim.scheduler import Row


def _scheduler(dt: float = 0.1) -> tuple[Scheduler, Vessel]:
    vessel = Vessel("hull")
    return Scheduler(World([vessel], dt=dt)), vessel


def test_each_layer_runs_at_its_own_rate() -> None:
    """Each layer runs at its own rate.

    Over 10 s, layers at 1, 2, 5, 10 and 100 Hz run 10, 20, 50, 100 and 1000 times (plus the
    call at t = 0), at exact multiples of their periods.
    """
    sched, _ = _scheduler()
    calls: dict[str, list[float]] = {}
    for name, rate, sampling in (
        ("merger", 1.0, False),
        ("gps", 2.0, True),
        ("compass", 5.0, True),
        ("control", 10.0, False),
        ("imu", 100.0, True),
    ):
        calls[name] = []

        def fn(t: float, log: list[float] = calls[name]) -> None:
            log.append(t)

        sched.add_layer(name, rate, fn, sampling=sampling)
    sched.run(10.0)
    for name, rate in (("merger", 1), ("gps", 2), ("compass", 5), ("control", 10), ("imu", 100)):
        ts = np.array(calls[name])
        boundary = name in ("merger", "control")
        expected = 10 * rate if boundary else 10 * rate + 1  # boundary layers of t = 10 not yet
        assert ts.size == expected
        assert np.allclose(ts, np.arange(ts.size) / rate, atol=1e-12)


def test_layers_due_together_run_in_priority_order() -> None:
    """Layers due at the same tick run in priority order.

    At a shared tick the estimator runs before the mission layer, which runs before the
    controller, whatever the registration order.
    """
    sched, _ = _scheduler()
    order: list[str] = []
    sched.add_layer("control", 10.0, lambda t: order.append("control"), priority=Priority.CONTROL)
    sched.add_layer("mission", 1.0, lambda t: order.append("mission"), priority=Priority.MISSION)
    sched.add_layer("est", 10.0, lambda t: order.append("est"), priority=Priority.ESTIMATOR)
    sched.run(0.1)
    assert order == ["est", "mission", "control"]


def test_sampling_layers_read_the_state_between_steps() -> None:
    """Sampling layers read the dense output between dynamics steps.

    A 100 Hz sampling layer on a 0.1 s world sees times between steps and reads the dense
    output there: positions increase smoothly, not in 0.1 s stairs.
    """
    sched, vessel = _scheduler(0.1)
    vessel.reset((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    xs: list[tuple[float, float]] = []
    sched.add_layer("probe", 100.0, lambda t: xs.append((t, vessel.dense(t)[0])), sampling=True)
    sched.run(1.0)
    t, x = np.array(xs).T
    assert t.size == 101
    assert np.all(np.diff(x) > 0.0)
    assert np.allclose(np.diff(x), np.diff(x).mean(), rtol=0.05)


def test_sampling_layers_run_before_the_boundary_layers_of_the_same_time() -> None:
    """A sensor sampled at t is available to an estimator running at the same t."""
    sched, _ = _scheduler()
    seen: list[float] = []
    latest = [-1.0]
    sched.add_layer("sensor", 5.0, lambda t: latest.__setitem__(0, t), sampling=True)
    sched.add_layer("est", 10.0, lambda t: seen.append(t - latest[0]))
    sched.run(2.0)
    assert max(seen) == pytest.approx(0.1)
    assert seen[::2] == pytest.approx([0.0] * len(seen[::2]), abs=1e-12)


def test_rows_are_recorded_per_layer() -> None:
    """Rows returned by a layer form its time series, one row per call, with its columns."""
    sched, _ = _scheduler()
    sched.add_layer("sq", 2.0, lambda t: (t, t * t), columns=("t", "t2"))
    sched.run(5.0)
    series = sched.series("sq")
    assert len(series) == 10
    assert series.array().shape == (10, 2)
    assert np.allclose(series["t2"], series.t**2)


def test_an_external_layer_can_command_the_world() -> None:
    """An externally supplied 1 Hz layer that sets actuator commands moves the hull."""
    sched, vessel = _scheduler()

    def mission(t: float) -> Row:
        vessel.set_actuators(1.0, 1.0, 0.0)
        return (t,)

    sched.add_layer("mission", 1.0, mission, priority=Priority.MISSION)
    sched.run(10.0)
    assert vessel.nu[0] > 0.5
    assert len(sched.series("mission")) == 10


def test_layer_added_later_starts_at_its_next_slot() -> None:
    """A layer registered at t = 2.35 s with 1 Hz first runs at t = 3 s."""
    sched, _ = _scheduler(0.05)
    sched.run(2.35)
    ts: list[float] = []
    sched.add_layer("late", 1.0, lambda t: ts.append(t))
    sched.run(2.0)
    assert ts == pytest.approx([3.0, 4.0])


def test_boundary_layer_off_the_step_grid_is_rejected() -> None:
    """A boundary layer off the step grid is rejected; a sampling one is not.

    A boundary layer whose period is not a whole number of steps raises ConfigError naming
    it; the same rate is accepted as a sampling layer.
    """
    sched, _ = _scheduler(0.1)
    with pytest.raises(ConfigError, match=r"ctrl\.rate_hz"):
        sched.add_layer("ctrl", 3.0, lambda t: None)
    sched.add_layer("sensor", 3.0, lambda t: None, sampling=True)
    assert "sensor" in sched.names


@pytest.mark.parametrize("rate", [0.0, -1.0, math.nan])
def test_bad_rate_is_rejected(rate: float) -> None:
    """A zero, negative or NaN rate raises ConfigError naming the layer's rate."""
    sched, _ = _scheduler()
    with pytest.raises(ConfigError, match=r"x\.rate_hz"):
        sched.add_layer("x", rate, lambda t: None)


def test_duplicate_or_unknown_layer_names_are_rejected() -> None:
    """Registering a name twice, or asking for an unknown series, raises ConfigError."""
    sched, _ = _scheduler()
    sched.add_layer("a", 1.0, lambda t: None)
    with pytest.raises(ConfigError, match="duplicate"):
        sched.add_layer("a", 2.0, lambda t: None)
    with pytest.raises(ConfigError, match="no such layer"):
        sched.series("b")


def test_row_of_the_wrong_width_is_a_state_error() -> None:
    """A layer returning a row that does not match its columns raises StateError naming it."""
    sched, _ = _scheduler()
    sched.add_layer("bad", 1.0, lambda t: (t, 1.0, 2.0), columns=("t", "x"))
    with pytest.raises(StateError, match=r"bad\.row"):
        sched.run(1.0)


def test_world_step_must_be_whole_microseconds() -> None:
    """A step that is not a whole number of microseconds raises ConfigError naming dt."""
    with pytest.raises(ConfigError, match="dt"):
        Scheduler(World([Vessel("a")], dt=1e-7))


def test_profiling_counts_calls() -> None:
    """With profile=True every layer's calls and the world's steps are counted."""
    vessel = Vessel("hull")
    sched = Scheduler(World([vessel], dt=0.1), profile=True)
    sched.add_layer("a", 10.0, lambda t: None)
    sched.add_layer("s", 100.0, lambda t: None, sampling=True)
    sched.run(1.0)
    stats = {s.name: s for s in sched.stats()}
    assert stats["world"].calls == 10
    assert stats["a"].calls == 10
    assert stats["s"].calls == 101
    assert all(s.seconds >= 0.0 for s in stats.values())
