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

Log time starts at :data:`LOG_EPOCH_S` (fixed, so two runs give the same file).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import Writer

from hqp_caging.app.results import MissionResult
from hqp_caging.interfaces.records import ROPE_RECORD_COLUMNS

__all__ = ["LOG_EPOCH_S", "write_mcap"]

#: Unix time of the mission's t = 0 in the log [s].
LOG_EPOCH_S = 1_700_000_000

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


def _stamp(t: float) -> tuple[int, dict[str, int]]:
    ns = round((LOG_EPOCH_S + t) * 1e9)
    return ns, {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _clean(row: dict[str, Any]) -> dict[str, Any]:
    return {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()
    }


def write_mcap(result: MissionResult, path: Path, fix_rate_hz: float = 2.0) -> Path:
    """Write the mission log to ``path`` and return it."""
    scn = result.scenario
    origin = scn.geo_origin
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="hqp-caging")
        fix_schema = w.register_schema(
            "foxglove.LocationFix", "jsonschema", json.dumps(_LOCATION_FIX).encode()
        )
        free_schema = w.register_schema(
            "hqp_caging.Record", "jsonschema", json.dumps(_FREE).encode()
        )
        ch: dict[str, int] = {}
        for topic in ("/port/fix", "/starboard/fix", "/target/fix", "/goal/fix"):
            ch[topic] = w.register_channel(topic, "json", fix_schema)
        if "rope" in result.truth:
            ch["/object/fix"] = w.register_channel("/object/fix", "json", fix_schema)
            ch["/rope"] = w.register_channel("/rope", "json", free_schema)
        for topic in ("/port/state", "/starboard/state", "/mission/transitions"):
            ch[topic] = w.register_channel(topic, "json", free_schema)
        if result.plans:
            ch["/guidance/plan"] = w.register_channel("/guidance/plan", "json", free_schema)

        def fix(topic: str, t: float, x: float, y: float, sigma: float) -> None:
            ns, stamp = _stamp(t)
            lat, lon = origin.to_geodetic(x, y)
            msg = {
                "timestamp": stamp,
                "frame_id": topic.split("/")[1],
                "latitude": lat,
                "longitude": lon,
                "altitude": 0.0,
                "position_covariance": [sigma**2, 0, 0, 0, sigma**2, 0, 0, 0, 0],
                "position_covariance_type": 2,
            }
            w.add_message(ch[topic], ns, json.dumps(msg).encode(), ns)

        for label, point in (("/target/fix", scn.target), ("/goal/fix", scn.goal)):
            fix(label, 0.0, *scn.local(point), 0.0)
        for role in ("port", "starboard"):
            arr = result.truth[role]
            if len(arr) == 0:
                continue
            step = max(1, round(1.0 / (fix_rate_hz * max(arr[1, 0] - arr[0, 0], 1e-9))))
            for row in arr[::step]:
                fix(f"/{role}/fix", float(row[0]), float(row[1]), float(row[2]), 0.0)
        if "rope" in result.truth:
            rope = result.truth["rope"]
            cols = ROPE_RECORD_COLUMNS
            ix, iy, it = cols.index("object_x"), cols.index("object_y"), cols.index("tension_max")
            for row in rope[::5]:  # 2 Hz
                fix("/object/fix", float(row[0]), float(row[ix]), float(row[iy]), 0.0)
            for row in result.truth["rope_nodes"]:
                t = float(row[0])
                ns, _ = _stamp(t)
                pts = [origin.to_geodetic(float(x), float(y)) for x, y in row[1:].reshape(-1, 2)]
                k = min(int(np.searchsorted(rope[:, 0], t)), len(rope) - 1)
                msg = {"t": t, "nodes_latlon": pts, "tension_max_n": float(rope[k, it])}
                w.add_message(ch["/rope"], ns, json.dumps(msg).encode(), ns)
        for row in result.ticks:
            ns, _ = _stamp(float(row["t"]))
            w.add_message(ch[f"/{row['vessel']}/state"], ns, json.dumps(_clean(row)).encode(), ns)
        for tr in result.transitions:
            ns, _ = _stamp(float(tr["t"]))
            w.add_message(ch["/mission/transitions"], ns, json.dumps(tr).encode(), ns)
        for vessel, r in result.plans:
            ns, _ = _stamp(r.t)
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
                "points_latlon": [origin.to_geodetic(x, y) for x, y in r.points],
            }
            w.add_message(ch["/guidance/plan"], ns, json.dumps(msg).encode(), ns)
        w.finish()  # type: ignore[no-untyped-call]
    return path
