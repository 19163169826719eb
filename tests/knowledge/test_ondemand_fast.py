"""The on-demand builder's fast path gives the rows the previous one gave (bench/
ondemand_previous.py: each value read property by property, objects found by a walk over every
object of the map), for every robot of every named site and of the 10x one, from nothing and
with records another robot's build left, after updates, and on a hand-made index with the odd
forms a hand-written map can hold."""

from __future__ import annotations

import dataclasses
import marshal
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from bench import ondemand_previous as ref
from schemas import ChangeKind, DoorState, MapChange, MapUpdate, ObjectInfo, PlaceInfo
from services.knowledge import recordcache
from services.knowledge import vocab as v
from services.knowledge.core import KnowledgeCore
from services.knowledge.facts import FactIndex
from services.knowledge.ondemand import InfoCache, build_ondemand, links_of, links_of_all
from services.knowledge.ondemand_records import (
    make_record,
    object_info,
    object_infos,
    place_info,
    place_infos,
)
from services.knowledge.sites import resolve_site
from services.knowledge.terms import Lit, Triple, lit


@cache
def _core(site: str) -> KnowledgeCore:
    return KnowledgeCore(resolve_site(site).turtle, site_name=site)


def _same_for_every_robot(core: KnowledgeCore) -> None:
    shared = InfoCache()  # records left by the robots built before: the service's case
    for robot in core.robots():
        want = ref.build_ondemand(core.facts, robot, core.revision, ref.InfoCache(), core.rule_of)
        assert want.places and want.relationships > 0, robot  # the comparison compares something
        got = build_ondemand(core.facts, robot, core.revision, InfoCache(), core.rule_of)
        assert got == want, robot
        assert build_ondemand(core.facts, robot, core.revision, shared, core.rule_of) == want, robot


@pytest.mark.parametrize("site", ["paper", "skku", "minimal", "x10"])
def test_every_robot_gets_the_previous_paths_rows(site: str) -> None:
    _same_for_every_robot(_core(site))


def test_the_rows_stay_the_previous_paths_after_updates() -> None:
    core = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    robots = core.robots()
    for r in robots:
        core.ondemand(r)
    for ch in (MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),
               MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor114", state=DoorState.OPEN),
               MapChange(kind=ChangeKind.OBJECT_ADDED, subject="box7", object_class="Box", place="corridor11",
                         x=1.0, y=1.0),
               MapChange(kind=ChangeKind.CONNECTION_REMOVED, subject="road2", place="road3"),
               MapChange(kind=ChangeKind.OBJECT_REMOVED, subject="automaticdoor121")):
        core.apply(MapUpdate(changes=(ch,)))
        for r in robots:
            want = ref.build_ondemand(core.facts, r, core.revision, ref.InfoCache(), core.rule_of)
            assert core.ondemand(r) == want, (ch.kind, r)
    _same_for_every_robot(core)


