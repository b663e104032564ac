"""HQP merger: every backend against the certified reference, lexicographic optimality,
hard bounds, HQP = NSB where no inequality is active, fallback chain, bad input."""

from __future__ import annotations

import math
from collections.abc import Iterator
from functools import partial
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings

from hqp_caging.app.bench import BenchState, make_states
from hqp_caging.control.hqp import HQPMerger, available_backends, build_problem, solve_reference
from hqp_caging.control.hqp.backends import BackendSpec, get_backend, get_spec, register_backend
from hqp_caging.control.hqp.backends.daqp_hier import (
    DaqpHierarchicalSolver,
    dependent_active_rows,
    sense_and_breaks,
    without_zero_rows,
)
from hqp_caging.control.hqp.backends.registry import (
    _PROVIDERS,
    _REGISTRY,
    register_provider,
    registered_backends,
)
from hqp_caging.control.hqp.problem import HierarchicalProblem, speed_polygon
from hqp_caging.control.hqp.solver import HierarchySolution
from hqp_caging.control.hqp.speed import SpeedBound
from hqp_caging.control.merger import DEFAULT_BACKEND, VelocityLimits, evaluate_tasks
from hqp_caging.control.nsb import NSBMerger
from hqp_caging.control.tasks import (
    BarycenterTask,
    CollisionTask,
    CrossTask,
    DistanceTask,
    OrientationTask,
    Task,
)
from hqp_caging.control.tasks.task import TaskEvaluation, TaskKind
from hqp_caging.errors import ConfigError, HqpCagingError, SolverError, UnknownBackendError
from tests.control.results import result_fields, varied_limits
from tests.control.strategies import bench_states

BACKENDS = available_backends()
POLYGON_BACKENDS = [b for b in BACKENDS if not get_spec(b).supports_cone]
CONE_BACKENDS = [b for b in BACKENDS if get_spec(b).supports_cone]
FIXED_STATES = make_states(120, seed=7)


CONE = SpeedBound("cone")


def speed_of(backend: str) -> SpeedBound:
    """The speed bound a backend solves: the exact cone where it takes one."""
    return CONE if get_spec(backend).supports_cone else SpeedBound()


def solve_or_none(backend: str, prob: HierarchicalProblem) -> np.ndarray | None:
    try:
        return get_backend(backend).solve(prob).v
    except SolverError:
        return None


def test_every_required_backend_is_installed() -> None:
    """osqp, proxqp, daqp, quadprog, piqp, clarabel, DAQP's hierarchy and CasADi are available."""
    for name in ("osqp", "proxqp", "daqp", "quadprog", "piqp", "clarabel", "daqp-hier", "casadi"):
        assert name in BACKENDS


@pytest.mark.parametrize("backend", POLYGON_BACKENDS)
@settings(max_examples=60)
@given(state=bench_states())
def test_backend_matches_reference_and_keeps_hard_bounds(backend: str, state: BenchState) -> None:
    """Each backend either declines (SolverError) or returns the reference to 1e-5 m/s
    while keeping the speed polygon and the no-backward bound to 1e-6 m/s."""
    prob = build_problem(evaluate_tasks(state.tasks, state.p), state.limits)
    v = solve_or_none(backend, prob)
    assume(v is not None)
    assert v is not None
    ref = solve_reference(prob)
    assert np.max(np.abs(v - ref)) <= 1e-5
    assert prob.hard_violation(v) <= 1e-6
    assert max(math.hypot(*v[0:2]), math.hypot(*v[2:4])) <= state.limits.v_max + 1e-6


