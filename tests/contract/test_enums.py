"""Mode fields are enums on our side and the same strings on the wire."""

from __future__ import annotations

import enum

import msgpack
import pytest

from schemas import (
    ChangeKind,
    DecodeError,
    DoorState,
    ErrorCode,
    MapChange,
    MapUpdate,
    ObjectInfo,
    PlanStatus,
    SensorKind,
    decode,
    encode,
)
from schemas.codec import to_wire
from schemas.keys import KeyKind, Keys
from schemas.robot import ActionStatus, EventStatus, TaskEvent, TaskEventKind, TaskOutcome
from services.domain.replan import FailureKind


def test_enum_fields_travel_as_their_strings() -> None:
    typed = ObjectInfo(name="d1", classes=("HingedDoor",), sensing=SensorKind.ULTRASONIC, state=DoorState.AJAR)
    assert to_wire(typed)["sensing"] == "ultrasonic" and to_wire(typed)["state"] == "ajar"
    assert type(to_wire(typed)["state"]) is str
    upd = MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="d1", state=DoorState.CLOSED),))
    raw = msgpack.unpackb(encode(upd))
    assert raw["changes"][0]["state"] == "closed"
    back = decode(encode(upd), MapUpdate)
    assert back.changes[0].state is DoorState.CLOSED  # decoded as the enum, not a bare string


def test_a_state_outside_the_enum_is_refused_naming_the_field() -> None:
    raw = {"_type": MapUpdate.TYPE, "_v": 1,
           "changes": [{"kind": "door_state", "subject": "d1", "state": "melted"}]}
    with pytest.raises(DecodeError) as exc:
        decode(msgpack.packb(raw), MapUpdate)
    assert exc.value.code is ErrorCode.BAD_REQUEST
    assert "changes[0].state" in exc.value.message and "melted" in exc.value.message


@pytest.mark.parametrize("source", [PlanStatus, ActionStatus, TaskOutcome, FailureKind])
def test_event_status_holds_every_status_an_event_reports(source: type[enum.StrEnum]) -> None:
    missing = {m.value for m in source} - {s.value for s in EventStatus}
    assert not missing, f"EventStatus lacks {sorted(missing)} of {source.__name__}"


def test_an_event_status_outside_the_enum_is_refused() -> None:
    ev = TaskEvent(robot="r", task_id="t", seq=1, kind=TaskEventKind.FINISHED, status=EventStatus.SUCCEEDED)
    assert decode(encode(ev), TaskEvent).status is EventStatus.SUCCEEDED
    raw = msgpack.unpackb(encode(ev))
    raw["status"] = "exploded"
    with pytest.raises(DecodeError) as exc:
        decode(msgpack.packb(raw), TaskEvent)
    assert "status" in exc.value.message


def test_every_key_row_has_a_kind_of_the_enum() -> None:
    rows = Keys().table()
    assert rows and all(isinstance(r.kind, KeyKind) for r in rows)
    assert {r.kind for r in rows} == set(KeyKind)  # every kind is used by some key