def _odd_index() -> FactIndex:
    """Forms the generated sites never hold: IRIs outside the TOSM namespace, two values of a
    functional property, "1" for true, a WKT that does not parse, a literal under rdf:type, an
    object in two places, a place connected to itself, a robot working at a non-leaf."""
    ns, xsd = v.NS, v.XSD
    r, hall, room, odd, door = v.iri("bot"), v.iri("hall"), v.iri("room"), "http://example.org/annex", v.iri("dw")
    chair, box = v.iri("chair"), "urn:x:box"
    asserted: list[Triple] = [
        (r, v.RDF_TYPE, v.ROBOT), (r, v.CAN_WORKING_AT, hall), (r, v.CAN_WORKING_AT, odd),
        (r, v.VELOCITY, lit(0.5)), (r, v.CAN_NOT_GO_THROUGH, room),
        (hall, v.RDF_TYPE, v.PLACE), (hall, v.RDF_TYPE, v.CORRIDOR), (hall, v.IS_LEAF_PLACE, lit(False)),
        (room, v.RDF_TYPE, v.PLACE), (room, v.RDF_TYPE, v.ROOM), (room, v.IS_INSIDE_OF, hall),
        (room, v.IS_LEAF_PLACE, Lit("1", xsd + "boolean")), (room, v.POSITION_X, lit(1.0)),
        (room, v.POSITION_X, lit(3)), (room, v.BOUNDARY, Lit("POLYGON((0 0, 1 0))", ns + "wktLiteral")),
        (room, v.FLOOR_LEVEL, lit(2)), (room, v.IS_CONNECTED_TO, room), (room, v.IS_CONNECTED_TO, door),
        (room, v.RDF_TYPE, Lit("not a class")), (room, v.CAN_BE_OPENED_BY_ROBOT, lit(True)),
        (odd, v.RDF_TYPE, v.PLACE), (odd, v.IS_LEAF_PLACE, lit(True)), (odd, v.IS_LEAF_PLACE, lit(False)),
        (door, v.RDF_TYPE, v.PLACE), (door, v.RDF_TYPE, v.DOORWAY), (door, v.IS_LEAF_PLACE, lit(True)),
        (door, v.IS_INSIDE_OF, odd), (door, v.IS_CONNECTED_TO, v.iri("street")), (door, v.IS_BLOCKED, lit(True)),
        (door, v.ENTRANCE_SIZE, Lit("wide", xsd + "double")),
        (v.iri("street"), v.RDF_TYPE, v.PLACE), (v.iri("street"), v.BOUNDARY,
                                                 Lit("POLYGON((0 0, 4 0, 4 4, 0 0))", ns + "wktLiteral")),
        (chair, v.RDF_TYPE, v.OBJECT), (chair, v.IS_INSIDE_OF, room), (chair, v.IS_INSIDE_OF, door),
        (chair, v.MATERIAL, Lit("glass")), (chair, v.DOOR_STATE, Lit("ajar")),
        (box, v.RDF_TYPE, v.OBJECT), (box, v.IS_INSIDE_OF, odd), (box, v.SENSING, Lit("sonar")),
        (box, v.MATERIAL, Lit("wood")), (v.ROOM, v.RDFS_SUBCLASSOF, v.PLACE), (v.CORRIDOR, v.RDFS_SUBCLASSOF, v.PLACE),
        (v.DOORWAY, v.RDFS_SUBCLASSOF, v.PLACE),
    ]
    inferred: list[Triple] = [
        (r, v.CAN_WORKING_AT, room), (r, v.CAN_WORKING_AT, door), (chair, v.IS_INSIDE_OF, hall),
        (chair, v.IS_INSIDE_OF, odd), (room, v.IS_CONNECTED_TO, v.iri("street")),
    ]
    return FactIndex(asserted, inferred)


def test_odd_forms_give_the_previous_paths_rows() -> None:
    facts = _odd_index()
    want = ref.build_ondemand(facts, "bot", 3, ref.InfoCache())
    assert {p.name for p in want.places} >= {"hall", "room", "http://example.org/annex"} and want.objects
    assert build_ondemand(facts, "bot", 3, InfoCache()) == want
    assert [p.name for p in want.places] == sorted(p.name for p in want.places)


@pytest.mark.parametrize("site", ["odd", "paper", "x10"])
def test_records_made_a_column_at_a_time_equal_those_made_one_by_one(site: str) -> None:
    """`place_infos` / `object_infos` (a database from nothing) give each subject the record
    `place_info` / `object_info` give, field for field and in the same field order."""
    facts = _odd_index() if site == "odd" else _core(site).facts
    for cls, one, many in ((v.PLACE, place_info, place_infos), (v.OBJECT, object_info, object_infos)):
        subjects = sorted(facts.instances(cls)) + ["urn:x:nothing"]  # a subject with no facts too
        got = many(facts, subjects, {})
        want = [one(facts, s, {}) for s in subjects]
        assert len(want) > 2 and got == want
        assert [list(vars(g).items()) for g in got] == [list(vars(w).items()) for w in want]
    assert place_infos(facts, [], {}) == [] and object_infos(facts, [], {}) == []
    places = sorted(facts.instances(v.PLACE)) + ["urn:x:nothing"]  # each place's links, and its edges
    links = links_of_all(facts, places)
    assert any(links) and [sorted(x) for x in links] == [sorted(links_of(facts, p)) for p in places]
    members = [*places, *sorted(facts.instances(v.OBJECT))]
    edges = facts.iri_objects_of(members, v.RDF_TYPE)
    assert any(edges) and edges == [facts.iri_objects(s, v.RDF_TYPE) for s in members]


