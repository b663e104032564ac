"""What one vessel's software records: a row per merger tick and its phase transitions.

Both are typed records written to JSON, CSV and the MCAP log through
:meth:`TickRow.as_dict` / :meth:`Transition.as_dict` and read back (from a
node's log) through ``from_dict``, which checks every field. Frames and units:
the local frame (x east, y north) [m], angles counter-clockwise from east
[rad], times on the mission clock [s].
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hqp_caging.errors import StateError
from hqp_caging.interfaces.phase import Phase

__all__ = ["TICK_COLUMNS", "PathRecord", "TickRow", "Transition"]


def _field(record: Mapping[str, Any], name: str, kind: type) -> Any:
    """``record[name]`` as ``kind``; JSON's null stands for a non-finite float."""
    if name not in record:
        raise StateError(name, None, "missing from the record")
    value = record[name]
    if kind is float:
        if value is None:
            return math.nan
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise StateError(name, value, "must be a number")
        return float(value)
    if kind is bool:
        if not isinstance(value, bool):
            raise StateError(name, value, "must be true or false")
        return value
    if not isinstance(value, str):
        raise StateError(name, value, "must be a string")
    return value


@dataclass(slots=True)
class TickRow:
    """One merger tick of one vessel (a row of ``timeseries.csv``).

    Attributes:
        t: mission time [s].
        vessel: ``"port"`` or ``"starboard"``.
        phase: the supervisor's phase after the tick (its name).
        est_x, est_y: own estimated position [m].
        est_psi: own estimated heading [rad].
        stale: the own estimate was too old (the vessel was stopped).
        peer_x, peer_y: the peer's position the tick used [m] (NaN without a plan).
        goal_x, goal_y: the barycenter task's desired value [m].
        goal_angle: the orientation task's desired value [rad].
        cmd_vx, cmd_vy: the commanded velocity [m/s].
        cmd_speed: its norm [m/s].
        cmd_backward: its component against the formation's advancing direction [m/s], >= 0.
        backend: what produced the command (an HQP backend, ``"nsb"``,
            ``"zero"``; empty when nothing was merged: an override or a stale
            estimate).
        active: the tasks that shaped the command, comma-separated.
        saturated: a speed bound limited the command.
        fallback: the merger fell back from its first backend.
        note: why the command is what it is (a fallback, a safe stop, the plan's reason).
        merge_us: wall time of the merge alone [us] (NaN without a merge).
    """

    t: float
    vessel: str
    phase: str
    est_x: float
    est_y: float
    est_psi: float
    stale: bool
    peer_x: float
    peer_y: float
    goal_x: float
    goal_y: float
    goal_angle: float
    cmd_vx: float
    cmd_vy: float
    cmd_speed: float
    cmd_backward: float
    backend: str
    active: str
    saturated: bool
    fallback: bool
    note: str
    merge_us: float

    def as_dict(self) -> dict[str, Any]:
        """The row as a mapping of :data:`TICK_COLUMNS` to values."""
        return {name: getattr(self, name) for name in TICK_COLUMNS}

    def shifted(self, dt: float) -> TickRow:
        """The same row ``dt`` [s] later (another clock's time axis)."""
        return dataclasses.replace(self, t=self.t + dt)

    @classmethod
    def from_dict(cls, record: Mapping[str, Any]) -> TickRow:
        """A row read back from JSON (null for a non-finite float); other keys are ignored.

        Raises:
            StateError: naming the first missing or ill-typed field.
        """
        return cls(**{name: _field(record, name, kind) for name, kind in _TICK_KINDS.items()})


def _phase_name(record: Mapping[str, Any], name: str) -> str:
    """``record[name]``, a :class:`Phase` member's name."""
    value = _field(record, name, str)
    if value not in Phase.__members__:
        raise StateError(name, value, f"must be one of {sorted(Phase.__members__)}")
    return str(value)


def _kind(annotation: object) -> type:
    return {"float": float, "bool": bool, "str": str}[str(annotation)]


_TICK_KINDS: dict[str, type] = {f.name: _kind(f.type) for f in dataclasses.fields(TickRow)}

#: The columns of a tick row, in order (the header of ``timeseries.csv``).
TICK_COLUMNS: tuple[str, ...] = tuple(_TICK_KINDS)


