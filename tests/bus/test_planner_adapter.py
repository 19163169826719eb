"""The planner over the bus: error replies for malformed payloads, intent with a new revision per plan."""

from __future__ import annotations

import threading
import time
from functools import cache
from typing import Any

import msgpack
import pytest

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


def test_the_planner_reads_its_writes_each_call_asks_for_the_change_since_what_it_holds(
        server_session: Any, client_session: Any, keys: Keys) -> None:
    """No MapChanged event is awaited: right after an update's ack the next call is at its revision
    (the knowledge service is asked every time: its revision, which says a held database is current,
    then the change since the revision held when it is not)."""
    from schemas import (
        ErrorCode,
        MapChange,
        MapUpdate,
        OnDemandDatabase,
        OnDemandDelta,
        ReplyTap,
        TosmError,
        UpdateAck,
        decode_any,
    )
    from schemas.messages import ChangeKind
    from services.common.client import KnowledgeClient

    core = KnowledgeCore(_site(), site_name="paper")
    handles = knowledge_setup(core, keys)(server_session, "k1")
    wait_queryable(client_session, keys.ondemand("kirobot1"))
    rod = KnowledgeClient(client_session, keys)
    replies: list[Any] = []
    got = threading.Event()

    def on_tap(s: Any) -> None:
        replies.append(decode_any(decode(s.payload.to_bytes(), ReplyTap).payload))
        got.set()

    subs = [client_session.declare_subscriber(keys.tap("reply", keys.ondemand("kirobot1")), on_tap)]
    wait_subscriber(server_session, keys.tap("reply", keys.ondemand("kirobot1")))
    first = rod("kirobot1")
    assert isinstance(first, OnDemandDatabase) and first.revision == 0
    assert rod("kirobot1") is first  # asked again, nothing changed: the same object is kept
    upd = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor35"),))
    (r,) = list(client_session.get(keys.update, payload=encode(upd), timeout=10))
    ack = decode(r.ok.payload.to_bytes(), UpdateAck)
    second = rod("kirobot1")  # at once: no event awaited
    assert second.revision == ack.revision == 1 and second == core.ondemand("kirobot1")
    assert next(p for p in second.places if p.name == "corridor35").blocked
    with pytest.raises(TosmError) as exc:
        rod.ondemand("kirobot1", None, 2)  # a revision the service never acknowledged
    assert exc.value.code is ErrorCode.STALE and "revision 1" in exc.value.message
    deadline = time.monotonic() + 10
    while len(replies) < 2 and got.wait(max(0.0, deadline - time.monotonic())):
        got.clear()
    # the unchanged read was answered by the revision key alone, the changed one by a delta
    assert [type(m) for m in replies[:2]] == [OnDemandDatabase, OnDemandDelta] and rod.probe.sent >= 3
    change = replies[1]
    assert change.base_revision == 0 and change.revision == 1 and [p.name for p in change.places] == ["corridor35"]
    for s in subs:
        s.undeclare()
    for h in handles:
        h.undeclare()