@pytest.mark.parametrize("cls", [PlaceInfo, ObjectInfo])
def test_records_made_without_init_equal_constructed_ones(cls: type) -> None:
    """The fast maker fills every field the dataclass has (a field added to the contract and not
    filled would fail here), and its records equal and hash as constructed ones."""
    make: Any = make_record(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    assert make.fields == fields
    values = {f.name: (f.default if f.default is not dataclasses.MISSING else ("a",) if "classes" == f.name
                       else "n" if f.name == "name" else True) for f in dataclasses.fields(cls)}
    a, b = make(**values), cls(**values)
    assert a == b and hash(a) == hash(b) and repr(a) == repr(b)


# ------------------------------------------------------------------ the records file (recordcache.py)

def _stopped_store(tmp_path: Path, ask: tuple[str, ...]) -> Path:
    """A store whose service answered `ask` and stopped cleanly (flush writes both files)."""
    first = KnowledgeCore(resolve_site("paper").turtle, site_name="paper", store_path=tmp_path / "s")
    for r in ask:
        first.ondemand(r)
    first.flush()
    del first
    return tmp_path / "s"


def test_a_restart_reads_every_record_of_the_map_and_gives_the_same_rows(tmp_path: Path) -> None:
    store = _stopped_store(tmp_path, ("smartcookie1",))  # the other robots' records are made at the stop
    assert recordcache.FILE in {p.name for p in store.iterdir()}
    again = KnowledgeCore(lambda: "", site_name="paper", store_path=store)
    assert again.started_from_cache
    first = again.ondemand("smartcookie1")
    places, objects = again.facts.instances(v.PLACE), again.facts.instances(v.OBJECT)
    assert again._infos.places.keys() == places and again._infos.objects.keys() == objects  # read, not made
    assert again._infos.links.keys() == places and again._infos.edges.keys() >= places | objects  # these too
    assert first == ref.build_ondemand(again.facts, "smartcookie1", again.revision, ref.InfoCache(), again.rule_of)
    for robot in again.robots():
        want = ref.build_ondemand(again.facts, robot, again.revision, ref.InfoCache(), again.rule_of)
        assert again.ondemand(robot) == want, robot


def test_a_restart_sends_its_first_databases_with_the_rows_packed_before_the_stop(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The records file holds each record's packed row: a restarted service's first databases
    pack none, and their bytes are those an encoder that packs every row gives."""
    from schemas import encode
    from schemas.codec import RowCache

    store = _stopped_store(tmp_path, ())
    again = KnowledgeCore(lambda: "", site_name="paper", store_path=store)
    n = len(again.facts.instances(v.PLACE)) + len(again.facts.instances(v.OBJECT))
    assert len(again.packed_rows) == n  # read at the start, with the records
    calls = [0]
    real = again.packed_rows.rows

    def counting(records: Any, pack_row: Any) -> bytes:
        def pack(r: Any) -> bytes:
            calls[0] += 1
            return pack_row(r)
        return real(records, pack)

    monkeypatch.setattr(again.packed_rows, "rows", counting)
    for robot in again.robots():
        db = again.ondemand(robot)
        assert encode(db, again.packed_rows) == encode(db, RowCache()), robot
    assert calls[0] == 0  # every row sent was packed before the stop


@pytest.mark.parametrize("damage", ["two rows swapped", "a row of another packer", "a row short"])
def test_packed_rows_that_are_not_the_records_are_not_used(tmp_path: Path, damage: str) -> None:
    from schemas import encode
    from schemas.codec import RowCache

    store = _stopped_store(tmp_path, ())
    path = store / recordcache.FILE
    data = path.read_bytes()
    size = int.from_bytes(data[:8], "little")
    head, body = data[:8 + size], marshal.loads(data[8 + size:])
    rows = body["place_rows"]
    if damage == "two rows swapped":
        rows[1], rows[2] = rows[2], rows[1]
    if damage == "a row of another packer":  # the same record, its row not as ours packs it
        rows[0] = rows[0] + b"\xc0"
    if damage == "a row short":
        del rows[-1]
    path.write_bytes(head + marshal.dumps(body))
    again = KnowledgeCore(lambda: "", site_name="paper", store_path=store)
    assert len(again.packed_rows) == len(again.facts.instances(v.OBJECT))  # the objects' rows only
    assert len(again._infos.places) == len(again.facts.instances(v.PLACE))  # the records themselves still read
    db = again.ondemand("smartcookie1")
    assert encode(db, again.packed_rows) == encode(db, RowCache())


def test_the_records_file_is_read_before_the_first_change_and_the_change_drops_what_it_touched(
        tmp_path: Path) -> None:
    """A commit before the first database (a door, a blocked place and a box, as perception sends
    at a restart): the file is read before it, while it still mirrors the store, and the records
    of what the commit touched are made again; every database is the one a build from nothing gives."""
    store = _stopped_store(tmp_path, ("kirobot1",))
    again = KnowledgeCore(lambda: "", site_name="paper", store_path=store)
    places = again.facts.instances(v.PLACE)
    again.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor114",
                                             state=DoorState.CLOSED),
                                   MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor12"),
                                   MapChange(kind=ChangeKind.OBJECT_ADDED, subject="box_restart", object_class="Box",
                                             place="corridor13", x=1.0, y=2.0))))
    kept = again._infos.places.keys()
    assert "corridor12" not in kept and "automaticdoor114" not in again._infos.objects  # dropped: touched
    assert len(kept) >= len(places) - 3  # the rest read from the file, not made
    for robot in again.robots():
        want = ref.build_ondemand(again.facts, robot, again.revision, ref.InfoCache(), again.rule_of)
        assert again.ondemand(robot) == want, robot


@pytest.mark.parametrize("damage", ["empty", "garbage", "another token", "another format", "a short row",
                                    "a row not a tuple", "an unknown door state", "no objects", "not a dict"])
def test_a_damaged_or_foreign_records_file_is_ignored(tmp_path: Path, damage: str) -> None:
    store = _stopped_store(tmp_path, ())
    path = store / recordcache.FILE
    data = path.read_bytes()
    size = int.from_bytes(data[:8], "little")
    head, body = marshal.loads(data[8:8 + size]), data[8 + size:]
    if damage == "another token":
        head["token"] = "0" * 32
    if damage == "another format":
        head["format"] = (1, ("name",), ("name",))
    new_head = marshal.dumps(head)
    rows = marshal.loads(body)
    if damage == "a short row":
        rows["places"][3] = (rows["places"][3][0], rows["places"][3][1][:-1])
    if damage == "a row not a tuple":
        rows["objects"][0] = (rows["objects"][0][0], list(rows["objects"][0][1]))
    if damage == "an unknown door state":
        i = recordcache._OBJECT_FIELDS.index("state")
        k = next(k for k, (_o, r) in enumerate(rows["objects"]) if r[i] is not None)
        o, r = rows["objects"][k]
        rows["objects"][k] = (o, (*r[:i], "half open", *r[i + 1:]))
    if damage == "no objects":
        del rows["objects"]
    body = marshal.dumps(rows if damage != "not a dict" else [1, 2])
    damaged = {"empty": b"", "garbage": b"\x00not marshal"}
    path.write_bytes(damaged[damage] if damage in damaged else len(new_head).to_bytes(8, "little") + new_head + body)
    again = KnowledgeCore(lambda: "", site_name="paper", store_path=store)
    db = again.ondemand("smartcookie1")
    assert db == ref.build_ondemand(again.facts, "smartcookie1", again.revision, ref.InfoCache(), again.rule_of)
    assert len(again._infos.places) == len(db.places) < len(again.facts.instances(v.PLACE))  # made, not read


def test_inside_counts_count_each_edge_that_ends_inside_the_scope() -> None:
    from services.knowledge.ondemand import _inside_counts
    from services.knowledge.ondemand_records import relationships

    members = {"a", "b", "c", "d"}
    edges = {"a": ("b", "c"),  # every edge inside: the subset test gives the count
             "b": ("a", "x", "c", "x"),  # on the rim: two of four end outside
             "c": ("d", "d"),  # the same place under two predicates counts twice
             "d": ()}
    got = _inside_counts(members, edges)
    assert got == {"a": 2, "b": 2, "c": 2, "d": 0}
    assert got == {s: relationships(edges[s], members) for s in members}


def _leaf_with_position(db: Any, exclude: set[str]) -> PlaceInfo:
    return next(p for p in db.places if p.is_leaf and p.x is not None and p.y is not None and p.name not in exclude)


def test_object_changes_keep_the_scopes_and_give_the_rows_of_a_build_from_nothing() -> None:
    """Objects added inside one robot's area and outside another's, moved across areas, renamed and
    removed: the kept scopes check the objects again (not dropped), and every robot's database
    equals one built from nothing, after each change."""
    core = KnowledgeCore(resolve_site("x10").turtle, site_name="x10")
    robots = core.robots()
    dbs = {r: core.ondemand(r) for r in robots}
    small = min(robots, key=lambda r: len(dbs[r].places))
    big = max(robots, key=lambda r: len(dbs[r].places))
    only_big = {p.name for p in dbs[big].places} - {p.name for p in dbs[small].places}
    assert only_big, "the test needs a place in one robot's database and not in another's"
    both = _leaf_with_position(dbs[small], set())
    outside = next(p for p in dbs[big].places if p.name in only_big and p.is_leaf and p.x is not None)
    steps = [
        MapChange(kind=ChangeKind.OBJECT_ADDED, subject="crate1", object_class="Box", place=both.name,
                  x=both.x, y=both.y),
        MapChange(kind=ChangeKind.OBJECT_ADDED, subject="crate2", object_class="Box", place=outside.name,
                  x=outside.x, y=outside.y),
        MapChange(kind=ChangeKind.OBJECT_MOVED, subject="crate1", place=outside.name, x=outside.x, y=outside.y),
        MapChange(kind=ChangeKind.OBJECT_MOVED, subject="crate2", place=both.name, x=both.x, y=both.y),
        MapChange(kind=ChangeKind.OBJECT_REIDENTIFIED, subject="crate2", new_name="crate3"),
        MapChange(kind=ChangeKind.OBJECT_REMOVED, subject="crate1"),
    ]
    for ch in steps:
        core.apply(MapUpdate(changes=(ch,)))
        assert core._infos.scopes, f"{ch.kind}: the kept scopes were dropped"
        for r in robots:
            want = ref.build_ondemand(core.facts, r, core.revision, ref.InfoCache(), core.rule_of)
            got = core.ondemand(r)
            assert got == want, (ch.kind, r)
            assert got.relationships == want.relationships
    names = {r: {o.name for o in core.ondemand(r).objects} for r in robots}
    assert "crate3" in names[small] and "crate3" in names[big] and "crate1" not in names[big]


def test_a_change_to_places_still_drops_the_kept_scopes() -> None:
    core = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    for r in core.robots():
        core.ondemand(r)
    core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject="box9", object_class="Box",
                                            place="corridor11", x=1.0, y=1.0),)))
    assert core._infos.scopes and core._infos.recheck
    core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.CONNECTION_REMOVED, subject="road2", place="road3"),)))
    assert not core._infos.scopes and not core._infos.recheck
    for r in core.robots():
        assert core.ondemand(r) == ref.build_ondemand(core.facts, r, core.revision, ref.InfoCache(), core.rule_of)


def test_objects_only_tells_object_facts_from_place_and_robot_facts() -> None:
    from services.knowledge.ondemand import objects_only

    box, room, bot = v.iri("box"), v.iri("room"), v.iri("bot")
    facts = FactIndex([(box, v.RDF_TYPE, v.OBJECT), (box, v.IS_INSIDE_OF, room), (room, v.RDF_TYPE, v.PLACE),
                       (bot, v.RDF_TYPE, v.ROBOT)], [])
    assert objects_only(facts, [(box, v.IS_INSIDE_OF, room)], ()) == {box}
    assert objects_only(facts, [(room, v.IS_INSIDE_OF, v.iri("hall"))], ()) is None  # a place's containment
    assert objects_only(facts, [(bot, v.RDF_TYPE, v.OBJECT)], ()) is None  # a robot
    assert objects_only(facts, [(box, v.IS_CONNECTED_TO, room)], ()) is None  # not a containment or a type
    gone = v.iri("gone")  # removed: an object before the update, nothing after it
    assert objects_only(facts, [(gone, v.RDF_TYPE, v.OBJECT)], ((gone, v.RDF_TYPE, v.OBJECT),)) == {gone}
    was_place = v.iri("old_room")
    assert objects_only(facts, [(was_place, v.RDF_TYPE, v.OBJECT)],
                        ((was_place, v.RDF_TYPE, v.PLACE), (was_place, v.RDF_TYPE, v.OBJECT))) is None
    assert objects_only(facts, [(v.iri("stranger"), v.IS_INSIDE_OF, room)], ()) is None  # of no class


def test_an_object_moved_into_a_scope_counts_the_edges_that_end_at_it() -> None:
    """A member with an edge to an object (a hand-written map may hold one) counts that edge once
    the object moves into the scope: `pointing` marks it for a fresh count."""
    r, hall, room, lobby = v.iri("bot"), v.iri("hall"), v.iri("room"), v.iri("lobby")
    yard, box = v.iri("yard"), v.iri("box")
    watches = v.NS + "watches"
    facts = FactIndex([
        (r, v.RDF_TYPE, v.ROBOT), (r, v.CAN_WORKING_AT, hall), (r, v.VELOCITY, lit(0.5)),
        (hall, v.RDF_TYPE, v.PLACE), (hall, v.IS_LEAF_PLACE, lit(False)),
        (room, v.RDF_TYPE, v.PLACE), (room, v.IS_INSIDE_OF, hall), (room, v.IS_LEAF_PLACE, lit(True)),
        (lobby, v.RDF_TYPE, v.PLACE), (lobby, v.IS_INSIDE_OF, hall), (lobby, v.IS_LEAF_PLACE, lit(True)),
        (lobby, watches, box),  # neither end of the move: only `pointing` tells its count changes
        (yard, v.RDF_TYPE, v.PLACE), (yard, v.IS_LEAF_PLACE, lit(True)),
        (box, v.RDF_TYPE, v.OBJECT), (box, v.IS_INSIDE_OF, yard),
    ], [(r, v.CAN_WORKING_AT, room), (r, v.CAN_WORKING_AT, lobby)])
    cache = InfoCache()
    before = build_ondemand(facts, "bot", 1, cache)
    assert not before.objects
    moves = ([(box, v.IS_INSIDE_OF, yard)], [(box, v.IS_INSIDE_OF, room)])
    facts.change(remove=moves[0], add_asserted=moves[1], add_inferred=[])
    cache.invalidate({box, yard, room})  # what the core's commit touches: the facts' two ends
    cache.objects_moved({box}, facts.subjects_pointing_to({box}, v.RDF_TYPE))
    after = build_ondemand(facts, "bot", 2, cache)
    assert [o.name for o in after.objects] == ["box"]
    assert after == build_ondemand(facts, "bot", 2, InfoCache())
    assert after.relationships == before.relationships + 2  # lobby -> box, box -> room


@pytest.mark.parametrize("seed", range(20))
def test_names_changed_in_place_equal_a_sort_from_nothing(seed: int) -> None:
    """A scope's ordered names (and the records beside them) after objects came and went: the order
    `_by_name` gives from nothing, in place where every name is in the TOSM namespace; and each
    name's position found by bisection in either order."""
    import random

    from services.knowledge.ondemand import _by_name, _Names

    rng = random.Random(seed)
    pool = [v.iri(f"o{i}") for i in range(40)] + ["urn:x:o7", "http://example.org/o30", "urn:y:zz"]
    start = set(rng.sample(pool[:40] if seed % 2 else pool, 15))
    names = _Names.of(start)
    assert names.plain == all(n.startswith(v.NS) for n in start)
    gone = set(rng.sample(sorted(start), 3))
    new = set(rng.sample([p for p in pool if p not in start], 4))
    now = (start - gone) | new
    records = [f"record of {n}" for n in names.names]
    got, recs = names.changed(now, gone, new, records, lambda n: f"record of {n}")
    assert got.names == _by_name(now) and recs == [f"record of {n}" for n in got.names]
    assert got.plain == all(n.startswith(v.NS) for n in now)
    for i, n in enumerate(got.names):
        assert got.position(n) == i
    for n in set(pool) - now:
        assert got.position(n) is None


def test_a_scope_not_asked_for_many_object_changes_is_dropped_then_built_anew(monkeypatch: pytest.MonkeyPatch) -> None:
    """What a kept scope must check again is bounded: past the limit the robot's scope goes (its
    next database is built from nothing), so perception's stream cannot grow it without end."""
    from services.knowledge import ondemand

    monkeypatch.setattr(ondemand, "RECHECK_LIMIT", 2)
    core = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    robots = core.robots()
    for r in robots:
        core.ondemand(r)
    for i in range(3):
        core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=f"crate{i}", object_class="Box",
                                                place="corridor11", x=1.0 + i, y=1.0),)))
        if i == 0:
            core.ondemand(robots[0])  # asked meanwhile: its checks are done, it keeps its scope
    assert robots[0] in core._infos.scopes and len(core._infos.recheck[robots[0]]) == 2
    assert all(r not in core._infos.scopes and r not in core._infos.recheck for r in robots[1:])
    for r in robots:
        assert core.ondemand(r) == ref.build_ondemand(core.facts, r, core.revision, ref.InfoCache(), core.rule_of)


