"""The sequential backends' compiled level loop and one-pass merge: the Python loop's answers
(to round-off), the merger's Python path's results (bit for bit), the reference, the solvers'
own argument forms, failures and large stacks."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import pytest

from hqp_caging.app.bench import make_states
from hqp_caging.control.hqp import HQPMerger, build_problem, solve_reference
from hqp_caging.control.hqp import lexicographic as lex
from hqp_caging.control.hqp.backends import get_backend
from hqp_caging.control.hqp.lex_fused import FusedLexMerge
from hqp_caging.control.hqp.lexicographic import LexicographicSolver
from hqp_caging.control.hqp.solver import LevelQP
from hqp_caging.control.merger import VelocityLimits, evaluate_tasks
from hqp_caging.control.tasks.task import TaskEvaluation, TaskKind
from hqp_caging.errors import SolverError
from tests.control.results import result_fields, varied_limits

SEQUENTIAL = ["quadprog", "daqp", "piqp", "casadi"]


def _solve(solver: Any, problem: Any) -> np.ndarray | None:
    try:
        return np.asarray(solver.solve(problem).v)
    except SolverError:
        return None


def _python_loop(name: str) -> LexicographicSolver:
    solver = get_backend(name)
    assert isinstance(solver, LexicographicSolver)
    solver.compiled = False
    return solver


@pytest.mark.parametrize("backend", ["quadprog", "daqp"])
@pytest.mark.parametrize("seed", [0, 5])
def test_compiled_loop_agrees_with_the_python_loop_and_the_reference(
    backend: str, seed: int
) -> None:
    """On the bench states the compiled level loop answers where the Python loop does, within
    1e-8 m/s of it and 1e-6 m/s of the reference; quadprog answers every state both ways."""
    compiled = get_backend(backend)
    python = _python_loop(backend)
    both = 0
    for state in make_states(300, seed=seed):
        prob = build_problem(evaluate_tasks(state.tasks, state.p), state.limits)
        vc, vp = _solve(compiled, prob), _solve(python, prob)
        if backend == "quadprog":
            assert vc is not None and vp is not None
        if vc is not None:
            assert np.max(np.abs(vc - solve_reference(prob))) <= 1e-6
            assert prob.hard_violation(vc) <= 1e-6
        if vc is not None and vp is not None:
            both += 1
            assert np.max(np.abs(vc - vp)) <= 1e-8
    assert both >= 280


@pytest.mark.parametrize("backend", ["quadprog", "daqp"])
def test_python_loop_still_matches_the_reference(backend: str) -> None:
    """The Python loop (without numba, with ``compiled=False``, and DAQP's guard) keeps the
    reference's answers to 1e-6 m/s."""
    python = _python_loop(backend)
    solved = 0
    for state in make_states(120, seed=7):
        prob = build_problem(evaluate_tasks(state.tasks, state.p), state.limits)
        v = _solve(python, prob)
        if v is not None:
            solved += 1
            assert np.max(np.abs(v - solve_reference(prob))) <= 1e-6
    assert solved >= 110


@pytest.mark.parametrize("backend", SEQUENTIAL)
def test_one_pass_merge_answers_as_the_python_path_bit_for_bit(backend: str) -> None:
    """A sequential backend's one-pass merge (stack, level loop and statuses compiled) gives
    every result field, bit for bit, as the merger's Python path on the same backend, and
    answers nearly every state itself (it declines only where the backend fails)."""
    fused = HQPMerger(backend=backend, fallback=[])
    assert isinstance(fused._fused, FusedLexMerge)
    python = HQPMerger(backend=backend, fallback=[])
    python._fused = None
    states = make_states(150, seed=3)
    answered = 0
    for state in states:
        evs = evaluate_tasks(state.tasks, state.p)
        res = fused.merge_evaluated(evs, state.limits)
        answered += fused._fused_result is not None
        assert result_fields(res) == result_fields(python.merge_evaluated(evs, state.limits))
        if fused._fused_result is not None:
            sol = fused.last_solution
            assert sol is not None and sol.qp_calls >= 1 and sol.solver_s > 0.0
    assert answered >= len(states) - 15


@pytest.mark.parametrize("sides", [3, 7, 40])
def test_one_pass_merge_follows_the_polygon_and_limits(sides: int) -> None:
    """Other polygons, speed bounds, backward axes and regularisations give the Python
    path's answers too."""
    for mu in (1e-8, 1e-5):
        fused = HQPMerger(backend="quadprog", fallback=[], polygon_sides=sides, regularization=mu)
        python = HQPMerger(backend="quadprog", fallback=[], polygon_sides=sides, regularization=mu)
        python._fused = None
        for i, state in enumerate(make_states(40, seed=sides)):
            evs = evaluate_tasks(state.tasks, state.p)
            limits = varied_limits(i)
            assert result_fields(fused.merge_evaluated(evs, limits)) == result_fields(
                python.merge_evaluated(evs, limits)
            )


def test_quadprog_gets_its_own_form_of_each_level_qp() -> None:
    """The arrays of quadprog's bare call are the level QP's ``P``, ``-q``, ``-G^T``, ``-h``
    (the conversions the Python path makes inside its call, done by the kernel)."""
    solver = get_backend("quadprog")
    assert isinstance(solver, LexicographicSolver)
    seen: list[tuple[Any, ...]] = []
    inner = solver.level_solver

    class Spy:
        name = inner.name
        supports_cone = False
        native_layout = lex.LAYOUT_QUADPROG

        def bare_call(self, P: Any, q: Any, G: Any, h: Any) -> lex.BareCall:
            call = inner.bare_call(P, q, G, h)  # type: ignore[attr-defined]

            def fn(*args: Any, **kwargs: Any) -> Any:
                seen.append(tuple(np.array(a, copy=True) for a in args[:4]))
                return call.fn(*args, **kwargs)

            return lex.BareCall(fn, call.args, call.kwargs, call.result)

    spy = LexicographicSolver(Spy())  # type: ignore[arg-type]
    rows = LexicographicSolver(Rows())
    for state in make_states(30, seed=2):
        prob = build_problem(evaluate_tasks(state.tasks, state.p), state.limits)
        seen.clear()
        Rows.seen.clear()
        v = spy.solve(prob).v
        assert rows.solve(prob).v.tobytes() == v.tobytes()
        assert len(seen) == len(Rows.seen) >= 1
        for quad, qp in zip(seen, Rows.seen, strict=True):
            P, a = quad[0], quad[1]
            assert P.tobytes() == qp.P.tobytes()
            assert (a == -qp.q).all()
            if qp.G.shape[0]:
                C, b = quad[2], quad[3]
                assert (C == -qp.G.T).all() and (b == -qp.h).all()


class Rows:
    """A level solver without a bare call of its own: quadprog through ``solve(LevelQP)``."""

    name = "rows"
    supports_cone = False
    seen: ClassVar[list[LevelQP]] = []

    def solve(self, qp: LevelQP) -> np.ndarray:
        import quadprog

        Rows.seen.append(LevelQP(qp.P.copy(), qp.q.copy(), qp.G.copy(), qp.h.copy()))
        if qp.G.shape[0]:
            return np.asarray(quadprog.solve_qp(qp.P, -qp.q, -qp.G.T, -qp.h, 0)[0])
        return np.asarray(quadprog.solve_qp(qp.P, -qp.q)[0])


class _Bad:
    """A level solver answering ``answer(qp)`` (or raising ``error``)."""

    name = "bad"
    supports_cone = False

    def __init__(self, answer: Any = None, error: Exception | None = None) -> None:
        self.answer = answer
        self.error = error

    def solve(self, qp: LevelQP) -> np.ndarray:
        if self.error is not None:
            raise self.error
        return np.asarray(self.answer(qp), dtype=np.float64)


@pytest.mark.parametrize(
    ("level_solver", "reason"),
    [
        (_Bad(lambda qp: np.full(qp.q.size, np.nan)), "non-finite or misshapen"),
        (_Bad(lambda qp: np.zeros(qp.q.size + 1)), "non-finite or misshapen"),
        (_Bad(lambda qp: np.zeros((qp.q.size, 1))), "non-finite or misshapen"),
        (_Bad(lambda qp: np.full(qp.q.size, 50.0)), "constraint violated by"),
        (_Bad(error=ZeroDivisionError("boom")), "ZeroDivisionError: boom"),
        (_Bad(error=SolverError("bad", "exit flag -3")), "exit flag -3"),
    ],
)
def test_compiled_loop_rejects_what_the_python_loop_rejects(
    level_solver: _Bad, reason: str
) -> None:
    """A non-finite or misshapen answer, a broken constraint or a raising solver: both loops
    raise SolverError naming the level (or the solver's own reason)."""
    state = make_states(10, seed=1)[0]
    prob = build_problem(evaluate_tasks(state.tasks, state.p), state.limits)
    for compiled in (True, False):
        solver = LexicographicSolver(level_solver, compiled=compiled)
        with pytest.raises(SolverError) as err:
            solver.solve(prob)
        assert reason in err.value.reason
        fused = solver.fused
        if compiled:
            assert fused is not None
            assert fused.merge(evaluate_tasks(state.tasks, state.p), state.limits, 16, 1e-6) is None
        else:
            assert fused is None


def test_one_pass_merge_declines_and_the_merger_falls_back_as_before() -> None:
    """When the backend fails the one-pass merge returns None and the merger's answer (down
    its chain, with the reasons) is the Python path's."""
    state = make_states(10, seed=1)[0]
    evs = evaluate_tasks(state.tasks, state.p)
    fused = HQPMerger(backend="quadprog", fallback=["daqp"])
    python = HQPMerger(backend="quadprog", fallback=["daqp"])
    python._fused = None
    first = LexicographicSolver(_Bad(lambda qp: np.full(qp.q.size, np.nan)), name="quadprog")
    fused._first = first
    fused._fused = first.fused
    python._first = LexicographicSolver(first.level_solver, name="quadprog")
    assert fused._fused is not None
    res = fused.merge_evaluated(evs, state.limits)
    assert res.fallbacks and res.fallbacks[0].backend == "quadprog"
    assert result_fields(res) == result_fields(python.merge_evaluated(evs, state.limits))
    row3: Any = (1.0, 0.0, 0.0)
    short = [TaskEvaluation("s", TaskKind.EQUALITY, (0.0,), (row3,), (1.0,), (False,))]
    kernel = HQPMerger(backend="quadprog", fallback=[])._fused
    assert kernel is not None
    assert kernel.merge(short, state.limits, 16, 1e-6) is None


def test_workspace_grows_for_large_stacks() -> None:
    """Stacks larger than the first workspace (many tasks, wide levels, a fine polygon) are
    solved after it grows, as the Python loop solves them, and small stacks after them too."""
    rng = np.random.default_rng(12)
    fused = HQPMerger(backend="quadprog", fallback=[], polygon_sides=64)
    python = HQPMerger(backend="quadprog", fallback=[], polygon_sides=64)
    python._fused = None
    loop = _python_loop("quadprog")
    for n_tasks, width in ((80, 3), (3, 1), (150, 12), (2, 2)):
        goal_row = (1.0, 0.5, 1.0, -0.5)
        evs = [TaskEvaluation("goal", TaskKind.EQUALITY, (0.0,), (goal_row,), (0.4,), (False,))]
        for t in range(n_tasks):
            m = 1 + t % width
            rows: Any = tuple(tuple(rng.normal(size=4).tolist()) for _ in range(m))
            kind = TaskKind.UPPER if t % 2 else TaskKind.LOWER
            tgt = (50.0 if t % 2 else -50.0,) * m
            evs.append(TaskEvaluation(f"t{t}", kind, tgt, rows, tgt, (False,) * m))
        limits = VelocityLimits(backward_axis=0.4 * n_tasks, backward_tolerance=5.0)
        res = fused.merge_evaluated(evs, limits)
        assert fused._fused_result is not None
        assert result_fields(res) == result_fields(python.merge_evaluated(evs, limits))
        prob = build_problem(evs, limits)
        assert np.max(np.abs(res.v - loop.solve(prob).v)) <= 1e-8
        assert math.isfinite(float(res.v.sum()))


def test_without_numba_the_sequential_backends_keep_the_python_loop(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """When the kernel cannot be loaded the sequential backends solve with the Python loop,
    have no one-pass merge, and answer as ``compiled=False`` does."""
    monkeypatch.setattr(lex, "_STEP", [None])
    solver = get_backend("quadprog")
    assert isinstance(solver, LexicographicSolver) and solver.fused is None
    merger = HQPMerger(backend="quadprog", fallback=[])
    assert merger._fused is None
    python = _python_loop("quadprog")
    for state in make_states(20, seed=4):
        prob = build_problem(evaluate_tasks(state.tasks, state.p), state.limits)
        assert solver.solve(prob).v.tobytes() == python.solve(prob).v.tobytes()


class _BrokenKernel:
    """A compiled level loop whose every call fails as a numba compile error would."""

    def __init__(self) -> None:
        self.real = lex.compiled_step()

    def __getattr__(self, name: str) -> Any:
        if name.isupper():  # the layout constants
            return getattr(self.real, name)

        def fail(*args: Any, **kwargs: Any) -> Any:
            raise RuntimeError("cannot compile (test)")

        return fail


def test_a_compiled_loop_that_fails_leaves_the_python_loop(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """A kernel that raises (not a SolverError) on its first use: the backend answers that
    merge and the next through the Python loop (logged once), and so does a merger whose
    one-pass merge fails the same way, as with compiled=False."""
    broken = _BrokenKernel()
    monkeypatch.setattr(lex, "compiled_step", lambda: broken)
    state = make_states(12, seed=3)[5]
    problem = build_problem(evaluate_tasks(state.tasks, state.p), state.limits)
    ref = _python_loop("quadprog").solve(problem).v
    solver = get_backend("quadprog")
    assert isinstance(solver, LexicographicSolver)
    assert solver.kernel() is broken
    assert solver.solve(problem).v.tobytes() == ref.tobytes()
    assert solver.kernel() is None  # given up: the Python loop from now on
    assert solver.solve(problem).v.tobytes() == ref.tobytes()
    assert caplog.text.count("compiled level loop failed") == 1
    merger = HQPMerger(backend="quadprog", fallback=[])
    for _ in range(2):
        res = merger.merge(state.tasks, state.p, state.limits)
        assert res.backend == "quadprog" and res.v.tobytes() == ref.tobytes()
        assert res.fallbacks == ()
    assert "one-pass merge failed" in caplog.text


def test_prepare_solves_once_with_every_backend_of_the_chain(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """HQPMerger.prepare builds the chain and solves a small hierarchy with each backend (a
    node does it before its loop, so that no fallback compiles its loop mid-mission); a
    backend that fails there is only logged."""
    asked: list[str] = []
    real = LexicographicSolver.solve

    def spy(self: LexicographicSolver, problem: Any) -> Any:
        asked.append(self.name)
        if self.name == "daqp":
            raise SolverError("daqp", "refused (test)")
        return real(self, problem)

    monkeypatch.setattr(LexicographicSolver, "solve", spy)
    merger = HQPMerger(fallback=["quadprog", "daqp"])
    merger.prepare()
    assert [s.name for s in merger.chain] == ["daqp-hier", "quadprog", "daqp"]
    assert asked == ["quadprog", "daqp"]
    quadprog = merger.chain[1]
    assert isinstance(quadprog, LexicographicSolver)
    assert quadprog.kernel() is not None  # loaded (and compiled) by the warm-up
