"""Path requests on a worker thread (the boat node's planner): the tick goes on meanwhile."""

from __future__ import annotations

import dataclasses
import math
import threading

import pytest

from hqp_caging.errors import GuidanceError
from hqp_caging.guidance import Circle, PlannedPath, search_budget_scope
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.supervisor import Supervisor
from hqp_caging.mission.supervisor.guided import RETRY_S
from hqp_caging.mission.supervisor.planning import (
    BackgroundPlanner,
    PlanJob,
    PlanTicket,
)
from tests.mission.test_guided import GOAL, PLANNED, TARGET, belief, phase

NORTH = math.pi / 2


class GatedPlanner:
    """A :class:`BackgroundPlanner` whose requests wait for :meth:`release` before planning."""

    def __init__(self, fail: bool = False) -> None:
        self.inner = BackgroundPlanner("test.planner")
        self.gate = threading.Event()
        self.fail = fail
        self.tickets: list[PlanTicket] = []

    def submit(self, job: PlanJob) -> PlanTicket:
        def gated() -> PlannedPath:
            assert self.gate.wait(30.0), "gate never released"
            if self.fail:
                raise GuidanceError((0.0, 0.0, 0.0), (0.0, 0.0), "no clear path (test)")
            return job()

        ticket = self.inner.submit(gated)
        self.tickets.append(ticket)
        return ticket

    def release(self) -> None:
        """Let every request plan, and wait until they are done."""
        self.gate.set()
        for ticket in self.tickets:
            for _ in range(3000):
                if ticket.done():
                    break
                threading.Event().wait(0.01)
            assert ticket.done()


class JoinedPlanner:
    """Plans on a worker thread but waits for the result (as inline, through the thread)."""

    def __init__(self) -> None:
        self.inner = BackgroundPlanner("test.joined")

    def submit(self, job: PlanJob) -> PlanTicket:
        ticket = self.inner.submit(job)
        while not ticket.done():
            threading.Event().wait(0.001)
        return ticket


def test_while_a_request_runs_the_phase_uses_point_guidance_and_asks_once() -> None:
    """APPROACH with its path request under way: point guidance at the object, one request
    only; once it is done, the next tick follows the path planned from the request's pose."""
    runner = GatedPlanner()
    sup = Supervisor(role="port", goal=GOAL, guidance=PLANNED, planner=runner)
    gs = sup.state.guided
    for i in range(5):
        plan = sup.step(belief(0.1 * i, (0.5 * i, 0.0), NORTH))
        assert plan.barycenter_goal == TARGET  # the phase's point guidance
        assert gs.planned is None and gs.records == []
    assert runner.inner.stats.requests == 1
    assert gs.pending is not None and gs.pending.t == 0.0
    runner.release()
    sup.step(belief(0.5, (2.5, 0.0), NORTH))
    gs = sup.state.guided  # (the same object; forget the narrowing above)
    assert gs.pending is None and gs.planned is not None
    rec = gs.records[0]
    assert rec.phase is Phase.APPROACH and not rec.replan
    assert rec.t == 0.0  # the time of the request ...
    assert rec.start[:2] == pytest.approx((0.0, 0.0), abs=0.5)  # ... and its pose
    assert gs.reference is not None
    assert runner.inner.summary()["finished"] == 1


def test_a_request_finishing_after_its_phase_is_dropped() -> None:
    """The approach request still runs when the formation reaches TRANSPORT: its path is
    dropped, and the transport path is asked for and used instead."""
    runner = GatedPlanner()
    sup = Supervisor(role="port", goal=GOAL, guidance=PLANNED, planner=runner)
    sup.step(belief(0.0, (0.0, 0.0), NORTH))
    sup.step(belief(1.0, (0.0, 38.0), NORTH))
    assert phase(sup) is Phase.OVERTAKE
    sup.step(belief(2.0, (0.0, 45.5), NORTH))
    assert phase(sup) is Phase.TRANSPORT
    gs = sup.state.guided
    assert runner.inner.stats.requests == 1  # nothing asked while the first one runs
    runner.release()
    sup.step(belief(3.0, (0.0, 46.0), NORTH, peer_phase=Phase.TRANSPORT))  # drops, asks anew
    assert runner.inner.stats.requests == 2
    runner.release()
    sup.step(belief(4.0, (0.0, 46.5), NORTH, peer_phase=Phase.TRANSPORT))
    assert [r.phase for r in gs.records] == [Phase.TRANSPORT]
    assert gs.records[0].t == 3.0
    assert gs.planned is not None and gs.key == (Phase.TRANSPORT, 0)


def test_a_failed_background_request_is_retried_later() -> None:
    """A request that fails on the worker: a failed record, point guidance, retry RETRY_S on."""
    runner = GatedPlanner(fail=True)
    sup = Supervisor(role="port", goal=GOAL, guidance=PLANNED, planner=runner)
    sup.step(belief(0.0, (0.0, 0.0), NORTH))
    runner.release()
    plan = sup.step(belief(0.5, (0.0, 0.5), NORTH))
    gs = sup.state.guided
    assert plan.barycenter_goal == TARGET
    assert len(gs.records) == 1 and gs.records[0].length == 0.0
    assert "plan failed: no clear path (test)" in gs.records[0].reason
    assert gs.retry_t == pytest.approx(0.5 + RETRY_S)
    sup.step(belief(1.0, (0.0, 1.0), NORTH))
    assert runner.inner.stats.requests == 1  # not before the retry time
    sup.step(belief(0.5 + RETRY_S, (0.0, 2.0), NORTH))
    assert runner.inner.stats.requests == 2


def test_a_worker_thread_plans_as_the_tick_does() -> None:
    """The same ticks with requests on a worker thread (awaited) give the same paths, even
    inside the main thread's own (spent) search-budget scope: budgets are per thread."""
    # an obstacle of its own, so that no other test's plans are in the planner's caches
    g = dataclasses.replace(PLANNED, obstacles=(Circle(-17.3, 21.1, 3.71),))
    inline = Supervisor(role="port", goal=GOAL, guidance=g)
    worker = Supervisor(role="port", goal=GOAL, guidance=g, planner=JoinedPlanner())
    steps = [(0.0, (0.0, 0.0)), (1.0, (0.0, 38.0)), (2.0, (0.0, 45.5)), (3.0, (0.0, 46.0))]
    with search_budget_scope(0.0):  # the worker first: nothing cached yet
        for t, bary in steps:
            worker.step(belief(t, bary, NORTH))
    for t, bary in steps:
        inline.step(belief(t, bary, NORTH))
    a, b = inline.state.guided.records, worker.state.guided.records
    assert [r.phase for r in a] == [Phase.APPROACH, Phase.TRANSPORT]
    assert a == b