@pytest.mark.parametrize("backend", CONE_BACKENDS)
@settings(max_examples=25)
@given(state=bench_states())
def test_cone_backend_matches_ipopt_reference(backend: str, state: BenchState) -> None:
    """The exact-cone backend keeps |v_i| <= v_max to 1e-6 and is within 1e-4 m/s of the
    IPOPT cone reference (documented as less accurate: not in the default chain)."""
    prob = build_problem(evaluate_tasks(state.tasks, state.p), state.limits, speed=CONE)
    v = solve_or_none(backend, prob)
    assume(v is not None)
    assert v is not None
    assert max(math.hypot(*v[0:2]), math.hypot(*v[2:4])) <= state.limits.v_max + 1e-6
    assert np.max(np.abs(v - solve_reference(prob))) <= 1e-4
    assert not get_spec(backend).accurate


@pytest.mark.parametrize("backend", BACKENDS)
def test_backends_solve_most_states(backend: str) -> None:
    """No backend declines more than a quarter of a fixed state set (so the property
    tests above are not vacuous); quadprog, the chain's anchor, declines none."""
    fails = 0
    for st in FIXED_STATES:
        prob = build_problem(evaluate_tasks(st.tasks, st.p), st.limits, speed=speed_of(backend))
        fails += solve_or_none(backend, prob) is None
    assert fails <= len(FIXED_STATES) // 4
    if backend == "quadprog":
        assert fails == 0


def level_residual(prob: HierarchicalProblem, v: np.ndarray, k: int) -> float:
    return float(np.linalg.norm(prob.levels[k].violation(v)))


@pytest.mark.parametrize("backend", ["daqp-hier", "quadprog", "daqp", "casadi"])
@settings(max_examples=40)
@given(state=bench_states())
def test_lexicographic_optimality(backend: str, state: BenchState) -> None:
    """Level k's residual equals the residual of solving level k alone under the optimality
    of levels 1..k-1 (the truncated stack), so no level is degraded by the ones below."""
    evs = evaluate_tasks(state.tasks, state.p)
    full = build_problem(evs, state.limits)
    v = solve_or_none(backend, full)
    assume(v is not None)
    assert v is not None
    for k in range(len(evs)):
        truncated = build_problem(evs[: k + 1], state.limits)
        alone = solve_reference(truncated)
        assert level_residual(full, v, k) == pytest.approx(
            level_residual(truncated, alone, k), rel=1e-7, abs=1e-6
        )


def unconstrained(state: BenchState) -> tuple[np.ndarray, np.ndarray] | None:
    evs = evaluate_tasks(state.tasks, state.p)
    prob = build_problem(evs, state.limits)
    ref = solve_reference(prob)
    nsb = NSBMerger().merge_evaluated(evs, state.limits)
    if prob.active_inequalities(ref) or nsb.saturated:
        return None
    if any(e.is_set_based and e.name in nsb.active for e in evs):
        return None
    return HQPMerger().merge_evaluated(evs, state.limits).v, nsb.v


@settings(max_examples=300)
@given(state=bench_states(("nominal", "turn", "backward", "obstacle", "distance")))
def test_hqp_equals_nsb_where_no_inequality_is_active(state: BenchState) -> None:
    """Where no speed, backward or set-based inequality is active, HQP and NSB agree to 1e-6."""
    pair = unconstrained(state)
    assume(pair is not None)
    assert pair is not None
    hqp, nsb = pair
    assert np.max(np.abs(hqp - nsb)) <= 1e-6


def test_hqp_equals_nsb_on_many_fixed_states() -> None:
    """The same property on a fixed set, which must contain enough unconstrained states."""
    pairs = [x for x in (unconstrained(s) for s in make_states(300, seed=3)) if x is not None]
    assert len(pairs) >= 60
    assert max(float(np.max(np.abs(a - b))) for a, b in pairs) <= 1e-6


def crossed_state() -> tuple[np.ndarray, list[Task]]:
    """A crossed, saturated formation where the active rows are dependent across levels."""
    p = np.array([6.800691392713901, 46.24860672005883, 4.66521880920061, 37.90795960236562])
    tasks = [
        CollisionTask(fallback=(-0.24803150582505867, -0.9687519662525356)),
        DistanceTask(),
        CrossTask(axis=3.1492703260852073),
        OrientationTask(desired=-0.3577446964779054),
        BarycenterTask(desired=(2.6748434120321583, 47.39057598808975)),
    ]
    return p, tasks


