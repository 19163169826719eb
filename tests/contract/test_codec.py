"""The wire format: round trips, clear errors for bad bytes, every message type."""

from __future__ import annotations

from typing import Any

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from schemas import (
    REGISTRY,
    DecodeError,
    ErrorCode,
    MapChange,
    MapUpdate,
    Message,
    PlanReply,
    PlanRequest,
    PlanStatus,
    TaskKind,
    decode,
    decode_any,
    encode,
)
from schemas.codec import MAX_PAYLOAD
from tests.contract.samples import SAMPLES, strategy_for


def test_every_registered_message_has_a_sample() -> None:
    assert set(REGISTRY) == {type(m).TYPE for m in SAMPLES}


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).TYPE)
def test_sample_round_trips(msg: Message) -> None:
    data = encode(msg)
    assert decode(data, type(msg)) == msg
    assert decode_any(data) == msg


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(sorted(REGISTRY)).flatmap(lambda name: strategy_for(REGISTRY[name])))
def test_any_message_round_trips(msg: Message) -> None:
    assert decode(encode(msg), type(msg)) == msg


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=256))
def test_arbitrary_bytes_give_a_decode_error(data: bytes) -> None:
    try:
        decode(data, PlanRequest)
    except DecodeError as exc:
        assert exc.code in {ErrorCode.DECODE_ERROR, ErrorCode.BAD_REQUEST, ErrorCode.WRONG_TYPE,
                            ErrorCode.WRONG_VERSION}
        assert exc.message
    else:  # only a valid PlanRequest may decode
        pytest.fail(f"{data!r} decoded as a PlanRequest")


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(["robot", "task", "goal", "places", "_type", "_v", "x"]),
                       st.one_of(st.none(), st.integers(-(2**63), 2**64 - 1), st.text(max_size=5), st.lists(st.integers(-(2**63), 2**63), max_size=3),
                                 st.booleans(), st.floats(allow_nan=True))))
def test_wrong_shapes_give_a_decode_error(raw: dict) -> None:
    data = msgpack.packb(raw)
    try:
        msg = decode(data, PlanRequest)
    except DecodeError as exc:
        assert exc.message
    else:
        assert isinstance(msg.robot, str) and isinstance(msg.task, TaskKind)


def test_plain_map_without_tag_is_accepted() -> None:
    msg = decode(msgpack.packb({"robot": "kirobot1", "task": "guidance", "goal": "corridor11"}), PlanRequest)
    assert msg == PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor11")


@pytest.mark.parametrize(("raw", "code", "words"), [
    ({"_type": "tosm.PlanReply", "robot": "r", "task": "guidance"}, ErrorCode.WRONG_TYPE, "tosm.PlanReply"),
    ({"_type": "tosm.PlanRequest", "_v": 99, "robot": "r", "task": "guidance"}, ErrorCode.WRONG_VERSION, "99"),
    ({"robot": "r"}, ErrorCode.BAD_REQUEST, "missing required field 'task'"),
    ({"robot": "r", "task": "fly"}, ErrorCode.BAD_REQUEST, "'fly' is not one of"),
    ({"robot": 3, "task": "patrol"}, ErrorCode.BAD_REQUEST, "robot: expected a string"),
    ({"robot": "r", "task": "patrol", "places": "abc"}, ErrorCode.BAD_REQUEST, "places: expected a list"),
    ({"robot": "r", "task": "patrol", "assigned_at": float("nan")}, ErrorCode.BAD_REQUEST, "finite"),
    ({"robot": "r", "task": "patrol", "colour": "red"}, ErrorCode.BAD_REQUEST, "unknown field(s) colour"),
])
def test_bad_requests_name_the_problem(raw: dict, code: ErrorCode, words: str) -> None:
    with pytest.raises(DecodeError) as info:
        decode(msgpack.packb(raw), PlanRequest)
    assert info.value.code is code
    assert words in info.value.message


