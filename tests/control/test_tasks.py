"""Task functions: values, Jacobians (finite differences and CasADi), errors, bad input."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from hqp_caging.control.tasks import (
    BarycenterTask,
    CollisionTask,
    CrossTask,
    DistanceTask,
    ObstacleTask,
    OrientationTask,
    Task,
    TaskKind,
)
from hqp_caging.errors import ConfigError, HqpCagingError, StateError
from tests.control.strategies import positions

AXIS = 0.7
CENTER = (3.0, -4.0)


def make_tasks() -> list[Task]:
    return [
        BarycenterTask(desired=(1.0, 2.0)),
        OrientationTask(desired=0.3),
        DistanceTask(),
        CollisionTask(),
        CrossTask(axis=AXIS),
        ObstacleTask(CENTER, radius=2.0),
    ]


def casadi_sigma(name: str, p: ca.SX) -> ca.SX:
    """The task functions written again from the paper (section IV), symbolically."""
    pp, ps = p[0:2], p[2:4]
    d = ps - pp
    if name == "barycenter":
        return (pp + ps) / 2
    if name == "orientation":
        return ca.atan2(d[1], d[0]) + ca.pi / 2
    if name in ("distance", "collision"):
        return ca.norm_2(d)
    if name == "cross":
        e_y = ca.vertcat(-math.sin(AXIS), math.cos(AXIS))
        return ca.dot(e_y, d)
    if name == "obstacle":
        c = ca.DM(CENTER)
        return ca.vertcat(ca.norm_2(pp - c), ca.norm_2(ps - c))
    raise AssertionError(name)


def finite_difference(task: Task, p: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for k in range(4):
        dp = np.zeros(4)
        dp[k] = h
        hi = task.compute_value(p + dp)
        lo = task.compute_value(p - dp)
        diff = hi - lo
        if task.name == "orientation":
            diff = np.array([math.remainder(diff[0], 2 * math.pi)])
        cols.append(diff / (2 * h))
    return np.stack(cols, axis=1)


def well_separated(p: np.ndarray) -> bool:
    sep = np.hypot(*(p[2:4] - p[0:2]))
    obst = min(np.hypot(*(p[0:2] - CENTER)), np.hypot(*(p[2:4] - CENTER)))
    return bool(sep > 0.1 and obst > 0.1)


@pytest.mark.parametrize("task", make_tasks(), ids=lambda t: t.name)
@given(p=positions)
def test_jacobian_matches_finite_differences(task: Task, p: np.ndarray) -> None:
    """Every analytic Jacobian equals a central finite difference of its task function."""
    assume(well_separated(p))
    np.testing.assert_allclose(task.compute_jacobian(p), finite_difference(task, p), atol=1e-5)


@pytest.mark.parametrize("task", make_tasks(), ids=lambda t: t.name)
@given(p=positions)
def test_value_and_jacobian_match_casadi(task: Task, p: np.ndarray) -> None:
    """sigma and J agree with CasADi's symbolic version of the paper's formulas."""
    assume(well_separated(p))
    sym = ca.SX.sym("p", 4)
    sigma = casadi_sigma(task.name.split(" ")[0], sym)
    f = ca.Function("f", [sym], [sigma, ca.jacobian(sigma, sym)])
    val, jac = (np.asarray(x, dtype=float) for x in f(p))
    got = task.compute_value(p)
    if task.name == "orientation":
        assert math.remainder(got[0] - val.item(), 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    else:
        np.testing.assert_allclose(got, val.reshape(-1), atol=1e-9)
    np.testing.assert_allclose(task.compute_jacobian(p), jac.reshape(task.dim, 4), atol=1e-9)


def test_orientation_error_is_wrapped() -> None:
    """The orientation error takes the short way across the +-pi seam."""
    task = OrientationTask(desired=math.radians(179.0))
    p = np.array([0.0, 0.0, 0.0, 10.0])  # d north: sigma_o = pi/2 + pi/2 = pi (wrapped)
    assert task.compute_value(p)[0] == pytest.approx(math.pi)
    assert task.compute_error(p)[0] == pytest.approx(math.radians(-1.0))


def test_paper_jacobians_at_a_known_configuration() -> None:
    """Starboard 10 m east of port: J_b = 1/2[I I], J_o = 1/r^2 [dy,-dx,-dy,dx], J_r = [-x, x]."""
    p = np.array([0.0, 0.0, 10.0, 0.0])
    j_b = 0.5 * np.array([[1, 0, 1, 0], [0, 1, 0, 1]])
    np.testing.assert_allclose(BarycenterTask(desired=(0, 0)).compute_jacobian(p), j_b)
    np.testing.assert_allclose(
        OrientationTask(desired=0.0).compute_jacobian(p), [[0.0, -0.1, 0.0, 0.1]]
    )
    np.testing.assert_allclose(DistanceTask().compute_jacobian(p), [[-1.0, 0.0, 1.0, 0.0]])
    assert OrientationTask(desired=0.0).compute_value(p)[0] == pytest.approx(math.pi / 2)


def test_set_based_activation_thresholds() -> None:
    """Distance violated above 14 m, collision below 8 m, cross when starboard drifts left."""
    near = np.array([0.0, 0.0, 6.0, 0.0])
    far = np.array([0.0, 0.0, 16.0, 0.0])
    mid = np.array([0.0, 0.0, 10.0, 0.0])
    assert DistanceTask().evaluate(far).violated == (True,)
    assert DistanceTask().evaluate(mid).violated == (False,)
    assert CollisionTask().evaluate(near).violated == (True,)
    assert CollisionTask().evaluate(mid).violated == (False,)
    ev = DistanceTask(gain=1.0).evaluate(far)
    assert ev.kind is TaskKind.UPPER
    assert ev.target == pytest.approx((-2.0,))  # lambda (bound - r)
    # port heading north: starboard east is on the right (sigma_x = -10), west is crossed
    assert CrossTask(axis=math.pi / 2).evaluate(mid).violated == (False,)
    assert CrossTask(axis=math.pi / 2).evaluate(np.array([0, 0, -10.0, 0])).violated == (True,)


@pytest.mark.parametrize("task", make_tasks(), ids=lambda t: t.name)
def test_coincident_vessels_give_finite_rows(task: Task) -> None:
    """With the vessels on top of each other (r = 0) no task produces NaN or inf."""
    p = np.array([3.0, -4.0, 3.0, -4.0])  # also at the obstacle centre
    ev = task.evaluate(p)
    assert all(math.isfinite(x) for row in ev.rows for x in row)
    assert all(math.isfinite(x) for x in ev.target)


def test_collision_pushes_apart_along_fallback_at_zero_separation() -> None:
    """At r = 0 the collision row uses the fallback direction, so it still separates."""
    ev = CollisionTask(fallback=(0.0, -1.0)).evaluate(np.zeros(4))
    assert ev.rows[0] == pytest.approx((0.0, 1.0, 0.0, -1.0))
    assert ev.target[0] == pytest.approx(8.0)


@pytest.mark.parametrize(
    ("factory", "field"),
    [
        (lambda: BarycenterTask(desired=(0, 0), gain=0.0), "barycenter.gain"),
        (lambda: BarycenterTask(desired=(0, 0), gain=-0.1), "barycenter.gain"),
        (lambda: OrientationTask(desired=0.0, gain=float("nan")), "orientation.gain"),
        (lambda: DistanceTask(gain=0.0), "distance.gain"),
        (lambda: CrossTask(axis=0.0, gain=-1.0), "cross.gain"),
        (lambda: BarycenterTask(desired=(0, float("nan"))), "barycenter.desired"),
        (lambda: ObstacleTask((0, 0), radius=0.0), "obstacle.radius"),
        (lambda: BarycenterTask(desired=(0, 0), gain=[[1.0, 0.0], [0.0, -1.0]]), "barycenter.gain"),
    ],
)
def test_bad_parameters_raise_config_error_naming_field(factory: object, field: str) -> None:
    """A non-positive or non-finite gain or parameter is a ConfigError naming the field."""
    with pytest.raises(ConfigError) as info:
        factory()  # type: ignore[operator]
    assert info.value.field == field
    assert field in str(info.value)
    assert isinstance(info.value, HqpCagingError)


@given(bad=st.sampled_from([math.nan, math.inf, -math.inf]), k=st.integers(0, 3))
def test_non_finite_position_raises_state_error(bad: float, k: int) -> None:
    """A NaN or infinite coordinate is a StateError that names p and shows the value."""
    p = np.zeros(4)
    p[k] = bad
    with pytest.raises(StateError, match="p: coordinates must be finite"):
        BarycenterTask(desired=(0, 0)).evaluate(p)


def test_obstacle_tasks_of_different_centres_have_different_names() -> None:
    """The default name carries the centre, so several obstacles fit in one priority list."""
    a, b = ObstacleTask((26.0, 60.0), radius=2.5), ObstacleTask((-22.0, 20.0), radius=3.0)
    assert a.name == "obstacle 26 60"
    assert b.name == "obstacle -22 20"
    assert ObstacleTask((1.0, 2.0), radius=1.0, name="buoy").name == "buoy"


@pytest.mark.parametrize("seed", [0, 1])
def test_written_out_evaluations_equal_the_generic_ones(seed: int) -> None:
    """Collision, distance and barycenter evaluate with their one-pass forms: the same
    floats (their repr: signed zeros too) as the generic SetTask / EqualityTask evaluation, at
    coincident vessels too."""
    from hqp_caging.control.tasks.task import EqualityTask, SetTask

    rng = np.random.default_rng(seed)
    for i in range(300):
        px, py = rng.uniform(-50.0, 50.0, size=2).tolist()
        r = 0.0 if i % 50 == 0 else float(rng.uniform(0.0, 25.0))
        phi = float(rng.uniform(-math.pi, math.pi))
        q = (px, py, px + r * math.cos(phi), py + r * math.sin(phi))
        fallback = (float(rng.normal()), float(rng.normal()))
        for task in (
            CollisionTask(fallback=fallback),
            DistanceTask(bound=float(rng.uniform(5.0, 20.0)), fallback=fallback),
        ):
            assert repr(task.evaluate_at(q)) == repr(SetTask.evaluate_at(task, q))
        bary = BarycenterTask(
            desired=(float(rng.normal()), float(rng.normal())),
            gain=float(rng.uniform(0.05, 1.0)),
            desired_rate=(float(rng.normal()), float(rng.normal())),
        )
        assert repr(bary.evaluate_at(q)) == repr(EqualityTask.evaluate_at(bary, q))
        full = BarycenterTask(desired=(1.0, 2.0), gain=((0.3, 0.1), (0.1, 0.2)))
        assert repr(full.evaluate_at(q)) == repr(EqualityTask.evaluate_at(full, q))
