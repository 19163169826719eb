"""A gateway whose robot stands elsewhere than the map's isLocatedAt tells the map at start.

The fleet run on the generated 10x site failed tasks because of this: the dispatcher plans a
robot's first task from the map's place (it has no state of a robot that has not moved since it
joined), the copied robots' isLocatedAt was corridor1_1_1 while they stood in other buildings, and
deliveries of stuff1 (in corridor1_1_1) went to robots that could not reach it from where they were.
"""

from __future__ import annotations

from typing import Any

import zenoh

from schemas import Keys, PlanReply, PlanRequest, TaskKind, decode, encode
from schemas.robot import WorldAck, WorldEvent, WorldEventKind
from services.common.client import KnowledgeClient, request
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


def test_gateway_reports_where_its_robots_stand(endpoint: str, keys: Keys) -> None:
    kc = KnowledgeCore(paper_turtle(), site_name="paper")
    assert kc.ondemand("nrlab04_1").located_at == "corridor11"  # the road3 scenario puts it in corridor32
    handles: list[Any] = []
    with open_session(ZenohSettings(mode="peer", listen=(endpoint,))) as ks, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as ps, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as gs, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as cs:
        for s in (ps, gs, cs):
            wait_linked(s, ks)
        try:
            handles += knowledge_setup(kc, keys)(ks, "k1")
            handles += planner_setup(keys)(ps, "p1")
            wait_queryable(gs, keys.ondemand("nrlab04_1"))
            cfg = GatewayConfig(scenario="road3", speedup=0.0, robots=("nrlab04_1", "kirobot1"))
            handles += gateway_setup(keys, cfg, region_nodes=region_nodes)(gs, "g1")
            # set up returns after the update is acknowledged: the map says where the robots are
            db = KnowledgeClient(cs, keys, timeout=20.0)("nrlab04_1", None)
            assert db.located_at == "corridor32"
            assert KnowledgeClient(cs, keys, timeout=20.0)("kirobot1", None).located_at == "corridor11"
            wait_queryable(cs, keys.plan)
            # a plan without a start (as the dispatcher's costs ask before any state) starts there
            rep = request(cs, keys.plan, PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal="road17"),
                          PlanReply, 30.0)
            assert rep.status.value.startswith("solved"), rep.reason
            assert rep.plan[0].behavior[2] == "corridor32", rep.plan[0].behavior
        finally:
            for h in reversed(handles):
                h.undeclare()


def test_a_placed_robot_is_located_in_the_map(endpoint: str, keys: Keys) -> None:
    """A world event that puts an idle robot elsewhere (the operator carried it) reaches the map too."""
    kc = KnowledgeCore(paper_turtle(), site_name="paper")
    handles: list[Any] = []
    with open_session(ZenohSettings(mode="peer", listen=(endpoint,))) as ks, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as gs, \
            open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as cs:
        for s in (gs, cs):
            wait_linked(s, ks)
        try:
            handles += knowledge_setup(kc, keys)(ks, "k1")
            wait_queryable(gs, keys.ondemand("kirobot1"))
            handles += gateway_setup(keys, GatewayConfig(speedup=0.0, robots=("kirobot1",)),
                                     region_nodes=region_nodes)(gs, "g1")
            world = f"{keys.namespace}/world/events"
            wait_queryable(cs, world)
            ev = WorldEvent(kind=WorldEventKind.ROBOT_PLACED, subject="kirobot1", place="room124")
            (r,) = list(cs.get(world, payload=encode(ev), encoding=zenoh.Encoding("application/msgpack"),
                               timeout=20.0))
            assert r.ok is not None, r.err.payload.to_bytes()
            assert decode(r.ok.payload.to_bytes(), WorldAck).applied
            # the reply comes after the update was acknowledged
            assert KnowledgeClient(cs, keys, timeout=20.0)("kirobot1", None).located_at == "room124"
        finally:
            for h in reversed(handles):
                h.undeclare()
