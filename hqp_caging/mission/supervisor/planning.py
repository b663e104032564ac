"""Where planned guidance's path requests run: in the tick, or on a worker thread.

A path request (:func:`~hqp_caging.guidance.plan_best` under a search budget)
can take from milliseconds to a second or more among many obstacles. The
simulator's clock stands still while a tick computes, so there the request
runs in the tick (:data:`INLINE`, deterministic). A boat's clock does not: a
tick that plans for a second stalls everything the node's loop does (the
safety checks, the autopilot's setpoint resend, the peer link). On a boat the
node gives its supervisor a :class:`BackgroundPlanner`: the request runs on a
worker thread, and the supervisor goes on with the phase's previous path, or
the phase's point guidance, until the result is in (see
:mod:`~hqp_caging.mission.supervisor.guided`).

The planner's caches are shared by the process, so every request in the
process runs under one lock, one at a time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from hqp_caging.guidance import PlannedPath
from hqp_caging.interfaces.phase import Phase

__all__ = [
    "INLINE",
    "BackgroundPlanner",
    "InlinePlanner",
    "PendingPlan",
    "PlanRunner",
    "PlanTicket",
    "PlanningStats",
]

#: One path request at a time in a process (the planner's caches are shared).
_PLANNING_LOCK = threading.Lock()

PlanJob = Callable[[], PlannedPath]


class PlanTicket:
    """One submitted path request: its result (a path or the exception it raised) once done."""

    def __init__(self) -> None:
        self._done = threading.Event()
        self._path: PlannedPath | None = None
        self._error: BaseException | None = None
        #: Wall time the request took, from its submission [s] (NaN until done).
        self.wall_s = float("nan")

    def done(self) -> bool:
        """Whether the request has finished (successfully or not)."""
        return self._done.is_set()

    def result(self) -> PlannedPath:
        """The planned path; re-raises the request's exception (GuidanceError: no path).

        Raises:
            RuntimeError: the request has not finished (check :meth:`done`).
        """
        if not self._done.is_set():
            raise RuntimeError("path request not finished")
        if self._error is not None:
            raise self._error
        assert self._path is not None
        return self._path

    def _run(self, job: PlanJob, t0: float) -> None:
        try:
            with _PLANNING_LOCK:
                self._path = job()
        except BaseException as exc:  # handed to the tick that collects it
            self._error = exc
        finally:
            self.wall_s = time.monotonic() - t0
            self._done.set()


@dataclass(frozen=True)
class PendingPlan:
    """A path request the supervisor has submitted and not yet collected.

    Attributes:
        key: the (phase, attempt) the path is for.
        reason: why it was asked for (the record's reason).
        replan: asked for within a phase or on a recapture.
        t: when it was asked for [s] (mission time; the record's time).
        anchor: where the object was taken to be for an approach path [m]
            (None for a transport path).
        ticket: the request.
    """

    key: tuple[Phase, int]
    reason: str
    replan: bool
    t: float
    anchor: tuple[float, float] | None
    ticket: PlanTicket


class PlanRunner(Protocol):
    """Runs path requests for a supervisor."""

    def submit(self, job: PlanJob) -> PlanTicket:
        """Start ``job``; its ticket says when it is done."""
        ...


class InlinePlanner:
    """Runs each request at once, in the caller's thread (the simulator's choice)."""

    def submit(self, job: PlanJob) -> PlanTicket:
        """Run ``job`` now; the ticket is done on return."""
        ticket = PlanTicket()
        ticket._run(job, time.monotonic())
        return ticket


#: The default runner: requests run in the tick.
INLINE = InlinePlanner()


@dataclass
class PlanningStats:
    """What a :class:`BackgroundPlanner` has done.

    Attributes:
        requests: requests submitted.
        finished: requests finished (with a path or an error).
        max_wall_s: the longest request, from submission to its end [s].
    """

    requests: int = 0
    finished: int = 0
    max_wall_s: float = 0.0

    def as_dict(self) -> dict[str, float | int]:
        """JSON-ready values."""
        return {
            "requests": self.requests,
            "finished": self.finished,
            "max_wall_s": self.max_wall_s,
        }


class BackgroundPlanner:
    """Runs each request on its own daemon thread (the boat node's choice).

    The supervisor submits a request only when it has none pending, so at
    most one request per supervisor is under way; all of a process's requests
    share one lock. A request's own search budget bounds its work.
    """

    def __init__(self, name: str = "planner") -> None:
        self.name = name
        self.stats = PlanningStats()
        self._tickets: list[PlanTicket] = []

    def submit(self, job: PlanJob) -> PlanTicket:
        """Start ``job`` on a new daemon thread and return its ticket at once."""
        self._collect()
        ticket = PlanTicket()
        self._tickets.append(ticket)
        self.stats.requests += 1
        th = threading.Thread(
            target=ticket._run, args=(job, time.monotonic()), name=self.name, daemon=True
        )
        th.start()
        return ticket

    def _collect(self) -> None:
        for ticket in [t for t in self._tickets if t.done()]:
            self._tickets.remove(ticket)
            self.stats.finished += 1
            self.stats.max_wall_s = max(self.stats.max_wall_s, ticket.wall_s)

    def summary(self) -> dict[str, float | int]:
        """The counts and the longest request so far (JSON-ready)."""
        self._collect()
        return self.stats.as_dict()