def test_daqp_guard_catches_level_skip_and_solves_level_by_level() -> None:
    """DAQP's one-call hierarchical mode is wrong by > 0.1 m/s on this state (dependent active
    rows); the guard sees it and the backend's level-by-level DAQP solve matches the reference,
    with no fallback to another package."""
    p, tasks = crossed_state()
    prob = build_problem(evaluate_tasks(tasks, p), VelocityLimits())
    ref = solve_reference(prob)
    raw = DaqpHierarchicalSolver(guard=False).solve(prob)
    assert raw.qp_calls == 1
    assert np.max(np.abs(raw.v - ref)) > 0.1
    assert dependent_active_rows(prob, raw.v)
    sol = DaqpHierarchicalSolver().solve(prob)
    assert sol.qp_calls > 1
    assert np.max(np.abs(sol.v - ref)) <= 1e-6
    res = HQPMerger().merge(tasks, p)
    assert res.fallbacks == ()
    assert res.backend == "daqp-hier"
    assert np.max(np.abs(res.v - ref)) <= 1e-6


@settings(max_examples=150)
@given(state=bench_states(("cross", "obstacle", "collision", "coincident")))
def test_default_backend_matches_reference_without_fallback(state: BenchState) -> None:
    """On the states where set-based rows pile up (dependent active rows), the default
    backend answers itself (no fallback) within 1e-5 m/s of the reference (the tolerance of
    every backend on random states; the benchmark's fixed set is held to 1e-6)."""
    evs = evaluate_tasks(state.tasks, state.p)
    prob = build_problem(evs, state.limits)
    res = HQPMerger(fallback=[]).merge_evaluated(evs, state.limits)
    assert res.fallbacks == ()
    assert np.max(np.abs(res.v - solve_reference(prob))) <= 1e-5


def test_coincident_vessels_are_solved_in_one_call() -> None:
    """With the vessels on top of each other the orientation row is all zeros: it is left
    out of the DAQP call (every other row kept, its level dropped from the break points), it
    does not count as a dependent active row, and the one-call answer matches the
    reference."""
    coincident = [s for s in make_states(300, seed=0) if s.category == "coincident"]
    zero = 0
    for state in coincident:
        evs = evaluate_tasks(state.tasks, state.p)
        prob = build_problem(evs, state.limits)
        if not prob.has_zero_row:
            continue
        zero += 1
        M, ub, lb, sense, breaks = without_zero_rows(prob)
        assert ub.size == lb.size == M.shape[0]
        assert M.shape[0] == prob.M.shape[0] - 1
        assert not np.any(np.all(M[prob.n_hard :] == 0.0, axis=1))
        assert breaks[-1] == M.shape[0] == sense.size
        assert len(breaks) == len(prob.spans)  # n_hard, then one per non-empty level
        sol = DaqpHierarchicalSolver().solve(prob)
        assert sol.qp_calls == 1
        assert np.max(np.abs(sol.v - solve_reference(prob))) <= 1e-6
    assert zero >= 3


def test_daqp_leaves_its_input_arrays_unchanged() -> None:
    """The one-call backend passes the problem's arrays and the cached sense/break-point
    arrays to DAQP without copies: DAQP must not write into them."""
    for state in make_states(120, seed=3):
        prob = build_problem(evaluate_tasks(state.tasks, state.p), state.limits)
        sense, breaks = sense_and_breaks(prob)
        before = [a.copy() for a in (prob.M, prob.ub, prob.lb, sense, breaks)]
        DaqpHierarchicalSolver(guard=False).solve(prob)
        after: tuple[np.ndarray, ...] = (prob.M, prob.ub, prob.lb, sense, breaks)
        assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))


