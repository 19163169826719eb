"""Planner replicas in one process over loopback: ownership follows the live replica tokens, a
request forwarded to another replica's robot is answered by it, and a robot whose owner has a
token but no queryable (gone mid-change) is served by the replica that got the request."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from typing import Any

from schemas import ErrorCode, ErrorReply, Keys, PlanReply, PlanRequest, TaskKind, decode, encode
from services.common.bus import Request, msgpack_encoding
from services.common.client import request_plan
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.adapter import PlannerReplica, planner_setup
from services.planner.ownership import assign
from tests.conftest import wait_linked, wait_queryable, wait_subscriber

ROBOTS = ("kirobot1", "nrlab02_1", "nrlab04_1", "smartcookie1")


@cache
def _site() -> str:
    return resolve_site("paper").turtle


@contextmanager
def _replica(endpoint: str, server: Any, keys: Keys, instance: str) -> Iterator[PlannerReplica]:
    with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as s:
        wait_linked(s, server)
        handles = planner_setup(keys)(s, instance)
        try:
            (replica,) = [h for h in handles if isinstance(h, PlannerReplica)]
            yield replica
        finally:
            for h in reversed(handles):
                h.undeclare()


def _plan(robot: str) -> PlanRequest:
    return PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal="corridor11")


def _request(robot: str) -> Request:
    req = _plan(robot)
    return Request(key="", payload=encode(req), encoding=msgpack_encoding(req.TYPE))


def test_replicas_split_the_robots_forward_once_and_serve_when_the_owner_is_gone(
        endpoint: str, server_session: Any, client_session: Any, keys: Keys) -> None:
    k = knowledge_setup(KnowledgeCore(_site(), site_name="paper"), keys)(server_session, "k1")
    try:
        with _replica(endpoint, server_session, keys, "p1") as a:
            _two(endpoint, server_session, client_session, keys, a)
            # p2 stopped cleanly (its token withdrawn): p1 owns every robot
            assert a.wait_settled(1, 30.0)
            assert a.owned() == set(ROBOTS) and a.members() == {"p1"}
    finally:
        for h in reversed(k):
            h.undeclare()


def _two(endpoint: str, server_session: Any, client_session: Any, keys: Keys, a: PlannerReplica) -> None:
    with _replica(endpoint, server_session, keys, "p2") as b:
        assert a.wait_settled(2, 30.0) and b.wait_settled(2, 30.0)
        owners = assign(ROBOTS, ("p1", "p2"))
        assert a.owned() == {r for r, o in owners.items() if o == "p1"}
        assert b.owned() == {r for r, o in owners.items() if o == "p2"}
        for robot in ROBOTS:
            wait_queryable(client_session, keys.plan_robot(robot))
            # a client routing by robot is answered on plan/<robot> (the owner's tap says so)
            tapped = threading.Event()
            tap_key = keys.tap("reply", keys.plan_robot(robot))
            sub = client_session.declare_subscriber(tap_key, lambda _s, e=tapped: e.set())
            wait_subscriber(a.session, tap_key)
            wait_subscriber(b.session, tap_key)
            assert request_plan(client_session, keys, _plan(robot), 30.0).robot == robot
            assert tapped.wait(10.0)
            sub.undeclare()
            mine, theirs = (a, b) if owners[robot] == "p1" else (b, a)
            assert mine.forward(robot, _request(robot)) is None  # its own: served where it arrived
            reply = theirs.forward(robot, _request(robot))  # not its own: the owner answers
            assert reply is not None and reply.ok
            assert decode(reply.payload, PlanReply).robot == robot
        # the owner's error reply comes back as it was sent, not served a second time
        bad = theirs.forward(robot, Request(key="", payload=b"\xc1", encoding=""))
        assert bad is not None and not bad.ok
        assert decode(bad.payload, ErrorReply).code is ErrorCode.DECODE_ERROR

        # a third replica's token with no queryables: the robots it would own are served locally
        ghost = client_session.liveliness().declare_token(keys.planner_replica("ghost"))
        assert a.wait_settled(3, 30.0) and b.wait_settled(3, 30.0)
        haunted = [r for r, o in assign(ROBOTS, ("p1", "p2", "ghost")).items() if o == "ghost"]
        assert haunted  # these ids give the ghost robots
        for robot in haunted:
            assert a.forward(robot, _request(robot)) is None and b.forward(robot, _request(robot)) is None
            # a client routing by robot finds no plan/<robot> and asks the shared key instead
            assert request_plan(client_session, keys, _plan(robot), 30.0).robot == robot
        assert a.owned() | b.owned() == set(ROBOTS) - set(haunted)
        ghost.undeclare()
        assert a.wait_settled(2, 30.0) and b.wait_settled(2, 30.0)
        assert a.owned() | b.owned() == set(ROBOTS) and not a.owned() & b.owned()



def test_replay_finds_the_owned_key_among_the_routes() -> None:
    """Replay (tosmnav.replay_check) answers a recorded `plan/<robot>` reply with `plan_owned`."""
    from services.common.bus import call
    from services.planner.handlers import PlannerHandlers

    keys = Keys("tosm")
    handlers = PlannerHandlers.local(KnowledgeCore(_site(), site_name="paper"), keys)
    routes = handlers.routes()
    assert routes[keys.plan_robot("*")] == handlers.plan_owned
    got = call(routes[keys.plan_robot("*")], _request("kirobot1"))
    assert got.ok and decode(got.payload, PlanReply).robot == "kirobot1"