def test_kept_names_of_the_maps_instances_give_a_sorts_order_even_after_the_map_changed() -> None:
    """`InfoCache.names_of`: the map's places sorted once, less those not asked for; exact when the
    kept names are stale (a place added since and not told) and outside the TOSM namespace."""
    from services.knowledge.ondemand import _Names

    places = [v.iri(f"p{i:03d}") for i in range(40)]
    facts = FactIndex([(p, v.RDF_TYPE, v.PLACE) for p in places])
    cache = InfoCache()
    some = set(places[3:30])
    assert cache.names_of(facts, v.PLACE, some) == _Names.of(some)
    assert len(cache._site_names[v.PLACE].names) == 40  # kept: the next robot filters them
    assert cache.names_of(facts, v.PLACE, {places[5], places[1]}) == _Names.of({places[1], places[5]})
    late = v.iri("p0205")
    facts.add((late, v.RDF_TYPE, v.PLACE), asserted=True)  # not told to the cache
    with_late = set(places[:35]) | {late}
    assert cache.names_of(facts, v.PLACE, with_late) == _Names.of(with_late)
    cache.drop_scopes()
    assert cache.names_of(facts, v.PLACE, with_late).names == sorted(with_late)
    odd = "http://example.org/annex"
    facts.add((odd, v.RDF_TYPE, v.PLACE), asserted=True)
    cache.drop_scopes()
    mixed = set(places) | {odd}
    got = cache.names_of(facts, v.PLACE, mixed)
    assert got == _Names.of(mixed) and not got.plain and got.names[0] == odd  # local-name order: "annex" first