def test_empty_and_oversized_payloads() -> None:
    with pytest.raises(DecodeError, match="empty payload"):
        decode(b"", PlanRequest)
    with pytest.raises(DecodeError) as info:
        decode(b"\x00" * (MAX_PAYLOAD + 1), PlanRequest)
    assert info.value.code is ErrorCode.TOO_LARGE


def test_nested_records_and_enums_decode_to_their_types() -> None:
    upd = MapUpdate(changes=(MapChange(kind="door_state", subject="d1", state="closed"),))  # type: ignore[arg-type]
    back = decode(encode(upd), MapUpdate)
    assert type(back.changes[0]) is MapChange and back.changes[0].kind.value == "door_state"
    reply = PlanReply(status=PlanStatus.SOLVED_OPTIMAL, robot="r", task=TaskKind.GUIDANCE,
                      behaviors=(("goto_place", "r", "a", "b"),), timings_ms={"planning": 1.5})
    assert decode(encode(reply), PlanReply).behaviors == (("goto_place", "r", "a", "b"),)


# ------------------------------------------------------------------ the decoder's inline fast paths
# Records decode primitives, optional primitives and sequences of pairs without calling the field
# decoders, and tables check whole columns at once (schemas/tables.py); these cases check that the
# shortcuts accept and refuse exactly what the decoders do.
def _place(**fields: Any) -> bytes:
    import dataclasses

    from schemas import PlaceInfo
    from schemas.codec import pack, to_wire

    row = {**to_wire(PlaceInfo(name="p", classes=("Corridor",), is_leaf=True)), **fields}
    names = [f.name for f in dataclasses.fields(PlaceInfo)]
    return pack({"_type": "tosm.OnDemandDatabase", "_v": 2, "robot": "r", "robot_classes": [], "revision": 0,
                 "velocity": 1.0, "places": {"fields": names, "rows": [[row[n] for n in names]]}})


@pytest.mark.parametrize(("fields", "expect"), [
    ({"boundary": [1, 2.0, 3.5, -4.0]}, ((1.0, 2.0), (3.5, -4.0))),  # flat in a table; ints become floats
    ({"boundary": []}, ()),
])
def test_pairs_of_floats_decode_like_the_item_decoder(fields: dict[str, Any], expect: Any) -> None:
    from schemas import OnDemandDatabase

    db = decode(_place(**fields), OnDemandDatabase)
    assert db.places[0].boundary == expect
    assert all(type(c) is float for pt in db.places[0].boundary for c in pt)


@pytest.mark.parametrize("fields", [
    {"boundary": [float("nan"), 0.0]}, {"boundary": [0.0, float("inf")]}, {"boundary": [1.0]},
    {"boundary": [1.0, 2.0, 3.0]}, {"boundary": ["a", 1.0]}, {"boundary": (True, 1.0)},
    {"boundary": [[1.0, 2.0]]}, {"boundary": None},
    {"x": float("nan")}, {"x": float("-inf")}, {"x": "1"}, {"floor": True}, {"floor": 1.5}, {"is_leaf": 1},
    {"name": None}, {"blocked": None},
])
def test_the_fast_paths_refuse_what_the_decoders_refuse(fields: dict[str, Any]) -> None:
    from schemas import OnDemandDatabase

    with pytest.raises(DecodeError) as exc:
        decode(_place(**fields), OnDemandDatabase)
    assert "places.rows[0]." in exc.value.message


def test_optional_fields_take_none_and_ints_for_floats() -> None:
    from schemas import OnDemandDatabase

    p = decode(_place(x=None, y=3, floor=2), OnDemandDatabase).places[0]
    assert p.x is None and p.y == 3.0 and type(p.y) is float and p.floor == 2


def test_a_key_chunk_cannot_end_in_a_newline() -> None:
    from schemas.keys import valid_chunk

    assert valid_chunk("kirobot1") and not valid_chunk("kirobot1\n") and not valid_chunk("a" * 257)
