"""Tick rows and transitions: typed records that survive a JSON round trip."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest

from hqp_caging.errors import StateError
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.records import TICK_COLUMNS, TickRow, Transition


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
