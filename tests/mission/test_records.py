"""Tick rows, transitions and planned paths: typed records that survive a JSON round trip."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest

from hqp_caging.errors import StateError
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.records import TICK_COLUMNS, PathRecord, TickRow, Transition


def _row(**kw: Any) -> TickRow:
    values: dict[str, Any] = {name: 0.0 for name in TICK_COLUMNS}
    values.update(vessel="port", phase="APPROACH", stale=False, backend="daqp-hier")
    values.update(active="barycenter", saturated=True, fallback=False, note="")
    values.update(kw)
    return TickRow(**values)


def test_columns_are_the_fields_in_order() -> None:
    row = _row(t=1.5)
    assert tuple(row.as_dict()) == TICK_COLUMNS
    assert TICK_COLUMNS[0] == "t" and TICK_COLUMNS[-1] == "merge_us"


def test_tick_row_round_trips_through_json_with_nan_as_null() -> None:
    """JSON has no NaN: the node writes null, and from_dict reads it back as NaN."""
    row = _row(t=2.0, merge_us=math.nan, goal_angle=1.25, note="hqp: ok")
    text = json.dumps(
        {
            k: (None if isinstance(v, float) and math.isnan(v) else v)
            for k, v in row.as_dict().items()
        }
    )
    back = TickRow.from_dict({"type": "tick", **json.loads(text)})  # extra keys ignored
    assert math.isnan(back.merge_us)
    assert back.as_dict() | {"merge_us": 0.0} == row.as_dict() | {"merge_us": 0.0}


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"cmd_speed": "fast"}, "cmd_speed"),
        ({"stale": 1}, "stale"),
        ({"vessel": 3}, "vessel"),
        ({"t": True}, "t"),
    ],
)
def test_ill_typed_field_is_named(change: dict[str, Any], field: str) -> None:
    record = _row().as_dict() | change
    with pytest.raises(StateError) as info:
        TickRow.from_dict(record)
    assert field in str(info.value)


def test_missing_field_is_named() -> None:
    record = _row().as_dict()
    del record["cmd_backward"]
    with pytest.raises(StateError) as info:
        TickRow.from_dict(record)
    assert "cmd_backward" in str(info.value)


def test_transition_of_supervisor_entry_and_shift() -> None:
    tr = Transition.of("starboard", 12.34567, Phase.TRANSPORT, "caged")
    assert tr == Transition(12.346, "starboard", "TRANSPORT", "caged")
    assert tr.shifted(0.5).t == pytest.approx(12.846)
    assert Transition.from_dict(tr.as_dict()) == tr


def test_transition_with_unknown_phase_is_refused() -> None:
    with pytest.raises(StateError) as info:
        Transition.from_dict({"t": 1.0, "vessel": "port", "state": "DANCE", "reason": ""})
    assert "state" in str(info.value)


def test_shifted_row_moves_only_time() -> None:
    row = _row(t=3.0, cmd_vx=0.7)
    moved = row.shifted(10.0)
    assert moved.t == 13.0 and moved.cmd_vx == 0.7 and row.t == 3.0


def _plan(**kw: Any) -> PathRecord:
    values: dict[str, Any] = {
        "t": 81.9,
        "phase": Phase.TRANSPORT,
        "attempt": 0,
        "reason": "entering TRANSPORT",
        "replan": False,
        "start": (14.0, 47.0, 0.35),
        "goal": (43.1, 79.0),
        "heading": 1.2,
        "length": 61.5,
        "points": ((14.0, 47.0), (14.9, 47.4), (43.1, 79.0)),
    }
    values.update(kw)
    return PathRecord(**values)


def test_path_record_round_trips_through_the_node_log() -> None:
    """A node writes its plans with finite_json (NaN -> null) and the rehearsal reads them back."""
    from hqp_caging.app.logio import finite_json

    for rec in (
        _plan(),
        _plan(
            replan=True,
            reason="missed the goal; plan failed: no path",
            start=(math.nan, math.nan, math.nan),
            goal=(math.nan, math.nan),
            heading=math.nan,
            length=0.0,
            points=(),
        ),
    ):
        text = json.dumps({"type": "plan", **finite_json(rec.as_dict())}, allow_nan=False)
        back = PathRecord.from_dict(json.loads(text))
        assert back.phase is rec.phase and back.points == rec.points
        assert back.as_dict().keys() == rec.as_dict().keys()
        assert json.dumps(finite_json(back.as_dict())) == json.dumps(finite_json(rec.as_dict()))
    shifted = _plan().shifted(2.5)
    assert shifted.t == pytest.approx(84.4) and shifted.points == _plan().points


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"phase": "CIRCLING"}, "phase"),
        ({"attempt": -1}, "attempt"),
        ({"attempt": 1.5}, "attempt"),
        ({"start": [1.0, 2.0]}, "start"),
        ({"goal": "here"}, "goal"),
        ({"points": [[1.0, 2.0], [3.0]]}, "points"),
        ({"points": [[1.0, None]]}, "points"),
        ({"replan": "yes"}, "replan"),
        ({"length": None, "t": "soon"}, "t"),
    ],
)
def test_ill_formed_path_record_is_named(change: dict[str, Any], field: str) -> None:
    record = _plan().as_dict() | change
    with pytest.raises(StateError) as info:
        PathRecord.from_dict(record)
    assert field in str(info.value)
