"""The client half of the bus: typed replies, typed errors for refusals, timeouts and no service."""

from __future__ import annotations

import threading
from functools import cache
from typing import Any

import pytest

from schemas import (
    ErrorCode,
    Keys,
    MapChange,
    MapUpdate,
    OnDemandDatabase,
    ServiceInfo,
    TosmError,
    UpdateAck,
    decode,
    encode,
)
from schemas.messages import ChangeKind
from services.common.bus import Reply, Request, msgpack_encoding, serve, serve_info
from services.common.client import KnowledgeClient, NoReply, request, request_bytes, service_infos
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from tests.conftest import wait_queryable


@cache
def _site() -> str:
    return resolve_site("paper").turtle


def _info_of(req: Request) -> Reply:
    """A stand-in service that answers a ServiceInfo with the asker's instance upper-cased, or refuses."""
    asked = decode(req.payload, ServiceInfo)
    if asked.instance == "refuse":
        raise TosmError("instance 'refuse' is not served here", ErrorCode.NOT_FOUND)
    if asked.instance == "garbage":
        return Reply(ok=True, payload=b"\xc1", encoding="application/msgpack")
    msg = ServiceInfo(service=asked.service, instance=asked.instance.upper())
    return Reply(ok=True, payload=encode(msg), encoding=msgpack_encoding(msg.TYPE))


def test_request_decodes_the_reply_and_raises_the_servers_error(
        server_session: Any, client_session: Any, keys: Keys) -> None:
    key = f"{keys.namespace}/echo"
    q = serve(server_session, keys, key, _info_of, service="echo", instance="e1")
    wait_queryable(client_session, key)
    got = request(client_session, key, ServiceInfo(service="s", instance="abc"), ServiceInfo, 5.0)
    assert got == ServiceInfo(service="s", instance="ABC")
    with pytest.raises(TosmError) as refused:
        request(client_session, key, ServiceInfo(service="s", instance="refuse"), ServiceInfo, 5.0)
    assert refused.value.code is ErrorCode.NOT_FOUND and "refuse" in refused.value.message
    assert not isinstance(refused.value, NoReply)  # an answer, not a missing service
    with pytest.raises(TosmError) as bad:
        request(client_session, key, ServiceInfo(service="s", instance="garbage"), ServiceInfo, 5.0)
    assert bad.value.code is ErrorCode.DECODE_ERROR
    q.undeclare()


def test_no_queryable_is_unavailable(client_session: Any, keys: Keys) -> None:
    with pytest.raises(NoReply) as exc:
        request(client_session, f"{keys.namespace}/nobody", ServiceInfo(service="s", instance="i"), ServiceInfo, 2.0)
    assert exc.value.code is ErrorCode.UNAVAILABLE and "nobody" in exc.value.message


def test_no_reply_in_time_is_a_timeout(server_session: Any, client_session: Any, keys: Keys) -> None:
    key = f"{keys.namespace}/slow"
    release = threading.Event()
    q = server_session.declare_queryable(key, lambda _q: release.wait(10))  # answers nothing until released
    wait_queryable(client_session, key)
    try:
        with pytest.raises(NoReply) as exc:
            request_bytes(client_session, key, b"x", "text/plain", 0.3)
        assert exc.value.code is ErrorCode.TIMEOUT and "0.3 s" in exc.value.message
    finally:
        release.set()
        q.undeclare()


def test_an_error_that_is_not_an_error_reply_is_internal(server_session: Any, client_session: Any,
                                                          keys: Keys) -> None:
    key = f"{keys.namespace}/odd"
    q = server_session.declare_queryable(key, lambda query: query.reply_err(b"plain words"))
    wait_queryable(client_session, key)
    with pytest.raises(TosmError) as exc:
        request_bytes(client_session, key, b"", "text/plain", 5.0)
    assert exc.value.code is ErrorCode.INTERNAL and "plain words" in exc.value.message
    q.undeclare()


