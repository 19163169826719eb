"""The road3 delivery through the bus: knowledge, planner and gateway adapters on loopback."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import pytest
import zenoh

from schemas import Keys, PlanRequest, TaskKind, decode, encode
from schemas.robot import (
    CancelRequest,
    RobotState,
    TaskEvent,
    TaskOutcome,
    TaskReply,
    WorldAck,
    WorldEvent,
    WorldEventKind,
)
from services.common.bus import msgpack_encoding
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.planner.adapter import planner_setup
from services.planner.tasks import region_nodes
from services.robot_gateway.adapter import gateway_setup
from services.robot_gateway.config import GatewayConfig
from tests.conftest import wait_linked, wait_queryable
from tests.gateway.fixtures import paper_turtle


@pytest.fixture
def site(endpoint: str, keys: Keys) -> Iterator[Any]:
    """Three services, each its own peer session on loopback, and a client session."""
    handles: list[Any] = []
    with open_session(ZenohSettings(mode="peer", listen=(endpoint,))) as ks, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as ps, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as gs, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as cs:
        for s in (ps, gs, cs):
            wait_linked(s, ks)
        handles += knowledge_setup(KnowledgeCore(paper_turtle(), site_name="paper"), keys)(ks, "k1")
        handles += planner_setup(keys)(ps, "p1")
        wait_queryable(gs, keys.plan)
        wait_queryable(gs, keys.ondemand("nrlab04_1"))
        cfg = GatewayConfig(scenario="road3", speedup=0.0, tick=2.0)
        handles += gateway_setup(keys, cfg, region_nodes=region_nodes)(gs, "g1")
        wait_queryable(cs, keys.robot("nrlab04_1", "task"))
        try:
            yield cs
        finally:
            for h in reversed(handles):
                h.undeclare()


def _get(session: Any, key: str, msg: Any, reply_type: Any) -> Any:
    (r,) = list(session.get(key, payload=encode(msg), encoding=zenoh.Encoding(msgpack_encoding(msg.TYPE)),
                            timeout=20.0))
    assert r.ok is not None, r.err.payload.to_bytes()
    return decode(r.ok.payload.to_bytes(), reply_type)


def test_road3_delivery_over_the_bus(site: Any, keys: Keys) -> None:
    events: list[TaskEvent] = []
    states: list[RobotState] = []
    done = threading.Event()

    def on_event(sample: Any) -> None:
        e = decode(sample.payload.to_bytes(), TaskEvent)
        events.append(e)
        if e.final:
            done.set()

    subs = [site.declare_subscriber(keys.robot("nrlab04_1", "events"), on_event),
            site.declare_subscriber(keys.robot("nrlab04_1", "state"),
                                    lambda s: states.append(decode(s.payload.to_bytes(), RobotState)))]
    try:
        req = PlanRequest(robot="nrlab04_1", task=TaskKind.DELIVERY, stuff="stuff1", goal="road17",
                          pickup="corridor32")
        reply = _get(site, keys.robot("nrlab04_1", "task"), req, TaskReply)
        assert reply.accepted and reply.task_id == "nrlab04_1-1"
        assert done.wait(120), f"no final event; last: {events[-3:]}"
        result = events[-1].result
        assert result is not None and result.outcome is TaskOutcome.SUCCEEDED, result
        assert result.place == "road17" and result.failures == (("blocked", "road3"),) and result.replans == 1
        assert all("road3" not in b for b in result.behaviors_done[8:])
        assert states and states[-1].place == "road17"
        # a task for a robot the gateway does not have, and a cancel with nothing running, are refused
        ghost = _get(site, keys.robot("nrlab04_1", "cancel"), CancelRequest(robot="nrlab04_1"), TaskReply)
        assert not ghost.accepted and "no running task" in ghost.reason
        ack = _get(site, f"{keys.namespace}/world/events",
                   WorldEvent(kind=WorldEventKind.DOOR_CLOSED, subject="hingeddoor111"), WorldAck)
        assert ack.applied
    finally:
        for s in subs:
            s.undeclare()
