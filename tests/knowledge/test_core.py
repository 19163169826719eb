"""The knowledge core on the paper's site: SPARQL, typed updates, consistency, retraction."""

from __future__ import annotations

import json
from functools import cache

import pytest

from schemas import ChangeKind, DoorState, ErrorCode, MapChange, MapUpdate, TosmError
from services.knowledge import vocab as v
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site

P = "PREFIX tosm: <https://w3id.org/tosmnav/tosm#>\n"


@cache
def _site() -> str:
    return resolve_site("paper").turtle


@pytest.fixture
def core() -> KnowledgeCore:
    return KnowledgeCore(_site(), site_name="paper")


def _json(core: KnowledgeCore, q: str) -> dict:
    res = core.query(P + q)
    assert res.media_type == "application/sparql-results+json"
    return json.loads(res.body)


def test_select_returns_w3c_results_json(core: KnowledgeCore) -> None:
    out = _json(core, "SELECT ?p ?v WHERE { tosm:kirobot1 tosm:velocity ?v . BIND(tosm:velocity AS ?p) }")
    assert out["head"]["vars"] == ["p", "v"]
    (row,) = out["results"]["bindings"]
    assert row["p"] == {"type": "uri", "value": v.VELOCITY}
    assert row["v"]["type"] == "literal" and row["v"]["datatype"] == v.XSD + "double"
    assert float(row["v"]["value"]) > 0


def test_ask_construct_describe_paths_aggregates(core: KnowledgeCore) -> None:
    assert json.loads(core.query(P + "ASK { tosm:corridor31 tosm:isInsideOf tosm:building1 }").body) == {
        "head": {}, "boolean": True}
    graph = core.query(P + "CONSTRUCT { ?a tosm:near ?b } WHERE { ?a tosm:isConnectedTo ?b } LIMIT 5")
    assert graph.media_type == "application/n-triples" and graph.body.count(b"\n") == 5
    desc = core.query(P + "DESCRIBE tosm:elevator2")
    assert b"elevator2" in desc.body
    # a property path over the asserted graph only reaches the building through the floor
    rows = _json(core, "SELECT ?b WHERE { GRAPH <urn:tosmnav:graph:asserted> { tosm:corridor31 tosm:isInsideOf+ ?b } }")
    assert {r["b"]["value"] for r in rows["results"]["bindings"]} >= {v.iri("floor3"), v.iri("building1")}
    counts = _json(core, "SELECT ?r (COUNT(?p) AS ?n) WHERE { ?r tosm:canWorkingAt ?p } GROUP BY ?r ORDER BY ?r")
    assert len(counts["results"]["bindings"]) == 4


def test_asserted_and_inferred_are_apart(core: KnowledgeCore) -> None:
    q = "SELECT (COUNT(*) AS ?n) WHERE {{ GRAPH <{g}> {{ tosm:kirobot1 tosm:canWorkingAt ?p }} }}"
    asserted = _json(core, q.format(g=v.G_ASSERTED))["results"]["bindings"][0]["n"]["value"]
    inferred = _json(core, q.format(g=v.G_INFERRED))["results"]["bindings"][0]["n"]["value"]
    assert int(asserted) == 1 and int(inferred) > 90


@pytest.mark.parametrize("bad", ["SELEKT * WHERE {}", "INSERT DATA { <a:b> <a:c> <a:d> }", "SELECT ?x WHERE { ?x"])
def test_invalid_sparql_is_a_typed_error(core: KnowledgeCore, bad: str) -> None:
    with pytest.raises(TosmError) as info:
        core.query(bad)
    assert info.value.code is ErrorCode.INVALID_SPARQL
    if "INSERT" in bad:
        assert "sparql-update" in info.value.message


def _door(state: DoorState) -> MapUpdate:
    return MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor121", state=state),))


def test_door_closed_then_reopened_leaves_inferences_as_before(core: KnowledgeCore) -> None:
    door = v.iri("automaticdoor121")
    (initial,) = [t[2].lexical for t in core.asserted() if t[0] == door and t[1] == v.DOOR_STATE]  # type: ignore[union-attr]
    other = "open" if initial != "open" else "closed"
    before_inf, before_asr = core.inferred(), core.asserted()
    for state in (other, initial, other, initial):
        core.apply(_door(DoorState(state)))
        now = {t[2].lexical for t in core.inferred() | core.asserted()  # type: ignore[union-attr]
               if t[0] == door and t[1] in (v.DOOR_STATE, v.IMPLICIT_MODEL)
               and t[2].lexical in ("open", "closed", "ajar", "unknown")}  # type: ignore[union-attr]
        assert now == {state}, "the old state's inferences (its super-property values) must go"
    assert core.inferred() == before_inf
    assert core.asserted() == before_asr
    assert core.revision == 4


