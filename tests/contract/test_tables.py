"""The table form of the on-demand database's records (schemas/tables.py): round trips, the same
bytes as the plain form, rows packed once per record, and bad tables refused with the place."""

from __future__ import annotations

import dataclasses
import gc
from typing import Any

import pytest

from schemas import (
    DecodeError,
    DoorState,
    ObjectInfo,
    OnDemandDatabase,
    OnDemandDelta,
    PlaceInfo,
    SensorKind,
    decode,
    decode_any,
    encode,
)
from schemas.codec import RowCache, pack, to_wire, unpack


def _places(n: int) -> tuple[PlaceInfo, ...]:
    out = []
    for i in range(n):
        out.append(PlaceInfo(
            name=f"p{i:05d}", classes=("Room",) if i % 3 else ("Corridor", "Doorway"), is_leaf=i % 2 == 0,
            inside=(f"floor{i % 4}",) if i % 5 else (), x=i * 0.5, y=-1.25 * i, z=None if i % 7 == 0 else 0.0,
            floor=i % 4 if i % 6 else None, boundary=() if i % 4 == 0 else tuple((float(i), float(k)) for k in range(i % 5)),
            entrance_size=1.5 if i % 9 == 0 else None, available_start=8.0 if i % 11 == 0 else None,
            available_end=18.0 if i % 11 == 0 else None, can_be_opened_by_robot=(i % 13 == 0) if i % 2 else None,
            blocked=i % 17 == 0, single_robot=i % 19 == 0))
    return tuple(out)


def _objects(n: int) -> tuple[ObjectInfo, ...]:
    return tuple(ObjectInfo(name=f"o{i:05d}", classes=("Door",) if i % 2 else ("Chair",), inside=f"p{i:05d}" if i % 3 else None,
                            x=float(i), y=2.0, z=None, material="glass" if i % 4 == 0 else None,
                            sensing=SensorKind.ULTRASONIC if i % 4 == 0 else None,
                            state=(DoorState.OPEN, DoorState.CLOSED, None)[i % 3]) for i in range(n))


def _db(n: int = 300) -> OnDemandDatabase:
    return OnDemandDatabase(robot="r1", robot_classes=("DifferentialRobot",), revision=4, velocity=0.5,
                            can_working_at=("p00000",), places=_places(n), objects=_objects(n),
                            connections=(("p00000", "p00001"),), relationships=7)


def test_a_database_of_many_records_round_trips_as_tables() -> None:
    db = _db()
    wire = encode(db)
    raw = unpack(wire)
    assert raw["_v"] == 2 and raw["places"]["fields"] == [f.name for f in dataclasses.fields(PlaceInfo)]
    assert len(raw["places"]["rows"]) == 300 and raw["places"]["rows"][1][8] == [1.0, 0.0]  # a boundary, flat
    back = decode(wire, OnDemandDatabase)
    assert back == db and decode_any(wire) == db
    assert all(type(p) is PlaceInfo for p in back.places) and all(type(o) is ObjectInfo for o in back.objects)
    assert back.objects[0].state is DoorState.OPEN and back.objects[0].sensing is SensorKind.ULTRASONIC
    assert all(type(c) is float for p in back.places for pt in p.boundary for c in pt)
    assert back.places[3].classes is back.places[6].classes  # equal tuples shared


def test_the_bytes_are_those_of_the_plain_form_and_the_row_cache_changes_nothing() -> None:
    db = _db()
    cache = RowCache()
    first = encode(db, cache)
    assert first == pack(to_wire(db)) == encode(db)
    assert len(cache) == 600
    again = encode(dataclasses.replace(db, revision=5), cache)  # the same records: every row from the cache
    assert again == pack(to_wire(dataclasses.replace(db, revision=5))) and len(cache) == 600
    changed = dataclasses.replace(db.places[0], blocked=True)
    other = dataclasses.replace(db, places=(changed, *db.places[1:]))
    assert decode(encode(other, cache), OnDemandDatabase).places[0].blocked is True
    assert len(cache) == 601


