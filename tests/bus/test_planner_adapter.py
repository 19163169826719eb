"""The planner over the bus: error replies for malformed payloads, intent with a new revision per plan."""

from __future__ import annotations

import threading
from functools import cache
from typing import Any

import msgpack

from schemas import (
    BehaviorSequence,
    ErrorCode,
    ErrorReply,
    Keys,
    PlanReply,
    PlanRequest,
    PlanStatus,
    TaskKind,
    decode,
    encode,
)
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.adapter import planner_setup
from tests.conftest import wait_queryable, wait_subscriber


@cache
def _site() -> str:
    return resolve_site("paper").turtle


def test_plan_key_errors_and_intent(server_session: Any, client_session: Any, keys: Keys) -> None:
    core = KnowledgeCore(_site(), site_name="paper")
    handles = knowledge_setup(core, keys)(server_session, "k1") + planner_setup(keys)(server_session, "p1")
    intents: list[BehaviorSequence] = []
    got = threading.Event()

    def on_intent(s: Any) -> None:
        intents.append(decode(s.payload.to_bytes(), BehaviorSequence))
        if len(intents) >= 2:
            got.set()

    sub = client_session.declare_subscriber(keys.intent("kirobot1"), on_intent)
    wait_queryable(client_session, keys.plan)
    wait_subscriber(server_session, keys.intent("kirobot1"))

    bad = [b"", b"\xc1\xc1", msgpack.packb([1, 2]), msgpack.packb({"robot": "kirobot1"}),
           msgpack.packb({"_type": "tosm.PlanRequest", "_v": 2, "robot": "kirobot1", "task": "guidance"}),
           msgpack.packb({"robot": "kirobot1", "task": "guidance", "goal": 7}), b"\x00" * (9 << 20)]
    for payload in bad:
        (r,) = list(client_session.get(keys.plan, payload=payload, timeout=10))
        assert r.err is not None, payload[:20]
        err = decode(r.err.payload.to_bytes(), ErrorReply)
        assert err.code in {ErrorCode.DECODE_ERROR, ErrorCode.BAD_REQUEST, ErrorCode.WRONG_VERSION,
                            ErrorCode.TOO_LARGE}, err
    for _ in range(2):
        req = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, start="corridor32", goal="corridor11")
        (r,) = list(client_session.get(keys.plan, payload=encode(req), timeout=10))
        reply = decode(r.ok.payload.to_bytes(), PlanReply)
        assert reply.status is PlanStatus.SOLVED_OPTIMAL and len(reply.behaviors) == 7
    (r,) = list(client_session.get(keys.plan, payload=encode(PlanRequest(robot="r2d2", task=TaskKind.PATROL,
                                                                         region="outdoor1")), timeout=10))
    unknown = decode(r.ok.payload.to_bytes(), PlanReply)
    assert unknown.status is PlanStatus.REFUSED and "r2d2" in unknown.reason
    assert got.wait(10)
    assert [i.revision for i in intents[:2]] == [1, 2]
    assert intents[0].behaviors == reply.behaviors
    sub.undeclare()
    for h in handles:
        h.undeclare()


def test_after_a_map_change_the_planner_fetches_a_delta_and_holds_the_fresh_database(
        server_session: Any, client_session: Any, keys: Keys) -> None:
    from schemas import (
        MapChange,
        MapChanged,
        MapUpdate,
        OnDemandDatabase,
        OnDemandDelta,
        ReplyTap,
        decode_any,
    )
    from schemas.messages import ChangeKind
    from services.common.client import KnowledgeClient

    core = KnowledgeCore(_site(), site_name="paper")
    handles = knowledge_setup(core, keys)(server_session, "k1")
    wait_queryable(client_session, keys.ondemand("kirobot1"))
    rod = KnowledgeClient(client_session, keys)
    changed = threading.Event()

    def on_event(s: Any) -> None:
        rod.on_event(s)
        if decode(s.payload.to_bytes(), MapChanged).revision >= 1:
            changed.set()

    kinds: list[str] = []
    tapped = threading.Condition()

    def on_tap(s: Any) -> None:
        with tapped:
            kinds.append(decode_any(decode(s.payload.to_bytes(), ReplyTap).payload).TYPE)
            tapped.notify_all()

    tap_key = keys.tap("reply", keys.ondemand("kirobot1"))
    subs = [client_session.declare_subscriber(keys.events, on_event),
            client_session.declare_subscriber(tap_key, on_tap)]
    wait_subscriber(server_session, tap_key)  # the service's tap puts reach us from here on
    wait_subscriber(server_session, keys.events)
    first = rod("kirobot1", None)
    assert isinstance(first, OnDemandDatabase) and first.revision == 0
    assert rod("kirobot1", None) is first  # held: no request
    upd = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor35"),))
    (r,) = list(client_session.get(keys.update, payload=encode(upd), timeout=10))
    assert r.ok is not None and changed.wait(10)
    second = rod("kirobot1", None)
    assert second.revision == 1 and second == core.ondemand("kirobot1")
    assert next(p for p in second.places if p.name == "corridor35").blocked
    with tapped:
        assert tapped.wait_for(lambda: len(kinds) >= 2, timeout=10), kinds
    assert kinds == [OnDemandDatabase.TYPE, OnDemandDelta.TYPE]
    for s in subs:
        s.undeclare()
    for h in handles:
        h.undeclare()