def test_assigned_time_closes_the_lobby_door_and_reopens_it(core: KnowledgeCore) -> None:
    day = core.ondemand("nrlab04_1")
    night = core.ondemand("nrlab04_1", assigned_at=23.0)
    assert "doorway121" not in day.can_not_go_through
    assert "doorway121" in night.can_not_go_through
    back = core.ondemand("nrlab04_1", assigned_at=day.assigned_at)
    assert back.can_not_go_through == day.can_not_go_through


def test_unknown_individual_and_bad_values_change_nothing(core: KnowledgeCore) -> None:
    inf, asr, rev = core.inferred(), core.asserted(), core.revision
    bad = [
        MapChange(kind=ChangeKind.DOOR_STATE, subject="nodoor99", state=DoorState.OPEN),
        MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor121", state="melted"),  # type: ignore[arg-type]
        MapChange(kind=ChangeKind.ROBOT_LOCATED, subject="kirobot1", place="atlantis"),
        MapChange(kind=ChangeKind.TASK_ASSIGNED, subject="kirobot1", value=31.0),
        MapChange(kind=ChangeKind.OBJECT_ADDED, subject="chair_new", object_class="Spaceship", x=1.0, y=1.0),
        MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="building1"),
    ]
    for ch in bad:
        # a good change first in the same batch must not be applied either (atomic batches)
        batch = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"), ch))
        with pytest.raises(TosmError) as info:
            core.apply(batch)
        assert info.value.code in {ErrorCode.UNKNOWN_INDIVIDUAL, ErrorCode.BAD_REQUEST}, ch
    assert (core.inferred(), core.asserted(), core.revision) == (inf, asr, rev)


def test_contradiction_is_refused_and_changes_nothing(core: KnowledgeCore) -> None:
    inf, asr, rev = core.inferred(), core.asserted(), core.revision
    with pytest.raises(TosmError) as info:
        core.sparql_update(P + "INSERT DATA { tosm:nrlab04_1 tosm:canGoThrough tosm:doorway115 }")
    assert info.value.code is ErrorCode.INCONSISTENT
    assert (core.inferred(), core.asserted(), core.revision) == (inf, asr, rev)


def test_blocking_and_connections_reach_the_ondemand_database(core: KnowledgeCore) -> None:
    db0 = core.ondemand("smartcookie1")
    assert not any(p.blocked for p in db0.places)
    core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),)))
    db1 = core.ondemand("smartcookie1")
    assert [p.name for p in db1.places if p.blocked] == ["road3"] and db1.revision == db0.revision + 1
    core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_CLEARED, subject="road3"),)))
    assert not any(p.blocked for p in core.ondemand("smartcookie1").places)


def test_objects_are_added_inside_their_place_and_moved(core: KnowledgeCore) -> None:
    db = core.ondemand("kirobot1")
    room = next(p for p in db.places if p.name == "room311")
    xs = [c[0] for c in room.boundary]
    ys = [c[1] for c in room.boundary]
    x, y = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
    core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject="chair_new", object_class="Chair",
                                            x=x, y=y, z=room.z),)))
    obj = next(o for o in core.ondemand("kirobot1").objects if o.name == "chair_new")
    assert obj.inside == "room311"
    ask = P + "ASK { tosm:chair_new tosm:isInsideOf tosm:building1 }"
    assert json.loads(core.query(ask).body)["boolean"] is True  # transitivity reached the new object
    with pytest.raises(TosmError):
        core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject="chair_new",
                                                object_class="Chair", x=x, y=y, z=room.z),)))


def test_cached_ondemand_equals_a_fresh_build_after_updates(core: KnowledgeCore) -> None:
    from services.knowledge.ondemand import build_ondemand

    robots = core.robots()
    for r in robots:
        core.ondemand(r)  # fill the caches
    updates = [
        MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),
        MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor114", state=DoorState.OPEN),
        MapChange(kind=ChangeKind.ROBOT_LOCATED, subject="kirobot1", place="corridor35"),
        MapChange(kind=ChangeKind.TASK_ASSIGNED, subject="nrlab04_1", value=23.5),
        MapChange(kind=ChangeKind.CONNECTION_REMOVED, subject="road2", place="road3"),
        MapChange(kind=ChangeKind.OBJECT_REMOVED, subject="automaticdoor121"),
        MapChange(kind=ChangeKind.OBJECT_ADDED, subject="box7", object_class="Box", place="corridor11", x=1.0, y=1.0),
        MapChange(kind=ChangeKind.OBJECT_MOVED, subject="box7", place="road1", x=0.0, y=0.0),
        MapChange(kind=ChangeKind.PLACE_CLEARED, subject="road3"),
        MapChange(kind=ChangeKind.ROBOT_LOCATED, subject="kirobot1", place="corridor11"),
    ]
    for ch in updates:
        core.apply(MapUpdate(changes=(ch,)))
        for r in robots:
            assert core.ondemand(r) == build_ondemand(core.facts, r, core.revision, why=core.rule_of), (ch.kind, r)