def test_a_full_row_cache_keeps_the_rows_of_the_table_it_packs_and_no_more() -> None:
    cache = RowCache(max_rows=500)
    db = _db()
    assert encode(db, cache) == pack(to_wire(db))  # 600 rows: more than it keeps, each table's kept
    assert len(cache) == 300
    fresh = _db()  # equal records, other objects: rows packed again
    assert encode(fresh, cache) == pack(to_wire(db))
    assert len(cache) == 300
    assert encode(fresh, cache) == pack(to_wire(db))


def test_a_delta_sends_its_records_as_tables() -> None:
    db = _db(20)
    delta = OnDemandDelta(robot="r1", base_revision=3, revision=4, head=dataclasses.replace(db, places=(), objects=()),
                          places=db.places[:5], objects=db.objects[:2], removed_places=("gone",))
    wire = encode(delta, RowCache())
    assert wire == pack(to_wire(delta))
    assert decode(wire, OnDemandDelta) == delta
    assert unpack(wire)["head"]["places"] == {"fields": [f.name for f in dataclasses.fields(PlaceInfo)], "rows": []}


def test_a_large_payload_decodes_with_the_collector_back_as_it_was() -> None:
    db = _db(9000)
    wire = encode(db)
    assert len(wire) > 1 << 20  # paused above 1 MiB
    assert gc.isenabled()
    assert decode(wire, OnDemandDatabase) == db
    assert gc.isenabled()
    gc.disable()
    try:
        decode(wire, OnDemandDatabase)
        assert not gc.isenabled()  # off before: left off
    finally:
        gc.enable()


def _with_places(table: Any) -> bytes:
    raw = to_wire(_db(3))
    raw["places"] = table
    return pack(raw)


def _table(**row: Any) -> dict[str, Any]:
    names = [f.name for f in dataclasses.fields(PlaceInfo)]
    base = to_wire(_db(3))["places"]["rows"][1]
    plain = dict(zip(names, base, strict=True))
    plain.update(row)
    return {"fields": names, "rows": [base, [plain[n] for n in names]]}


@pytest.mark.parametrize(("table", "said"), [
    ([{"name": "p", "classes": [], "is_leaf": True}], "expected a table"),  # the version 1 form
    ({"fields": [f.name for f in dataclasses.fields(PlaceInfo)]}, "exactly the keys fields and rows"),
    ({"fields": ["name", "classes", "is_leaf"], "rows": [["p", [], True]]}, "places.fields: expected the PlaceInfo fields"),
    ({"fields": [f.name for f in dataclasses.fields(PlaceInfo)][::-1], "rows": []}, "places.fields"),
    ({"fields": [f.name for f in dataclasses.fields(PlaceInfo)], "rows": {"a": 1}}, "places.rows: expected a list"),
    ({"fields": [f.name for f in dataclasses.fields(PlaceInfo)], "rows": [["p", ["Room"], True]]},
     "places.rows[0]: expected a list of 15 values, got 3 values"),
    ({"fields": [f.name for f in dataclasses.fields(PlaceInfo)], "rows": [7]}, "places.rows[0]: expected a list of 15"),
    (_table(name=3), "places.rows[1].name: expected a string"),
    (_table(classes="Room"), "places.rows[1].classes: expected a list"),
    (_table(classes=["Room", 1]), "places.rows[1].classes[1]: expected a string"),
    (_table(x=float("nan")), "places.rows[1].x: expected a finite number"),
    (_table(floor=1.5), "places.rows[1].floor: expected an integer"),
    (_table(boundary=[1.0, 2.0, 3.0]), "places.rows[1].boundary: expected pairs of numbers (an even count), got 3"),
    (_table(boundary=[[1.0, 2.0], [3.0, 4.0]]), "places.rows[1].boundary[0]: expected a number"),
    (_table(is_leaf=None), "places.rows[1].is_leaf: expected true or false"),
])
def test_a_bad_table_is_refused_with_the_place_of_its_defect(table: Any, said: str) -> None:
    with pytest.raises(DecodeError) as exc:
        decode(_with_places(table), OnDemandDatabase)
    assert said in exc.value.message, exc.value.message


