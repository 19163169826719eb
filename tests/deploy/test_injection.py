"""Request fields never reach a query as raw text: names that carry SPARQL are refused with an
error and change nothing (the real knowledge and planner handlers, no bus)."""

from __future__ import annotations

import pytest

from schemas import (
    ChangeKind,
    ErrorCode,
    ErrorReply,
    Keys,
    MapChange,
    MapUpdate,
    PlanReply,
    PlanRequest,
    TaskKind,
    decode,
    encode,
)
from schemas.messages import DoorState, PlanStatus
from services.common.bus import Request, call
from services.knowledge.core import KnowledgeCore
from services.knowledge.handlers import KnowledgeHandlers
from services.knowledge.sites import resolve_site
from services.planner.handlers import PlannerHandlers

Site = tuple[KnowledgeCore, KnowledgeHandlers, PlannerHandlers]

EVIL = "corridor11> } ; DROP ALL ; #"
KEYS = Keys("tosm")


@pytest.fixture(scope="module")
def site() -> Site:
    core = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    return core, KnowledgeHandlers(core, KEYS), PlannerHandlers.local(core, KEYS)


def _state(core: KnowledgeCore) -> tuple[int, frozenset, frozenset]:
    return core.revision, core.asserted(), core.inferred()


UPDATES = [
    MapChange(kind=ChangeKind.DOOR_STATE, subject=EVIL, state=DoorState.OPEN),
    MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor102", state=EVIL),  # type: ignore[arg-type]
    MapChange(kind=ChangeKind.PLACE_BLOCKED, subject=EVIL),
    MapChange(kind=ChangeKind.ROBOT_LOCATED, subject="nrlab04_1", place=EVIL),
    MapChange(kind=ChangeKind.OBJECT_ADDED, subject=EVIL, object_class="Box", place="corridor11", x=0.0, y=0.0),
    MapChange(kind=ChangeKind.OBJECT_ADDED, subject="box77", object_class=EVIL, place="corridor11", x=0.0, y=0.0),
    MapChange(kind=ChangeKind.OBJECT_ADDED, subject="box77", object_class="Box", place=EVIL, x=0.0, y=0.0),
    MapChange(kind=ChangeKind.OBJECT_REIDENTIFIED, subject="hingeddoor102", new_name=EVIL),
    MapChange(kind=ChangeKind.CONNECTION_ADDED, subject="corridor11", place=EVIL),
]


@pytest.mark.parametrize("change", UPDATES, ids=lambda c: f"{c.kind.value}")
def test_map_update_with_sparql_in_a_name_is_refused(site: Site, change: MapChange) -> None:
    core, kh, _ = site
    before = _state(core)
    # a valid change in the same batch must not be applied either: all or nothing
    upd = MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor103", state=DoorState.AJAR), change))
    reply = call(kh.update, Request(key=KEYS.update, payload=encode(upd)))
    assert not reply.ok
    err = decode(reply.payload, ErrorReply)
    assert err.code in (ErrorCode.BAD_REQUEST, ErrorCode.UNKNOWN_INDIVIDUAL)
    assert _state(core) == before


PLANS = [
    PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal=EVIL),
    PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal="corridor21", start=EVIL),
    PlanRequest(robot="nrlab04_1", task=TaskKind.DELIVERY, stuff="cup1", pickup=EVIL, goal="corridor21"),
    PlanRequest(robot="nrlab04_1", task=TaskKind.SURVEILLANCE, places=("corridor21", EVIL)),
    PlanRequest(robot="nrlab04_1", task=TaskKind.PATROL, region=EVIL),
    PlanRequest(robot=EVIL, task=TaskKind.GUIDANCE, goal="corridor21"),
    PlanRequest(robot=EVIL, task=TaskKind.GUIDANCE, goal="corridor21", assigned_at=9.0),
    # a name longer than a Zenoh batch would break the planner's session if it reached a key expression
    PlanRequest(robot="a" * 2_000_000, task=TaskKind.GUIDANCE, goal="corridor21"),
]


@pytest.mark.parametrize("req", PLANS, ids=lambda r: f"{r.task.value}-{r.robot[:8]}")
def test_plan_request_with_sparql_in_a_name_is_refused(site: Site, req: PlanRequest) -> None:
    core, _, ph = site
    before = _state(core)
    reply = call(ph.plan, Request(key=KEYS.plan, payload=encode(req)))
    if reply.ok:
        plan = decode(reply.payload, PlanReply)
        assert plan.status in (PlanStatus.REFUSED, PlanStatus.ERROR) and plan.reason, plan
        assert not plan.behaviors
    else:
        assert decode(reply.payload, ErrorReply).message
    assert _state(core) == before


def test_stuff_is_a_label_not_a_query_term(site: Site) -> None:
    """Stuff the robot carries need not be in the map: its name is only echoed in the plan."""
    core, _, ph = site
    before = _state(core)
    req = PlanRequest(robot="nrlab04_1", task=TaskKind.DELIVERY, stuff=EVIL, goal="corridor21")
    plan = decode(call(ph.plan, Request(key=KEYS.plan, payload=encode(req))).payload, PlanReply)
    assert plan.behaviors and plan.pddl_valid
    assert _state(core) == before


def test_sparql_update_text_on_the_read_key_is_refused(site: Site) -> None:
    core, kh, _ = site
    before = _state(core)
    for text in ("DROP ALL", "CLEAR DEFAULT", "DELETE WHERE { ?s ?p ?o }", f"SELECT * WHERE {{ <{EVIL}> ?p ?o }}",
                 "INSERT DATA { <urn:a> <urn:b> <urn:c> }"):
        reply = call(kh.sparql, Request(key=KEYS.sparql, payload=text.encode()))
        assert not reply.ok, text
        assert decode(reply.payload, ErrorReply).code is ErrorCode.INVALID_SPARQL
    assert _state(core) == before
    ok = call(kh.sparql, Request(key=KEYS.sparql, payload=b"ASK { ?s ?p ?o }"))
    assert ok.ok
