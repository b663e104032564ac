"""NSB merger (paper eq. 2-5): composition, saturation, set-based activation, singularities."""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hqp_caging.app.bench import BenchState
from hqp_caging.control.merger import (
    FallbackEvent,
    MergeResult,
    VelocityLimits,
    evaluate_tasks,
    make_result,
)
from hqp_caging.control.nsb import NSBMerger, compose
from hqp_caging.control.tasks import (
    BarycenterTask,
    CollisionTask,
    CrossTask,
    DistanceTask,
    EqualityTask,
    OrientationTask,
    Task,
)
from hqp_caging.control.tasks.task import Row
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import Vec4
from tests.control.nsb_reference import NSBMerger as GenericNSB
from tests.control.strategies import bench_states

UNBOUNDED = VelocityLimits(v_max=1e6)


def paper_tasks(goal: tuple[float, float], angle: float, axis: float = math.pi / 2) -> list[Task]:
    return [
        CollisionTask(),
        DistanceTask(),
        CrossTask(axis=axis),
        OrientationTask(desired=angle),
        BarycenterTask(desired=goal),
    ]


def test_two_orthogonal_tasks_equal_stacked_pseudo_inverse() -> None:
    """Orientation and barycenter rows are orthogonal: v_NSB = [J_o; J_b]^+ [x_o; x_b]."""
    p = np.array([0.0, 0.0, 10.0, 0.0])
    tasks = [OrientationTask(desired=1.8), BarycenterTask(desired=(2.0, 3.0))]
    res = NSBMerger(saturate=False).merge(tasks, p)
    evs = [t.evaluate(p) for t in tasks]
    J = np.vstack([e.jacobian for e in evs])
    x = np.concatenate([e.target for e in evs])
    np.testing.assert_allclose(res.v, np.linalg.pinv(J) @ x, atol=1e-12)


def test_lower_priority_is_projected_into_higher_null_space() -> None:
    """A conflicting lower task cannot change the higher task's achieved rate (eq. 3)."""
    p = np.array([0.0, 0.0, 10.0, 0.0])
    high = [OrientationTask(desired=1.8)]
    both = [*high, CrossTask(axis=0.0, bound=-100.0)]  # violated, asks for lateral motion
    merger = NSBMerger(saturate=False, activation="threshold")
    r_high = merger.merge(high, p)
    r_both = merger.merge(both, p)
    j_o = high[0].compute_jacobian(p)[0]
    assert "cross" in r_both.active
    assert j_o @ r_both.v == pytest.approx(j_o @ r_high.v, abs=1e-12)


@given(state=bench_states())
def test_saturation_keeps_every_vessel_within_bound(state) -> None:  # type: ignore[no-untyped-def]
    """With saturation on, |v_i| <= v_max for both vessels on any state."""
    res = NSBMerger().merge(state.tasks, state.p, state.limits)
    assert np.all(np.isfinite(res.v))
    assert max(res.speeds) <= state.limits.v_max + 1e-12


def test_saturation_cuts_lower_priority_first() -> None:
    """Far target + large turn: orientation keeps its full rate, barycenter is scaled."""
    p = np.array([0.0, 0.0, 10.0, 0.0])
    tasks = [OrientationTask(desired=math.pi / 2 + 0.05), BarycenterTask(desired=(5.0, 500.0))]
    sat = NSBMerger().merge(tasks, p)
    free = NSBMerger(saturate=False).merge(tasks, p)
    j_o = tasks[0].compute_jacobian(p)[0]
    assert sat.saturated
    assert max(sat.speeds) == pytest.approx(1.5, abs=1e-9)
    assert j_o @ sat.v == pytest.approx(j_o @ free.v, abs=1e-12)  # orientation untouched


class SeparationTarget(EqualityTask):
    """A user task: track a separation r_d (equality), same rows as the distance task."""

    def __init__(self, desired: float) -> None:
        super().__init__("separation", 1, 1.0, desired)

    def value(self, q: Vec4) -> tuple[float]:
        return (math.hypot(q[2] - q[0], q[3] - q[1]),)

    def rows(self, q: Vec4) -> tuple[Row]:
        r = self.value(q)[0]
        ux, uy = (q[2] - q[0]) / r, (q[3] - q[1]) / r
        return ((-ux, -uy, ux, uy),)