def test_a_bad_enum_in_a_table_is_refused() -> None:
    raw = to_wire(_db(3))
    raw["objects"]["rows"][2][-1] = "half-open"
    with pytest.raises(DecodeError) as exc:
        decode(pack(raw), OnDemandDatabase)
    assert "objects.rows[2].state: 'half-open' is not one of" in exc.value.message


def test_ints_in_a_float_column_are_taken_as_floats() -> None:
    back = decode(_with_places(_table(x=3, boundary=[1, 2, 3, 4])), OnDemandDatabase)
    assert back.places[1].x == 3.0 and type(back.places[1].x) is float
    assert back.places[1].boundary == ((1.0, 2.0), (3.0, 4.0))


def test_finite_values_whose_sum_overflows_are_taken() -> None:
    back = decode(_with_places(_table(boundary=[1e308, 1e308, 1e308, -1e308])), OnDemandDatabase)
    assert back.places[1].boundary == ((1e308, 1e308), (1e308, -1e308))
    raw = to_wire(_db(3))
    for row in raw["places"]["rows"]:
        row[4] = 1e308  # x
    assert [p.x for p in decode(pack(raw), OnDemandDatabase).places] == [1e308] * 3


def test_the_record_maker_takes_field_names_only() -> None:
    from schemas.tables import _dict_maker

    make = _dict_maker(["name", "x", "_0"])  # a field named like a positional argument is not shadowed
    assert make("a", 1.0, None) == {"name": "a", "x": 1.0, "_0": None}
    with pytest.raises(ValueError, match="not field names"):
        _dict_maker(["name", "x): pass\nimport os\ndef f(y"])


def _big(n: int = 2000, first: int = 0) -> OnDemandDatabase:
    """A database whose payload the codec scans for its rows' bytes (over 128 KiB)."""
    db = _db(first + n)
    return dataclasses.replace(db, places=db.places[first:], objects=db.objects[first:])


def test_rows_decoded_before_are_shared_by_the_next_database_and_the_rest_made() -> None:
    one, two = _big(2000), _big(2000, first=1000)  # the second's first 1,000 records are the first's last
    w1, w2 = encode(one), encode(two)
    assert len(w1) > 1 << 17
    a, b = decode(w1, OnDemandDatabase), decode(w2, OnDemandDatabase)
    assert a == one and b == two and b == from_plain(w2)
    assert all(x is y for x, y in zip(a.places[1000:], b.places[:1000], strict=True))  # one record, not two
    assert all(x is y for x, y in zip(a.objects[1000:], b.objects[:1000], strict=True))
    assert b.places[1000] == two.places[1000] and not any(b.places[1000] is p for p in a.places)
    again = decode(w2, OnDemandDatabase)
    assert again == two and all(x is y for x, y in zip(again.places, b.places, strict=True))


def from_plain(wire: bytes) -> OnDemandDatabase:
    from schemas.codec import from_wire

    return from_wire(OnDemandDatabase, unpack(wire))


def test_a_bad_row_among_rows_seen_before_is_named_by_its_place_among_all() -> None:
    db = _big(2000)
    decode(encode(db), OnDemandDatabase)  # every row seen: the bad one is the only one made below
    raw = to_wire(db)
    raw["places"]["rows"][1500][0] = 3
    with pytest.raises(DecodeError) as exc:
        decode(pack(raw), OnDemandDatabase)
    assert "places.rows[1500].name: expected a string" in exc.value.message, exc.value.message
    raw = to_wire(db)
    raw["objects"]["rows"][1999] = raw["objects"]["rows"][1999][:-1]
    with pytest.raises(DecodeError) as exc:
        decode(pack(raw), OnDemandDatabase)
    assert "objects.rows[1999]: expected a list of 9 values, got 8 values" in exc.value.message, exc.value.message


