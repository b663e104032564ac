"""NSB merger (paper eq. 2-5): composition, saturation, set-based activation, singularities."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hqp_caging.app.bench import BenchState, make_states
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
from hqp_caging.control.tasks.task import Row, TaskEvaluation, TaskKind
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import Vec4
from tests.control.nsb_reference import NSBMerger as GenericNSB
from tests.control.results import result_fields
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


@pytest.mark.parametrize("seed", [0, 5])
@pytest.mark.parametrize("saturate", [True, False])
@pytest.mark.parametrize("activation", ["directional", "threshold"])
def test_compiled_merge_answers_as_the_python_path_bit_for_bit(
    seed: int, saturate: bool, activation: Literal["directional", "threshold"]
) -> None:
    """With numba (a dependency), the merge runs in the compiled kernel, and on the bench's
    states every result field is the Python path's, bit for bit and in the same order (the
    kernel declines none of them)."""
    compiled = NSBMerger(saturate, activation)
    python = NSBMerger(saturate, activation, compiled=False)
    assert compiled.compiled
    assert not python.compiled
    kernel = compiled._compiled
    assert kernel is not None
    for state in make_states(300, seed):
        evs = evaluate_tasks(state.tasks, state.p)
        v_max = state.limits.v_max if saturate else None
        direct = kernel.merge(evs, v_max, activation == "directional")
        assert direct is not None, state.category
        expected = result_fields(python.merge_evaluated(evs, state.limits))
        assert result_fields(direct) == expected
        assert result_fields(compiled.merge_evaluated(evs, state.limits)) == expected


@settings(max_examples=300)
@given(state=bench_states(), saturate=st.booleans(), directional=st.booleans())
def test_compiled_merge_matches_on_random_states(
    state: BenchState, saturate: bool, directional: bool
) -> None:
    """The same on random bench-like states (hypothesis)."""
    act: Literal["directional", "threshold"] = "directional" if directional else "threshold"
    evs = evaluate_tasks(state.tasks, state.p)
    compiled = NSBMerger(saturate, act).merge_evaluated(evs, state.limits)
    python = NSBMerger(saturate, act, compiled=False).merge_evaluated(evs, state.limits)
    assert result_fields(compiled) == result_fields(python)


def _evaluation(
    name: str,
    kind: TaskKind,
    rows: tuple[Row, ...],
    target: tuple[float, ...],
    violated: tuple[bool, ...] | None = None,
) -> TaskEvaluation:
    bad = violated if violated is not None else (False,) * len(rows)
    return TaskEvaluation(name, kind, (0.0,) * len(rows), rows, target, bad)


def test_compiled_merge_declines_what_it_does_not_repeat_exactly() -> None:
    """A block of three rows (numpy's SVD) and a damped pseudo-inverse (a row shorter than
    the damping threshold) make the kernel decline; the merger then answers through the
    Python path, with the same result as a merger without the kernel."""
    compiled = NSBMerger()
    python = NSBMerger(compiled=False)
    kernel = compiled._compiled
    assert kernel is not None
    three = _evaluation(
        "three",
        TaskKind.EQUALITY,
        ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)),
        (0.1, 0.2, 0.3),
    )
    short = _evaluation("short", TaskKind.EQUALITY, ((1e-4, 0.0, 0.0, 0.0),), (1e-5,))
    tiny_pair = _evaluation(
        "pair", TaskKind.EQUALITY, ((1.0, 0.0, 0.0, 0.0), (1.0, 1e-5, 0.0, 0.0)), (0.1, 0.1)
    )
    bary = _evaluation(
        "bary", TaskKind.EQUALITY, ((0.5, 0.0, 0.5, 0.0), (0.0, 0.5, 0.0, 0.5)), (0.3, 0.1)
    )
    for stack in ([three], [short, bary], [bary, tiny_pair]):
        assert kernel.merge(stack, 1.5, True) is None
        assert result_fields(compiled.merge_evaluated(stack, VelocityLimits())) == result_fields(
            python.merge_evaluated(stack, VelocityLimits())
        )
    # a row that is not four numbers, a target of the wrong length, an entry that is not a
    # number: the Python path decides
    short_row: Any = ((1.0, 0.0, 0.0),)
    text_row: Any = (("a", 0.0, 0.0, 0.0),)
    for rows, target in (
        (short_row, (0.1,)),
        (((1.0, 0.0, 0.0, 0.0),), (0.1, 0.2)),
        (text_row, (0.1,)),
    ):
        assert kernel.merge([_evaluation("r", TaskKind.EQUALITY, rows, target)], 1.5, True) is None


def test_compiled_merge_of_many_tasks_and_of_none() -> None:
    """Stacks longer than the first buffers (they grow) and the empty stack: the Python
    path's answers; a violated set-based row that the velocity already corrects stays off."""
    compiled = NSBMerger()
    python = NSBMerger(compiled=False)
    rng = np.random.default_rng(3)
    for n in (0, 1, 40, 90):
        stack = []
        for i in range(n):
            rows = tuple(tuple(float(x) for x in rng.normal(size=4)) for _ in range(1 + i % 2))
            kind = (TaskKind.EQUALITY, TaskKind.UPPER, TaskKind.LOWER)[i % 3]
            stack.append(
                _evaluation(
                    f"t{i}",
                    kind,
                    rows,  # type: ignore[arg-type]
                    tuple(float(x) for x in rng.normal(size=len(rows))),
                    tuple(bool(b) for b in rng.random(len(rows)) < 0.6),
                )
            )
        for limits in (VelocityLimits(), VelocityLimits(v_max=0.2)):
            assert result_fields(compiled.merge_evaluated(stack, limits)) == result_fields(
                python.merge_evaluated(stack, limits)
            )