def test_problem_arrays_match_the_evaluations() -> None:
    """build_problem stacks the speed polygon, the backward rows and every task row, with
    -inf/+inf on absent bounds, as contiguous arrays; the pure-float hard check equals the
    matrix one."""
    rng = np.random.default_rng(4)
    for state in make_states(90, seed=2):
        evs = evaluate_tasks(state.tasks, state.p)
        prob = build_problem(evs, state.limits)
        assert prob.M.flags.c_contiguous and prob.ub.flags.c_contiguous
        assert prob.lb.flags.c_contiguous
        rows = [r for e in evs for r in e.rows]
        np.testing.assert_array_equal(prob.A, np.array(rows))
        assert np.all(prob.lb[: prob.n_hard] == -np.inf)
        for lev, ev in zip(prob.levels, evs, strict=True):
            t = np.array(ev.target)
            if ev.kind is TaskKind.EQUALITY:
                np.testing.assert_array_equal(lev.lower, t)
                np.testing.assert_array_equal(lev.upper, t)
            elif ev.kind is TaskKind.UPPER:
                np.testing.assert_array_equal(lev.upper, t)
                assert np.all(lev.lower == -np.inf)
            else:
                np.testing.assert_array_equal(lev.lower, t)
                assert np.all(lev.upper == np.inf)
        for _ in range(10):
            v = rng.normal(size=4) * rng.choice([1e-3, 1.0, 2.0])
            slack = prob.G @ v - prob.h
            worst, sat = prob.hard_status(v)
            top = max(math.hypot(v[0], v[1]), math.hypot(v[2], v[3]))
            assert worst == max(top - prob.v_max, 0.0, float(slack.max()))
            assert sat == bool(slack[: prob.n_speed].max() >= -1e-7)


class _Broken:
    """A backend that always fails, to drive the fallback chain."""

    supports_cone = False

    def __init__(self, name: str) -> None:
        self.name = name

    def solve(self, problem: HierarchicalProblem) -> HierarchySolution:
        raise SolverError(self.name, "injected failure")


class _Liar(_Broken):
    """A backend that returns a velocity beyond the speed bound."""

    def solve(self, problem: HierarchicalProblem) -> HierarchySolution:
        return HierarchySolution(np.array([9.0, 0.0, 0.0, 0.0]), self.name, 1)


@pytest.fixture
def fake_backends() -> Iterator[None]:
    register_backend(BackendSpec("broken", partial(_Broken, "broken"), lambda: True, "double"))
    register_backend(BackendSpec("liar", partial(_Liar, "liar"), lambda: True, "double"))
    yield
    for name in ("broken", "liar"):
        _REGISTRY.pop(name)


def test_provider_registers_on_first_need_and_yields_to_earlier_names() -> None:
    """A provider runs once, at the first listing or miss; earlier names keep their spec."""
    calls: list[int] = []
    mine = BackendSpec("lazy-mine", partial(_Broken, "lazy-mine"), lambda: True, "mine")

    def load() -> None:
        calls.append(1)
        register_backend(BackendSpec("lazy-new", partial(_Broken, "lazy-new"), lambda: True, "p"))
        register_backend(BackendSpec("lazy-mine", partial(_Liar, "lazy-mine"), lambda: True, "p"))

    register_provider(load)
    try:
        register_backend(mine)
        assert calls == []  # registering does not run it
        assert get_spec("lazy-mine") is mine and calls == []  # a known name does not either
        assert get_spec("lazy-new").description == "p"  # a miss runs it
        assert get_spec("lazy-mine") is mine  # the earlier registration kept its spec
        registered_backends()
        assert calls == [1]
    finally:
        _PROVIDERS[:] = [f for f in _PROVIDERS if f is not load]
        for name in ("lazy-mine", "lazy-new"):
            _REGISTRY.pop(name, None)


def paper_tasks() -> list[Task]:
    return [CollisionTask(), DistanceTask(), OrientationTask(desired=1.6), BarycenterTask((0, 30))]