def test_an_object_moved_within_its_place_stays_in_it(core: KnowledgeCore) -> None:
    obj = next(o for o in core.ondemand("kirobot1").objects if o.inside == "corridor11")
    core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_MOVED, subject=obj.name, place="corridor11",
                                            x=(obj.x or 0.0) + 0.1, y=obj.y, z=obj.z),)))
    moved = next(o for o in core.ondemand("kirobot1").objects if o.name == obj.name)
    assert moved.inside == "corridor11" and abs((moved.x or 0) - ((obj.x or 0) + 0.1)) < 1e-9


def test_a_delta_since_the_held_revision_patches_to_the_fresh_database(core: KnowledgeCore) -> None:
    """What the planner holds plus the delta the service sends is the database a fresh build gives,
    change after change, for every robot; the delta carries only what changed."""
    from schemas import OnDemandDatabase, OnDemandDelta, decode, encode
    from schemas.ondemand import patch
    from services.knowledge.ondemand import build_ondemand

    robots = core.robots()
    held = {r: core.ondemand(r) for r in robots}
    updates = [
        MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),
        MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor114", state=DoorState.OPEN),
        MapChange(kind=ChangeKind.ROBOT_LOCATED, subject="kirobot1", place="corridor35"),
        MapChange(kind=ChangeKind.OBJECT_ADDED, subject="box9", object_class="Box", place="corridor11", x=1.0, y=1.0),
        MapChange(kind=ChangeKind.CONNECTION_REMOVED, subject="road2", place="road3"),
        MapChange(kind=ChangeKind.OBJECT_REMOVED, subject="automaticdoor121"),
        MapChange(kind=ChangeKind.TASK_ASSIGNED, subject="nrlab04_1", value=23.5),
        MapChange(kind=ChangeKind.PLACE_CLEARED, subject="road3"),
    ]
    sizes = []
    for ch in updates:
        core.apply(MapUpdate(changes=(ch,)))
        for r in robots:
            reply = core.ondemand_since(r, held[r].revision)
            assert isinstance(reply, OnDemandDelta), (ch.kind, r)
            wire = decode(encode(reply), OnDemandDelta)
            new = patch(held[r], wire)
            assert new == build_ondemand(core.facts, r, core.revision, why=core.rule_of), (ch.kind, r)
            sizes.append(len(reply.places) + len(reply.objects))
            held[r] = new
    assert max(sizes) <= 4  # one change moves a few records, not the map
    # a revision the service no longer has (or never had): the whole database
    full = core.ondemand_since("kirobot1", 1)
    assert isinstance(full, OnDemandDatabase) and full == core.ondemand("kirobot1")


def test_a_delta_refuses_a_base_it_was_not_made_from(core: KnowledgeCore) -> None:
    from schemas.ondemand import diff, patch

    a = core.ondemand("kirobot1")
    core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor35"),)))
    d = diff(a, core.ondemand("kirobot1"))
    with pytest.raises(TosmError) as exc:
        patch(core.ondemand("nrlab04_1"), d)
    assert exc.value.code is ErrorCode.BAD_REQUEST
    stale = core.ondemand("kirobot1")
    with pytest.raises(TosmError):
        patch(stale, d)  # already at the delta's revision: base revision differs


def test_kept_databases_stay_fresh_across_what_if_builds(core: KnowledgeCore) -> None:
    """A database for a hypothetical task time is built on a changed map and undone: the kept
    databases re-read what it touched, so the next real answer is a fresh build's."""
    from services.knowledge.ondemand import build_ondemand

    robots = core.robots()
    for ch in (MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor114", state=DoorState.CLOSED),
               MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),
               MapChange(kind=ChangeKind.TASK_ASSIGNED, subject="nrlab04_1", value=9.0)):
        for r in robots:
            core.ondemand(r)
            what_if = core.ondemand(r, assigned_at=23.5)
            assert what_if.assigned_at == 23.5
        core.apply(MapUpdate(changes=(ch,)))
        for r in robots:
            assert core.ondemand(r) == build_ondemand(core.facts, r, core.revision, why=core.rule_of), (ch.kind, r)