@pytest.mark.parametrize(("cut", "said"), [
    (lambda w: w + b"\x00", "not a msgpack value"),  # bytes after the map
    (lambda w: w[:-3], "not a msgpack value"),  # cut short
    (lambda w: b"\x93" + w, "not a msgpack value"),  # an array head before the map
])
def test_a_malformed_large_payload_is_refused_as_the_plain_decode_refuses_it(cut: Any, said: str) -> None:
    wire = cut(encode(_big(2000)))
    with pytest.raises(DecodeError) as plain:
        from_plain(wire)
    with pytest.raises(DecodeError) as exc:
        decode(wire, OnDemandDatabase)
    assert said in exc.value.message and exc.value.message == plain.value.message


def test_a_full_row_memo_keeps_the_rows_of_the_table_it_decodes_and_no_more() -> None:
    from schemas.codec import _stream
    from schemas.tables import RowMemo

    memo = RowMemo(_stream, max_rows=3)
    rows = [pack(r) for r in to_wire(_db(5))["places"]["rows"]]
    made: list[int] = []

    def make(plain: list[Any], path: str) -> tuple[Any, ...]:
        made.append(len(plain))
        return tuple(tuple(map(str, r)) for r in plain)

    first = memo.records(rows[:2], make, "t")
    assert len(memo) == 2 and made == [2]
    second = memo.records(rows[1:], make, "t")  # 4 rows, 1 seen: over the bound, only these 4 kept
    assert made == [2, 3] and len(memo) == 4 and second[0] is first[1]
    assert memo.records(rows[1:], make, "t") == second and made == [2, 3]


def test_a_large_tagged_payload_of_any_type_shares_the_rows_seen_before() -> None:
    db = _big(2000)
    wire = encode(db)
    first = decode_any(wire)
    again = decode_any(wire)
    assert first == again == db and isinstance(again, OnDemandDatabase)
    assert all(x is y for x, y in zip(first.places, again.places, strict=True))  # the asker's (decode_any) path too
    raw = to_wire(db)
    raw["_type"] = "tosm.NoSuchThing"
    with pytest.raises(DecodeError, match="unknown message type"):
        decode_any(pack(raw))


def test_threads_decoding_databases_that_share_rows_each_get_their_own_records() -> None:
    """A planner's worker threads decode robots' databases at once: each gets the records of its
    own payload, shared where the rows are the same bytes, whatever the memo holds meanwhile."""
    from concurrent.futures import ThreadPoolExecutor

    dbs = [_big(1500, first=k * 500) for k in range(4)]  # each shares 1,000 rows with the next
    wires = [encode(db) for db in dbs]
    with ThreadPoolExecutor(max_workers=4) as pool:
        for _round in range(5):
            got = list(pool.map(lambda w: decode(w, OnDemandDatabase), wires * 3))
            assert got == dbs * 3


def test_a_row_that_only_unpacking_refuses_is_refused_as_the_plain_decode_refuses_it() -> None:
    """The scan skips over rows without checking them: a map with an integer key inside a row (a
    key `unpack` refuses) is found when the row is unpacked, and refused with the plain error."""
    raw = to_wire(_big(2000))
    raw["places"]["rows"][7][1] = {1: "Room"}  # classes: a map with an integer key
    wire = pack(raw)
    with pytest.raises(DecodeError) as plain:
        from_plain(wire)
    with pytest.raises(DecodeError) as exc:
        decode(wire, OnDemandDatabase)
    assert exc.value.message == plain.value.message and "not a msgpack value" in exc.value.message