P = np.array([0.0, 0.0, 10.0, 0.0])


@pytest.mark.usefixtures("fake_backends")
def test_fallback_moves_down_the_chain_with_reasons() -> None:
    """A failing and a lying backend are skipped, each with its reason, never raising."""
    res = HQPMerger(backend="broken", fallback=["liar", "quadprog"]).merge(paper_tasks(), P)
    assert res.backend == "quadprog"
    assert [e.backend for e in res.fallbacks] == ["broken", "liar"]
    assert "injected failure" in res.fallbacks[0].reason
    assert "hard bound violated" in res.fallbacks[1].reason
    assert max(res.speeds) <= 1.5 + 1e-9


@pytest.mark.usefixtures("fake_backends")
def test_fallback_ends_with_nsb_then_zero(monkeypatch: pytest.MonkeyPatch) -> None:
    """When every backend fails, NSB with saturation answers; if NSB fails too, zero."""
    merger = HQPMerger(backend="broken", fallback=["liar"])
    res = merger.merge(paper_tasks(), P)
    assert res.backend == "nsb"
    expected = NSBMerger().merge(paper_tasks(), P).v
    np.testing.assert_allclose(res.v, expected)

    def explode(*args: object, **kwargs: object) -> None:
        raise RuntimeError("nsb down")

    monkeypatch.setattr(merger._nsb, "merge_evaluated", explode)
    res = merger.merge(paper_tasks(), P)
    assert res.backend == "zero"
    assert np.all(res.v == 0.0)
    assert "nsb down" in res.fallbacks[-1].reason


def test_unknown_backend_is_a_project_error_naming_it() -> None:
    """An unknown backend name raises UnknownBackendError listing the available ones."""
    with pytest.raises(UnknownBackendError) as info:
        HQPMerger(backend="gurobi-free")
    assert isinstance(info.value, HqpCagingError)
    assert "gurobi-free" in str(info.value)
    assert "quadprog" in str(info.value)


def test_no_backward_motion_is_a_hard_bound() -> None:
    """Goal behind the formation with the backward bound on: no vessel moves backward,
    while without it the barycenter task drives both vessels backward."""
    tasks = [OrientationTask(desired=math.pi / 2), BarycenterTask(desired=(5.0, -30.0))]
    free = HQPMerger().merge(tasks, P)
    held = HQPMerger().merge(tasks, P, VelocityLimits(backward_axis=math.pi / 2))
    assert free.v[1] < -0.5 and free.v[3] < -0.5
    assert held.v[1] >= -1e-6 and held.v[3] >= -1e-6


@pytest.mark.parametrize("sides", [4, 6, 16])
def test_polygon_sides_is_the_hqp_mergers_option(sides: int) -> None:
    """A far goal saturates both vessels on the K-gon the merger was built with:
    each velocity keeps that polygon's rows and touches one of them, so its
    speed lies between the apothem v_max cos(pi/K) and v_max."""
    merger = HQPMerger(polygon_sides=sides)
    res = merger.merge([BarycenterTask(desired=(300.0, 170.0))], P)
    assert res.backend == DEFAULT_BACKEND and res.saturated
    v_max = VelocityLimits().v_max
    normals, offset = speed_polygon(v_max, sides)
    for u in (res.v[0:2], res.v[2:4]):
        support = float(np.max(normals @ u))
        assert abs(support - offset) <= 1e-6
        assert v_max * math.cos(math.pi / sides) - 1e-6 <= math.hypot(*u) <= v_max + 1e-9