def test_directional_activation_switches_on_only_when_pushed_out() -> None:
    """r > 14 m activates the distance task only if the rest would not bring r back."""
    p = np.array([0.0, 0.0, 16.0, 0.0])
    j_r = np.array([-1.0, 0.0, 1.0, 0.0])
    merger = NSBMerger(saturate=False)
    # nothing below changes r: the distance task must act, at rate lambda (14 - r)
    idle = [DistanceTask(), OrientationTask(desired=math.pi / 2), BarycenterTask(desired=(8, 0))]
    res = merger.merge(idle, p)
    assert "distance" in res.active
    assert j_r @ res.v == pytest.approx(14.0 - 16.0)
    # a lower task already shrinks r faster than required: the distance task stays off
    shrink = [DistanceTask(), SeparationTarget(desired=10.0)]
    res = merger.merge(shrink, p)
    assert "distance" not in res.active
    assert j_r @ res.v == pytest.approx(10.0 - 16.0)
    # the paper's plain threshold rule switches it on regardless
    threshold = NSBMerger(saturate=False, activation="threshold")
    assert "distance" in threshold.merge(shrink, p).active


def test_coincident_vessels_give_finite_velocity() -> None:
    """Vessels on top of each other: damped inverse, no NaN, collision pushes apart."""
    p = np.array([5.0, 5.0, 5.0, 5.0])
    res = NSBMerger().merge(paper_tasks((20.0, 20.0), 0.5), p)
    assert np.all(np.isfinite(res.v))
    d_rate = (res.v[2] - res.v[0]) * 1.0  # fallback direction east
    assert d_rate > 0.0
    assert "collision" in res.active


def test_compose_of_nothing_is_zero() -> None:
    """No active block: zero velocity."""
    v, sat = compose([])
    assert v == (0.0, 0.0, 0.0, 0.0)
    assert not sat


def test_unknown_activation_rule_is_rejected() -> None:
    """An unknown activation mode is a ConfigError naming the field."""
    with pytest.raises(ConfigError, match="activation"):
        NSBMerger(activation="sometimes")  # type: ignore[arg-type]


@settings(max_examples=400)
@given(state=bench_states(), saturate=st.booleans(), directional=st.booleans())
def test_same_answers_as_the_generic_composition(
    state: BenchState, saturate: bool, directional: bool
) -> None:
    """The closed-form merge gives the generic (Composer-based) implementation's answers to
    1e-12 (in fact bit for bit: the same operations in the same order), with the same active
    tasks, saturation flag and residuals."""
    act: Literal["directional", "threshold"] = "directional" if directional else "threshold"
    evs = evaluate_tasks(state.tasks, state.p)
    new = NSBMerger(saturate, act).merge_evaluated(evs, state.limits)
    old = GenericNSB(saturate, act).merge_evaluated(evs, state.limits)
    assert np.max(np.abs(new.v - old.v)) <= 1e-12
    assert new.v.tolist() == old.v.tolist()
    assert new.active == old.active
    assert new.saturated == old.saturated
    assert new.residuals == old.residuals


def test_make_result_is_an_ordinary_frozen_merge_result() -> None:
    """The mergers' fast constructor gives an object equal to the dataclass's own, with
    the same fields, and still frozen."""
    v = np.array([0.1, -0.2, 0.3, 0.0])
    events = (FallbackEvent("daqp-hier", "exit flag -1"),)
    args = (v, "hqp", "nsb", ("distance", "barycenter"), True, events, {"barycenter": 0.5})
    fast = make_result(*args)
    slow = MergeResult(*args)
    assert type(fast) is MergeResult
    assert fast == slow
    assert dataclasses.astuple(fast)[1:] == dataclasses.astuple(slow)[1:]
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.backend = "zero"  # type: ignore[misc]