@dataclass(frozen=True, slots=True)
class Transition:
    """A phase change of one vessel's supervisor.

    Attributes:
        t: mission time [s], rounded to the millisecond.
        vessel: ``"port"`` or ``"starboard"``.
        state: the new phase's name.
        reason: why the supervisor switched.
    """

    t: float
    vessel: str
    state: str
    reason: str

    @classmethod
    def of(cls, vessel: str, t: float, phase: Phase, reason: str) -> Transition:
        """The record of a supervisor's ``(t, phase, reason)`` entry."""
        return cls(round(t, 3), vessel, phase.name, reason)

    def as_dict(self) -> dict[str, Any]:
        """``{t, vessel, state, reason}``."""
        return {"t": self.t, "vessel": self.vessel, "state": self.state, "reason": self.reason}

    def shifted(self, dt: float) -> Transition:
        """The same transition ``dt`` [s] later, rounded to the millisecond."""
        return Transition(round(self.t + dt, 3), self.vessel, self.state, self.reason)

    @classmethod
    def from_dict(cls, record: Mapping[str, Any]) -> Transition:
        """A transition read back from JSON.

        Raises:
            StateError: naming the first missing or ill-typed field, or an
                unknown phase name.
        """
        t = _field(record, "t", float)
        state = _phase_name(record, "state")
        return cls(t, _field(record, "vessel", str), state, _field(record, "reason", str))


@dataclass(frozen=True)
class PathRecord:
    """One planned path, as it was planned (planned guidance).

    Attributes:
        t: when it was planned [s].
        phase: the phase it serves (APPROACH, which OVERTAKE follows on, or TRANSPORT).
        attempt: the capture attempt.
        reason: why it was planned (entering the phase, or the re-plan's reason).
        replan: planned within a phase (not on entering it or a new attempt).
        start: the formation's pose it starts from (x [m], y [m], sigma_o [rad]);
            NaN for a plan that failed.
        goal: where it ends [m] (NaN: failed).
        heading: its final leg's heading [rad] (NaN: failed).
        length: its length [m] (0: failed).
        points: the path sampled every metre or so [m] (plots and logs; empty: failed).
    """

    t: float
    phase: Phase
    attempt: int
    reason: str
    replan: bool
    start: tuple[float, float, float]
    goal: tuple[float, float]
    heading: float
    length: float
    points: tuple[tuple[float, float], ...]

    def as_dict(self) -> dict[str, Any]:
        """The record as JSON-ready values (the phase by name, tuples as lists)."""
        return {
            "t": self.t,
            "phase": self.phase.name,
            "attempt": self.attempt,
            "reason": self.reason,
            "replan": self.replan,
            "start": list(self.start),
            "goal": list(self.goal),
            "heading": self.heading,
            "length": self.length,
            "points": [list(p) for p in self.points],
        }

    def shifted(self, dt: float) -> PathRecord:
        """The same record ``dt`` [s] later (another clock's time axis)."""
        return dataclasses.replace(self, t=self.t + dt)

    @classmethod
    def from_dict(cls, record: Mapping[str, Any]) -> PathRecord:
        """A record read back from JSON (null for a non-finite float); other keys are ignored.

        Raises:
            StateError: naming the first missing or ill-typed field, or an
                unknown phase name.
        """
        phase = _phase_name(record, "phase")
        attempt = record.get("attempt")
        if isinstance(attempt, bool) or not isinstance(attempt, int) or attempt < 0:
            raise StateError("attempt", attempt, "must be an integer >= 0")
        start = _floats(record, "start", 3)
        goal = _floats(record, "goal", 2)
        raw = record.get("points")
        if not isinstance(raw, list):
            raise StateError("points", raw, "must be a list of [x, y] pairs")
        points = tuple(_pair(p) for p in raw)
        return cls(
            t=_field(record, "t", float),
            phase=Phase[phase],
            attempt=attempt,
            reason=_field(record, "reason", str),
            replan=_field(record, "replan", bool),
            start=(start[0], start[1], start[2]),
            goal=(goal[0], goal[1]),
            heading=_field(record, "heading", float),
            length=_field(record, "length", float),
            points=points,
        )


def _floats(record: Mapping[str, Any], name: str, n: int) -> list[float]:
    value = record.get(name)
    if not isinstance(value, list) or len(value) != n:
        raise StateError(name, value, f"must be a list of {n} numbers")
    return [_field({name: v}, name, float) for v in value]


def _pair(p: object) -> tuple[float, float]:
    if not isinstance(p, list) or len(p) != 2:
        raise StateError("points", p, "must be a list of [x, y] pairs")
    x, y = _floats({"points": p}, "points", 2)
    if not (math.isfinite(x) and math.isfinite(y)):
        raise StateError("points", p, "must be finite")
    return (x, y)
