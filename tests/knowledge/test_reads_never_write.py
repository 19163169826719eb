"""Reads never change the map: no request on a read key moves the revision or a fact.

The read keys are the knowledge service's `sparql` and `ondemand/<robot>`, the planner's `plan`
(which reads on-demand databases) and every `info`. `assigned_at` on a read is a what-if: the
database the robot would have with its task at that hour, computed and undone in memory.
"""

from __future__ import annotations

import dataclasses
from functools import cache

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from schemas import (
    ChangeKind,
    ErrorCode,
    Keys,
    MapChange,
    MapUpdate,
    OnDemandDatabase,
    OnDemandDelta,
    OnDemandRequest,
    PlanRequest,
    TaskKind,
    TosmError,
    encode,
)
from schemas.ondemand import patch
from services.common.bus import Request, call
from services.knowledge.core import KnowledgeCore
from services.knowledge.handlers import KnowledgeHandlers
from services.knowledge.sites import resolve_site
from services.planner.handlers import PlannerHandlers
from tests.contract.samples import strategy_for

KEYS = Keys("t_reads")
P = "PREFIX tosm: <https://w3id.org/tosmnav/tosm#>\n"


@cache
def _site() -> str:
    return resolve_site("paper").turtle


@cache
def _core() -> KnowledgeCore:
    return KnowledgeCore(_site(), site_name="paper")


def _state(core: KnowledgeCore) -> tuple[int, frozenset[object], frozenset[object]]:
    return core.revision, core.asserted(), core.inferred()


def _fresh() -> KnowledgeCore:
    return KnowledgeCore(_site(), site_name="paper")


def test_a_what_if_database_equals_the_one_after_the_explicit_update_and_writes_nothing() -> None:
    core = _fresh()
    before = _state(core)
    what_if = core.ondemand("nrlab04_1", 3.0)  # doorway121 is open 7-22 h: Rule 2 forbids it at 3 h
    assert _state(core) == before
    assert what_if.assigned_at == 3.0 and what_if.revision == before[0]
    assert "doorway121" in what_if.can_not_go_through
    now = core.ondemand("nrlab04_1")
    assert now.assigned_at == 10.0 and "doorway121" not in now.can_not_go_through
    other = _fresh()
    other.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.TASK_ASSIGNED, subject="nrlab04_1", value=3.0),)))
    assert dataclasses.replace(other.ondemand("nrlab04_1"), revision=what_if.revision) == what_if


def test_a_what_if_at_the_current_time_is_the_current_database() -> None:
    core = _fresh()
    assert core.ondemand("kirobot1", 10.0) is core.ondemand("kirobot1")


def test_a_what_if_out_of_range_is_refused_and_changes_nothing() -> None:
    core = _fresh()
    before = _state(core)
    with pytest.raises(TosmError, match="hours of the day"):
        core.ondemand("kirobot1", 25.0)
    assert _state(core) == before


def test_min_revision_above_the_map_is_refused_as_stale() -> None:
    core = _fresh()
    with pytest.raises(TosmError) as exc:
        core.ondemand("kirobot1", min_revision=1)
    assert exc.value.code is ErrorCode.STALE
    core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor35"),)))
    assert core.ondemand("kirobot1", min_revision=1).revision == 1


def test_deltas_of_what_if_databases_patch_to_the_what_if_database() -> None:
    core = _fresh()
    held = core.ondemand("nrlab04_1", 3.0)
    assert isinstance(core.ondemand_since("nrlab04_1", held.revision, 3.0), OnDemandDatabase)  # first: whole
    core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),)))
    delta = core.ondemand_since("nrlab04_1", held.revision, 3.0)
    assert isinstance(delta, OnDemandDelta) and delta.base_revision == held.revision
    new = patch(held, delta)
    assert new == core.ondemand("nrlab04_1", 3.0) and "doorway121" in new.can_not_go_through
    assert next(p for p in new.places if p.name == "road3").blocked