def test_speed_cone_skips_polygon_only_backends() -> None:
    """The exact cone is an HQP option: a chain of polygon-only backends says so
    for each and ends on NSB, which keeps the disk itself."""
    polygon_only = [b for b in BACKENDS if not get_spec(b).supports_cone]
    merger = HQPMerger(backend=polygon_only[0], fallback=polygon_only[1:2], speed_model="cone")
    res = merger.merge([BarycenterTask(desired=(300.0, 170.0))], P)
    assert res.backend == "nsb"
    reasons = [e.reason for e in res.fallbacks[:-1]]
    assert reasons and all(r == "no exact speed cone support" for r in reasons)
    assert max(res.speeds) <= VelocityLimits().v_max + 1e-9


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"polygon_sides": 2}, "polygon_sides"), ({"speed_model": "disk"}, "speed_model")],
)
def test_bad_speed_options_name_the_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ConfigError) as info:
        HQPMerger(**kwargs)  # type: ignore[arg-type]
    assert field in str(info.value)


def test_coincident_vessels_hqp_is_finite() -> None:
    """Vessels on top of each other: a finite velocity that separates them."""
    p = np.array([1.0, 1.0, 1.0, 1.0])
    tasks = [CollisionTask(fallback=(1.0, 0.0)), OrientationTask(0.0), BarycenterTask((5, 5))]
    res = HQPMerger().merge(tasks, p)
    assert np.all(np.isfinite(res.v))
    assert res.v[2] - res.v[0] > 0.0


def test_daqp_direct_call_matches_daqp_solve_bit_for_bit() -> None:
    """The one-call backend calls DAQP's C entry point directly (the installed version's
    layout is verified); on the benchmark's states it gives the same solution, bit for bit,
    and the same exit flag as ``daqp.solve`` with the same settings, through the packed
    buffer of build_problem and through separate arrays alike."""
    import daqp

    solver = DaqpHierarchicalSolver(guard=False)
    direct = solver.direct
    assert direct is not None
    for state in make_states(300, seed=5):
        prob = build_problem(evaluate_tasks(state.tasks, state.p), state.limits)
        if prob.has_zero_row:
            M, ub, lb, sense, breaks = without_zero_rows(prob)
        else:
            M, ub, lb = prob.M, prob.ub, prob.lb
            sense, breaks = sense_and_breaks(prob)
        x, _, flag, _ = daqp.solve(
            None,
            None,
            M,
            ub,
            lb,
            sense,
            breaks,
            primal_tol=solver.primal_tol,
            rho_soft=solver.rho_soft,
        )
        out = direct.solve(M, ub, lb, sense, breaks)
        assert out is not None
        assert out[0].tobytes() == np.asarray(x).tobytes() and out[1] == flag
        assert solver.solve(prob).v.tobytes() == np.asarray(x).tobytes()
        assert prob.packed is not None
        if not prob.has_zero_row:
            packed = direct.solve_packed(prob.packed, M.shape[0], 4, sense, breaks)
            assert packed is not None and packed[0].tobytes() == out[0].tobytes()


def test_daqp_direct_call_declines_arrays_it_cannot_pass() -> None:
    """Read-only, non-contiguous or mistyped arrays are not passed to C: the direct call
    returns None and the backend answers through ``daqp.solve`` with the same result."""
    state = make_states(1, seed=0)[0]
    prob = build_problem(evaluate_tasks(state.tasks, state.p), state.limits)
    solver = DaqpHierarchicalSolver(guard=False)
    direct = solver.direct
    assert direct is not None
    sense, breaks = sense_and_breaks(prob)
    expected = solver.solve(prob).v
    frozen = prob.M.copy()
    frozen.setflags(write=False)
    assert direct.solve(frozen, prob.ub, prob.lb, sense, breaks) is None
    strided = np.asfortranarray(prob.M)
    assert direct.solve(strided, prob.ub, prob.lb, sense, breaks) is None
    assert direct.solve(prob.M, prob.ub, prob.lb, sense.astype(np.int64), breaks) is None
    packed = prob.packed
    assert packed is not None
    assert direct.solve_packed(packed[:-1], prob.M.shape[0], 4, sense, breaks) is None
    # A problem without the packed buffer (other hard rows) goes through separate arrays.
    other = prob.with_hard(prob.G.copy(), prob.h.copy(), prob.hard_names)
    assert other.packed is None
    assert solver.solve(other).v.tobytes() == expected.tobytes()
    solver.direct = None
    assert solver.solve(prob).v.tobytes() == expected.tobytes()


