"""MCAP log of a mission, for Foxglove Studio (JSON messages with JSON schemas).

Topics:

* ``/port/fix``, ``/starboard/fix``, ``/target/fix``, ``/goal/fix``:
  ``foxglove.LocationFix`` (latitude, longitude): the boats' true positions at
  2 Hz and the fixed target and goal, so the Map panel shows the mission on
  the lake;
* ``/port/state``, ``/starboard/state``: each merger tick of each vessel
  (phase, estimate, command, active tasks, backend, notes);
* ``/mission/transitions``: each phase change with its reason;
* ``/guidance/plan``: each planned path (planned guidance): vessel, phase, attempt,
  reason, whether a re-plan, length and the polyline (local x, y and lat/lon);
* ``/object/fix`` (``foxglove.LocationFix``, 2 Hz) and ``/rope`` (node
  latitudes/longitudes and the largest tension, 1 Hz) when the run has a rope.

Log time starts at :data:`LOG_EPOCH_S` (fixed, so two runs give the same messages).

The log is written as the mission runs (:class:`MissionLog`, on a
:class:`~hqp_caging.app.logio.McapStream`): the runner or the node feeds it
what was recorded since the last call, and a process killed mid-mission
leaves a file readable up to its last second
(:func:`hqp_caging.app.logio.read_mcap`). :func:`write_mcap` writes a finished
:class:`MissionResult` through the same code, so both give the same messages.
"""

from __future__ import annotations

import bisect
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from hqp_caging.app.logio import McapStream
from hqp_caging.app.results import MissionResult
from hqp_caging.app.scenario import Scenario
from hqp_caging.interfaces.records import ROPE_RECORD_COLUMNS
from hqp_caging.mission.records import TickRow, Transition

__all__ = ["LOG_EPOCH_S", "MissionLog", "write_mcap"]

_Row = TypeVar("_Row", TickRow, Transition)

#: Unix time of the mission's t = 0 in the log [s].
LOG_EPOCH_S = 1_700_000_000
#: Columns of the rope record used by the log.
_ROPE_T, _ROPE_TENSION_MAX, _ROPE_OBJECT_X, _ROPE_OBJECT_Y = (
    ROPE_RECORD_COLUMNS.index(c) for c in ("t", "tension_max", "object_x", "object_y")
)

_LOCATION_FIX = {
    "title": "foxglove.LocationFix",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
        },
        "frame_id": {"type": "string"},
        "latitude": {"type": "number"},
        "longitude": {"type": "number"},
        "altitude": {"type": "number"},
        "position_covariance": {"type": "array", "items": {"type": "number"}},
        "position_covariance_type": {"type": "integer"},
    },
}
_FREE = {"type": "object"}

Rows = Sequence[Sequence[float]] | np.ndarray[Any, Any]