_ROBOTS = ("kirobot1", "nrlab04_1", "nrlab02_1", "smartcookie1", "r2d2", "")
_PLACES = ("corridor11", "corridor32", "road17", "road3", "room311", "building1", "outdoor1", "nowhere", "stuff1")
_QUERIES = (
    "SELECT ?r WHERE { ?r a tosm:Robot }",
    "ASK { tosm:road3 tosm:isBlocked true }",
    "CONSTRUCT { ?a tosm:isConnectedTo ?b } WHERE { ?a tosm:isConnectedTo ?b } LIMIT 3",
    "DESCRIBE tosm:kirobot1",
    "SELECT (COUNT(*) AS ?n) WHERE { ?s ?p ?o }",
    "INSERT DATA { tosm:x tosm:y tosm:z }",  # an update on the read key: refused
    "SELECT * WHERE {",
)
_hours = st.one_of(st.none(), st.floats(-5, 30, allow_nan=False), st.sampled_from([0.0, 3.0, 10.0, 23.5]))
_plans = st.builds(
    PlanRequest, robot=st.sampled_from(_ROBOTS), task=st.sampled_from(list(TaskKind)),
    goal=st.one_of(st.none(), st.sampled_from(_PLACES)), stuff=st.one_of(st.none(), st.just("stuff1")),
    places=st.lists(st.sampled_from(_PLACES), max_size=3).map(tuple),
    region=st.one_of(st.none(), st.sampled_from(_PLACES)), start=st.one_of(st.none(), st.sampled_from(_PLACES)),
    assigned_at=_hours, min_revision=st.one_of(st.none(), st.integers(-2, 3)),
    blocked=st.lists(st.sampled_from(_PLACES), max_size=2).map(tuple))
_ondemands = st.builds(OnDemandRequest, robot=st.sampled_from(_ROBOTS[:4]), assigned_at=_hours,
                       since=st.one_of(st.none(), st.integers(-1, 2)),
                       min_revision=st.one_of(st.none(), st.integers(-1, 2)))
_requests = st.one_of(
    st.sampled_from(_QUERIES).map(lambda q: Request(key=KEYS.sparql, payload=(P + q).encode())),
    _ondemands.map(lambda r: Request(key=KEYS.ondemand(r.robot), payload=encode(r))),
    st.sampled_from(_ROBOTS[:4]).map(lambda r: Request(key=KEYS.ondemand(r))),
    _plans.map(lambda r: Request(key=KEYS.plan, payload=encode(r))),
    strategy_for(PlanRequest).map(lambda r: Request(key=KEYS.plan, payload=encode(r))),
    strategy_for(OnDemandRequest).map(lambda r: Request(key=KEYS.ondemand("kirobot1"), payload=encode(r))),
    st.binary(max_size=64).map(lambda b: Request(key=KEYS.plan, payload=b)),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_requests, min_size=1, max_size=4))
def test_no_request_on_any_read_key_changes_the_map(requests: list[Request]) -> None:
    core = _core()
    knowledge = KnowledgeHandlers(core, KEYS)
    routes = {**knowledge.routes(), **PlannerHandlers.local(core, KEYS).routes()}
    del routes[KEYS.update], routes[KEYS.sparql_update]  # the write keys
    before = _state(core)
    for req in requests:
        handler = routes[KEYS.ondemand("*")] if req.key.startswith(KEYS.ondemand("")) else routes[req.key]
        call(handler, req)  # answers or refuses; either way nothing is written
        assert _state(core) == before, req


def test_a_plan_says_its_revision_and_refuses_a_min_revision_the_map_has_not_reached() -> None:
    from services.planner.core import PlannerCore

    core = _fresh()
    planner = PlannerCore(ondemand=core.ondemand)
    req = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor11", start="corridor32", min_revision=1)
    early = planner.plan(req)
    assert early.status.value == "error" and "stale" in early.reason and early.revision == 0
    ack, _ = core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor31"),)))
    late = planner.plan(req)
    assert late.status.value == "solved_optimal" and late.revision == ack.revision == 1
    assert not any("corridor31" in b for b in late.behaviors)