def test_working_names_are_the_working_leaves_in_the_order_of_a_sort() -> None:
    from services.knowledge.ondemand import _local_names, _Names, _working_names

    places = {v.iri(f"p{i:03d}") for i in range(30)}
    leaves = {v.iri(f"p{i:03d}") for i in range(0, 30, 3)}
    names = _Names.of(places)
    assert _working_names(leaves, places, names) == _local_names(leaves) == tuple(f"p{i:03d}" for i in range(0, 30, 3))
    outside = leaves | {v.iri("q1")}  # a leaf that is not a place of the database: sorted as before
    assert _working_names(outside, places, names) == _local_names(outside)


def test_kept_sorted_connections_give_a_sorts_order_whatever_was_kept() -> None:
    cache = InfoCache()
    many = {(f"p{i:03d}", f"p{j:03d}") for i in range(30) for j in range(i + 1, min(30, i + 4))}
    assert cache.sorted_pairs(many) == tuple(sorted(many))  # sorted, and kept: the most so far
    some = {p for p in many if p[0] < "p020"}
    assert cache.sorted_pairs(some) == tuple(sorted(some))  # from the kept ones
    other = some | {("p001", "zz9")}  # one the kept ones miss: sorted anew
    assert cache.sorted_pairs(other) == tuple(sorted(other))
    cache.drop_scopes()
    assert cache.sorted_pairs({("b", "c"), ("a", "d")}) == (("a", "d"), ("b", "c"))
    assert cache.sorted_pairs(set()) == ()


def test_objects_of_any_is_the_union_of_each_subjects_objects() -> None:
    facts = _odd_index()
    subjects = [v.iri("room"), v.iri("dw"), v.iri("nothing"), v.iri("hall")]
    want: set[Any] = set().union(*(facts.objects(s, v.IS_CONNECTED_TO) for s in subjects))
    assert facts.objects_of_any(subjects, v.IS_CONNECTED_TO) == want and len(want) == 3