def test_serve_info_and_service_infos(server_session: Any, client_session: Any, keys: Keys) -> None:
    rev = [3]
    handles = [serve_info(server_session, keys, "alpha", "a1"),
               serve_info(server_session, keys, "beta", "b1",
                          lambda: ServiceInfo(service="beta", instance="b1", revision=rev[0]))]
    wait_queryable(client_session, keys.info("alpha", "a1"))
    wait_queryable(client_session, keys.info("beta", "b1"))
    infos = sorted(service_infos(client_session, keys, timeout=5.0), key=lambda i: i.service)
    assert infos == [ServiceInfo(service="alpha", instance="a1"), ServiceInfo(service="beta", instance="b1", revision=3)]
    rev[0] = 4  # asked at each query: the revision is current
    assert service_infos(client_session, keys, "beta", timeout=5.0) == [
        ServiceInfo(service="beta", instance="b1", revision=4)]
    for h in handles:
        h.undeclare()


def test_knowledge_client_robots_update_and_fresh_database(server_session: Any, client_session: Any,
                                                           keys: Keys) -> None:
    core = KnowledgeCore(_site(), site_name="paper")
    handles = knowledge_setup(core, keys)(server_session, "k1")
    wait_queryable(client_session, keys.ondemand("kirobot1"))
    wait_queryable(client_session, keys.update)
    kc = KnowledgeClient(client_session, keys)
    robots = kc.robots()
    assert "kirobot1" in robots and list(robots) == sorted(robots)
    first = kc.ondemand("kirobot1")
    assert isinstance(first, OnDemandDatabase) and first.revision == 0
    assert kc("kirobot1", None) is first  # held: no request
    ack = kc.update(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor35"),)))
    assert isinstance(ack, UpdateAck) and ack.revision == 1
    # the ack alone (no MapChanged subscribed here) makes the held database stale
    second = kc.ondemand("kirobot1")
    assert second.revision == 1 and second == core.ondemand("kirobot1")
    with pytest.raises(TosmError) as exc:
        kc.ondemand("r2d2")
    assert exc.value.code is ErrorCode.UNKNOWN_ROBOT
    for h in handles:
        h.undeclare()


def test_held_databases_are_checked_by_one_revision_query_and_follow_other_clients_acks(
        server_session: Any, client_session: Any, keys: Keys) -> None:
    core = KnowledgeCore(_site(), site_name="paper")
    handles = knowledge_setup(core, keys)(server_session, "k1")
    for key in (keys.ondemand("kirobot1"), keys.update, keys.revision):
        wait_queryable(client_session, key)
    asked: list[str] = []
    since = core.ondemand_since

    def counted(robot: str, *a: Any, **kw: Any) -> Any:
        asked.append(robot)
        return since(robot, *a, **kw)

    core.ondemand_since = counted  # type: ignore[method-assign]
    planner, writer = KnowledgeClient(client_session, keys), KnowledgeClient(client_session, keys)
    first = {r: planner.ondemand(r) for r in ("kirobot1", "smartcookie1")}
    assert planner.ondemand("kirobot1") is first["kirobot1"] and planner.ondemand("smartcookie1") is first["smartcookie1"]
    assert asked == [] and planner.probe.sent >= 2  # the revision key answered: no robot's key was asked
    ack = writer.update(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor35"),)))
    # another client's ack: the planner's next read is at that revision, asked of the robot's key once
    got = planner.ondemand("kirobot1")
    assert got.revision == ack.revision and got == core.ondemand("kirobot1") and asked == ["kirobot1"]
    assert planner.ondemand("kirobot1") is got and asked == ["kirobot1"]
    for h in handles:
        h.undeclare()


def test_a_restarted_service_at_the_same_revision_is_asked_again(server_session: Any, client_session: Any,
                                                                   keys: Keys) -> None:
    """Without a store a restarted service counts revisions from 0 again: the same number may be
    another map, so a database held from the old process is fetched again."""
    old = knowledge_setup(KnowledgeCore(_site(), site_name="paper"), keys)(server_session, "k1")
    wait_queryable(client_session, keys.revision)
    kc = KnowledgeClient(client_session, keys)
    blocked = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor35"),))
    assert kc.update(blocked).revision == 1
    held = kc.ondemand("kirobot1")
    assert kc.ondemand("kirobot1") is held
    for h in old:
        h.undeclare()
    core = KnowledgeCore(_site(), site_name="paper")
    new = knowledge_setup(core, keys)(server_session, "k1")
    wait_queryable(client_session, keys.revision)
    other = KnowledgeClient(client_session, keys)
    other.update(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor11"),)))
    got = kc.ondemand("kirobot1")
    assert got.revision == held.revision == 1 and got != held and got == core.ondemand("kirobot1")
    for h in new:
        h.undeclare()