def _python_path_merger(**kwargs: object) -> HQPMerger:
    """An HQP merger whose every merge takes the Python path (no fused kernel)."""
    merger = HQPMerger(**kwargs)  # type: ignore[arg-type]
    merger._fused = None
    return merger


@pytest.mark.parametrize("seed", [0, 11])
def test_fused_merge_answers_as_the_python_path_bit_for_bit(seed: int) -> None:
    """The default backend's one-call merge (stack, DAQP call, statuses and checks in one
    compiled kernel) gives every result field, bit for bit and in the same order, as the
    Python path; the states where it declines (dependent active rows, all-zero rows) are
    answered by the Python path and are among them."""
    fused = HQPMerger()
    assert fused._fused is not None
    python = _python_path_merger()
    declined = 0
    for state in make_states(300, seed=seed):
        evs = evaluate_tasks(state.tasks, state.p)
        declined += fused._fused.merge(evs, state.limits, 16, 1e-6) is None
        assert result_fields(fused.merge_evaluated(evs, state.limits)) == result_fields(
            python.merge_evaluated(evs, state.limits)
        )
    assert 0 < declined < 100


@pytest.mark.parametrize("sides", [3, 7, 16, 40])
def test_fused_merge_follows_the_polygon_and_limits(sides: int) -> None:
    """Other polygons, speed bounds and backward axes (the kernel's buffers are rewritten when
    they change) give the Python path's answers too."""
    fused = HQPMerger(polygon_sides=sides)
    python = _python_path_merger(polygon_sides=sides)
    for i, state in enumerate(make_states(60, seed=sides)):
        evs = evaluate_tasks(state.tasks, state.p)
        limits = varied_limits(i)
        assert result_fields(fused.merge_evaluated(evs, limits)) == result_fields(
            python.merge_evaluated(evs, limits)
        )


def test_fused_merge_declines_what_the_python_path_must_answer() -> None:
    """Dependent active rows or a row that is not 4 entries: the kernel returns None and the
    merger's answer is the Python path's. All-zero rows (alone, among others, or a whole
    level) are left out of DAQP's stack as the Python path does, and answered alike."""
    solver = DaqpHierarchicalSolver()
    kernel = solver.fused
    assert kernel is not None
    limits = VelocityLimits(backward_axis=0.2)
    eq = TaskKind.EQUALITY
    zero = TaskEvaluation("z", eq, (0.0,), ((0.0, -0.0, 0.0, 0.0),), (1.0,), (False,))
    pair = TaskEvaluation(
        "p",
        TaskKind.UPPER,
        (0.0, 0.0),
        ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)),
        (0.3, 0.1),
        (False, False),
    )
    fwd = TaskEvaluation("f", eq, (0.0,), ((0.0, 1.0, 0.0, 1.0),), (2.0,), (False,))
    empty = TaskEvaluation("e", eq, (), (), (), ())
    for evs in ([zero], [zero, fwd], [fwd, pair, zero], [empty, fwd], [empty, zero, fwd, pair]):
        res = kernel.merge(evs, limits, 16, 1e-6)
        assert res is not None
        assert result_fields(res) == result_fields(
            _python_path_merger().merge_evaluated(evs, limits)
        )
    row3: Any = (1.0, 0.0, 0.0)
    short = [TaskEvaluation("s", eq, (0.0,), (row3,), (1.0,), (False,))]
    assert kernel.merge(short, limits, 16, 1e-6) is None
    p, tasks = crossed_state()
    evs = evaluate_tasks(tasks, p)
    assert kernel.merge(evs, limits, 16, 1e-6) is None  # the guard's state: dependent active rows
    assert result_fields(HQPMerger().merge_evaluated(evs, limits)) == result_fields(
        _python_path_merger().merge_evaluated(evs, limits)
    )
    assert DaqpHierarchicalSolver(fused=False).fused is None
    assert DaqpHierarchicalSolver(guard=False).fused is None


