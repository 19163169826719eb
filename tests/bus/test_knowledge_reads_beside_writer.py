"""Over Zenoh: an on-demand fetch and the revision key are answered while an update is held in the
writer, from the last committed state, and a fetch after the ack sees the update."""

from __future__ import annotations

import threading
from functools import cache
from typing import Any

from schemas import (
    ChangeKind,
    Keys,
    KnowledgeRevision,
    MapChange,
    MapUpdate,
    OnDemandDatabase,
    OnDemandDelta,
    OnDemandRequest,
    UpdateAck,
    decode_any,
    encode,
)
from services.common.bus import msgpack_encoding
from services.common.client import KnowledgeClient, request, request_bytes
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.knowledge.reader_worker import Commit
from services.knowledge.sites import resolve_site
from tests.conftest import wait_queryable

ROBOT = "kirobot1"


@cache
def _site() -> str:
    return resolve_site("paper").turtle


def test_fetch_and_revision_answer_while_an_update_is_held(server_session: Any, client_session: Any,
                                                          keys: Keys) -> None:
    core = KnowledgeCore(_site(), site_name="paper")
    handles = knowledge_setup(core, keys)(server_session, "k1")
    try:
        for key in (keys.ondemand(ROBOT), keys.update, keys.revision):
            wait_queryable(client_session, key)
        planner = KnowledgeClient(client_session, keys, 10.0)
        held = planner.ondemand(ROBOT)
        r0 = held.revision
        in_commit, release = threading.Event(), threading.Event()
        adapters_hook = core.on_commit

        def hold(c: Commit) -> None:  # inside the update's commit: the writer's locks are held
            adapters_hook(c)
            in_commit.set()
            assert release.wait(30)

        core.on_commit = hold
        acks: list[UpdateAck] = []
        gateway = KnowledgeClient(client_session, keys, 30.0)
        writer = threading.Thread(target=lambda: acks.append(gateway.update(
            MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor35"),)))))
        writer.start()
        try:
            assert in_commit.wait(30)
            payload, _enc = request_bytes(client_session, keys.ondemand(ROBOT),
                                          encode(OnDemandRequest(robot=ROBOT, since=r0)),
                                          msgpack_encoding(OnDemandRequest.TYPE), 5.0)
            now = decode_any(payload)
            assert isinstance(now, OnDemandDelta) and now.revision == r0 and not now.places
            rev = request(client_session, keys.revision, OnDemandRequest(robot=ROBOT), KnowledgeRevision, 5.0)
            assert rev.revision == r0
            assert writer.is_alive() and not acks  # all of that while the update was held
        finally:
            release.set()
            writer.join(30)
        (ack,) = acks
        assert ack.revision == r0 + 1
        after = planner.ondemand(ROBOT)  # read-your-writes: asked after the ack, it has the update
        assert after.revision == ack.revision and after == core.ondemand(ROBOT)
        assert next(p for p in after.places if p.name == "corridor35").blocked
        assert not next(p for p in held.places if p.name == "corridor35").blocked
        payload, _enc = request_bytes(client_session, keys.ondemand(ROBOT),
                                      encode(OnDemandRequest(robot=ROBOT, since=r0)),
                                      msgpack_encoding(OnDemandRequest.TYPE), 5.0)
        again = decode_any(payload)  # now from the published state: the delta from the revision before
        assert isinstance(again, OnDemandDelta) and again.base_revision == r0 and again.revision == ack.revision
        full = decode_any(request_bytes(client_session, keys.ondemand(ROBOT), b"", "", 5.0)[0])
        assert isinstance(full, OnDemandDatabase) and full == after
    finally:
        for h in reversed(handles):
            h.undeclare()