def _stamp(t: float) -> tuple[int, dict[str, int]]:
    ns = round((LOG_EPOCH_S + t) * 1e9)
    return ns, {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _clean(row: dict[str, Any]) -> dict[str, Any]:
    return {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()
    }


class MissionLog:
    """A mission's MCAP log, written as the mission runs (see the module docstring).

    Feed it with :meth:`feed` (the whole record so far each time: it keeps
    cursors and writes only what is new), then :meth:`close`.

    Args:
        path: the ``log.mcap`` file.
        scenario: the scenario (origin, target, goal).
        rope: the run has a rope and object (``/object/fix`` and ``/rope`` topics).
        fix_rate_hz: rate of the ``/<role>/fix`` messages [Hz].
        flush_s: longest wall time a message stays in the process [s].
    """

    def __init__(
        self,
        path: Path,
        scenario: Scenario,
        rope: bool,
        fix_rate_hz: float = 2.0,
        flush_s: float = 1.0,
    ) -> None:
        self.scenario = scenario
        self.origin = scenario.geo_origin
        self.rope = rope
        self.fix_rate_hz = fix_rate_hz
        self.stream = McapStream(path, flush_s=flush_s)
        w = self.stream
        fix_schema = w.register_schema(
            "foxglove.LocationFix", "jsonschema", json.dumps(_LOCATION_FIX).encode()
        )
        free_schema = w.register_schema(
            "hqp_caging.Record", "jsonschema", json.dumps(_FREE).encode()
        )
        ch: dict[str, int] = {}
        for topic in ("/port/fix", "/starboard/fix", "/target/fix", "/goal/fix"):
            ch[topic] = w.register_channel(topic, "json", fix_schema)
        if rope:
            ch["/object/fix"] = w.register_channel("/object/fix", "json", fix_schema)
            ch["/rope"] = w.register_channel("/rope", "json", free_schema)
        for topic in ("/port/state", "/starboard/state", "/mission/transitions"):
            ch[topic] = w.register_channel(topic, "json", free_schema)
        self.channels = ch
        self._free_schema = free_schema
        self._truth_next = {"port": 0, "starboard": 0}
        self._truth_step: dict[str, int] = {}
        self._rope_seen = 0
        self._rope_next_fix = 0
        self._rope_t: list[float] = []
        self._rope_tension: list[float] = []
        self._nodes_next = 0
        self._ticks_next: list[int] = []
        self._transitions_next: list[int] = []
        for label, point in (("/target/fix", scenario.target), ("/goal/fix", scenario.goal)):
            self._fix(label, 0.0, *scenario.local(point))

    # ------------------------------------------------------------ messages
    def _fix(self, topic: str, t: float, x: float, y: float, sigma: float = 0.0) -> None:
        ns, stamp = _stamp(t)
        lat, lon = self.origin.to_geodetic(x, y)
        msg = {
            "timestamp": stamp,
            "frame_id": topic.split("/")[1],
            "latitude": lat,
            "longitude": lon,
            "altitude": 0.0,
            "position_covariance": [sigma**2, 0, 0, 0, sigma**2, 0, 0, 0, 0],
            "position_covariance_type": 2,
        }
        self.stream.add(self.channels[topic], ns, json.dumps(msg).encode())

    def _record(self, topic: str, t: float, row: Mapping[str, Any]) -> None:
        ns, _ = _stamp(t)
        self.stream.add(self.channels[topic], ns, json.dumps(row).encode())

    # ---------------------------------------------------------------- feed
    def feed(
        self,
        truth: Mapping[str, Rows],
        ticks: Sequence[Sequence[TickRow]] = (),
        transitions: Sequence[Sequence[Transition]] = (),
        final: bool = False,
    ) -> None:
        """Write what is new since the last call.

        Args:
            truth: the records so far: ``"port"``, ``"starboard"`` (rows ``t, x, y, ...``)
                and, with a rope, ``"rope"`` and ``"rope_nodes"`` (as in
                :attr:`MissionResult.truth`).
            ticks: tick rows so far, one list per source (e.g. per vessel); the new
                rows of one call are written in time order.
            transitions: transition rows so far, one list per source.
            final: the records are complete (a rope snapshot waiting for its
                tension sample is written with the last one).
        """
        for role in ("port", "starboard"):
            if role in truth:
                self._feed_truth(role, truth[role], final)
        if self.rope and "rope" in truth:
            self._feed_rope(truth["rope"], truth.get("rope_nodes", ()), final)
        new_ticks = _new_rows(ticks, self._ticks_next)
        for row in sorted(new_ticks, key=lambda r: r.t):
            self._record(f"/{row.vessel}/state", row.t, _clean(row.as_dict()))
        new_tr = _new_rows(transitions, self._transitions_next)
        for tr in sorted(new_tr, key=lambda r: (r.t, r.vessel)):
            self._record("/mission/transitions", tr.t, tr.as_dict())
        self.stream.poll()

    def _feed_truth(self, role: str, arr: Rows, final: bool) -> None:
        n = len(arr)
        step = self._truth_step.get(role)
        if step is None:
            if n >= 2:
                dt = float(arr[1][0]) - float(arr[0][0])
                step = max(1, round(1.0 / (self.fix_rate_hz * max(dt, 1e-9))))
            elif n == 1 and final:
                step = 1
            else:
                return
            self._truth_step[role] = step
        k = self._truth_next[role]
        while k < n:
            row = arr[k]
            self._fix(f"/{role}/fix", float(row[0]), float(row[1]), float(row[2]))
            k += step
        self._truth_next[role] = k

    def _feed_rope(self, rope: Rows, nodes: Rows, final: bool) -> None:
        n = len(rope)
        for k in range(self._rope_seen, n):
            row = rope[k]
            self._rope_t.append(float(row[_ROPE_T]))
            self._rope_tension.append(float(row[_ROPE_TENSION_MAX]))
        self._rope_seen = n
        k = self._rope_next_fix
        while k < n:  # 2 Hz (the record is 10 Hz)
            row = rope[k]
            t = float(row[_ROPE_T])
            self._fix("/object/fix", t, float(row[_ROPE_OBJECT_X]), float(row[_ROPE_OBJECT_Y]))
            k += 5
        self._rope_next_fix = k
        last_t = self._rope_t[-1] if self._rope_t else -math.inf
        origin = self.origin
        while self._nodes_next < len(nodes) and self._rope_t:
            row = np.asarray(nodes[self._nodes_next], dtype=np.float64)
            t = float(row[0])
            if t > last_t and not final:
                break  # its tension sample is not recorded yet
            pts = [origin.to_geodetic(float(x), float(y)) for x, y in row[1:].reshape(-1, 2)]
            i = min(bisect.bisect_left(self._rope_t, t), len(self._rope_t) - 1)
            msg = {"t": t, "nodes_latlon": pts, "tension_max_n": self._rope_tension[i]}
            self._record("/rope", t, msg)
            self._nodes_next += 1

    def plans(self, plans: Sequence[tuple[str, Any]]) -> None:
        """Write planned guidance's paths, ``(vessel, PathRecord)`` in time order."""
        if not plans:
            return
        topic = "/guidance/plan"
        if topic not in self.channels:
            self.channels[topic] = self.stream.register_channel(topic, "json", self._free_schema)
        for vessel, r in plans:
            msg = {
                "t": r.t,
                "vessel": vessel,
                "phase": r.phase.name,
                "attempt": r.attempt,
                "reason": r.reason,
                "replan": r.replan,
                "length_m": r.length,
                "heading_rad": r.heading if math.isfinite(r.heading) else None,
                "points_xy": r.points,
                "points_latlon": [self.origin.to_geodetic(x, y) for x, y in r.points],
            }
            self._record(topic, float(r.t), msg)

    def flush(self) -> None:
        """Hand everything written so far to the operating system."""
        self.stream.flush()

    def close(self) -> None:
        """Finish the file (index and summary)."""
        self.stream.close()


def _new_rows(sources: Sequence[Sequence[_Row]], cursors: list[int]) -> list[_Row]:
    while len(cursors) < len(sources):
        cursors.append(0)
    out: list[_Row] = []
    for i, rows in enumerate(sources):
        out.extend(rows[cursors[i] :])
        cursors[i] = len(rows)
    return out


def write_mcap(result: MissionResult, path: Path, fix_rate_hz: float = 2.0) -> Path:
    """Write the log of a finished mission to ``path`` and return it."""
    log = MissionLog(path, result.scenario, "rope" in result.truth, fix_rate_hz)
    try:
        log.feed(result.truth, [result.ticks], [result.transitions], final=True)
        log.plans(result.plans)
    finally:
        log.close()
    return path