def test_compiled_row_grouping_keeps_the_rows_the_loop_keeps() -> None:
    """The sequential solver's fixed-row reduction groups rows by the bytes of their rounded
    entries and keeps the tightest of each group (the earliest on a tie); the compiled
    grouping returns the rows the dictionary loop returns, on rows with duplicates, signed
    zeros and ties."""
    from hqp_caging.control.hqp._lex_kernel import tightest_of_groups

    rng = np.random.default_rng(8)
    for trial in range(200):
        n, nz = int(rng.integers(1, 40)), int(rng.integers(1, 5))
        base = rng.normal(size=(max(1, n // 3), nz))
        keys = np.round(base[rng.integers(0, base.shape[0], n)], 10)
        keys[rng.random(n) < 0.1] = -0.0
        keys = keys + 0.0
        hs = rng.integers(0, 4, n).astype(float) if trial % 2 else rng.random(n)
        raw, width = keys.tobytes(), 8 * nz
        best: dict[bytes, int] = {}
        for i in range(n):
            k = raw[i * width : (i + 1) * width]
            j = best.get(k)
            if j is None or hs[i] < hs[j]:
                best[k] = i
        got = tightest_of_groups(keys.view(np.int64), hs).tolist()
        assert got == sorted(best.values())


def test_fused_merge_grows_its_buffers_for_large_stacks() -> None:
    """A stack larger than the kernel's first buffers (many tasks, a fine polygon) is
    answered by the kernel after its buffers grow, as the Python path answers it, and a small
    stack after it still is."""
    rng = np.random.default_rng(12)
    fused = HQPMerger(polygon_sides=64)
    kernel = fused._fused
    assert kernel is not None
    python = _python_path_merger(polygon_sides=64)
    for n_tasks in (80, 3, 150, 2):
        # One equality task, then set-based rows with bounds far from the answer.
        goal_row = (1.0, 0.5, 1.0, -0.5)
        evs = [TaskEvaluation("goal", TaskKind.EQUALITY, (0.0,), (goal_row,), (0.4,), (False,))]
        for t in range(n_tasks):
            m = 1 + t % 3
            rows: Any = tuple(tuple(rng.normal(size=4).tolist()) for _ in range(m))
            kind = TaskKind.UPPER if t % 2 else TaskKind.LOWER
            tgt = (50.0 if t % 2 else -50.0,) * m
            evs.append(TaskEvaluation(f"t{t}", kind, tgt, rows, tgt, (False,) * m))
        limits = VelocityLimits(backward_axis=0.4 * n_tasks, backward_tolerance=5.0)
        res = kernel.merge(evs, limits, 64, 1e-6)
        assert res is not None
        assert result_fields(res) == result_fields(python.merge_evaluated(evs, limits))
        assert result_fields(fused.merge_evaluated(evs, limits)) == result_fields(res)


def test_without_numba_the_merger_keeps_the_python_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """When the kernel cannot be loaded (numba missing, the linker step failing), the backend
    has no fused merge and the merger answers through the Python path, as before."""
    from hqp_caging.control.hqp.backends.daqp_fused import FusedDaqpMerge

    def fail() -> None:
        raise ImportError("No module named 'numba'")

    reference = HQPMerger()
    assert reference._fused is not None
    monkeypatch.setattr(FusedDaqpMerge, "_load", staticmethod(fail))
    solver = DaqpHierarchicalSolver()
    assert solver.fused is None
    merger = HQPMerger()
    assert merger._fused is None
    for state in make_states(40, seed=4):
        evs = evaluate_tasks(state.tasks, state.p)
        assert result_fields(merger.merge_evaluated(evs, state.limits)) == result_fields(
            reference.merge_evaluated(evs, state.limits)
        )
