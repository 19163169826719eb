"""On the bus: a gateway answers `<ns>/robot/*/state` with each robot's latest state, so a
dispatcher that comes up after the gateway put its robots' states knows where they stand (their
lower bounds then rule robots out without plans), not only once each has done a task."""

from __future__ import annotations

from typing import Any

import zenoh

from schemas import Keys, TaskKind, decode
from schemas.fleet import SubmitReply, SubmitRequest, SubmitStatus, fleet_key
from schemas.robot import RobotState
from services.common.client import request
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from services.dispatcher.adapter import dispatcher_setup
from services.dispatcher.config import DispatcherConfig
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.planner.adapter import planner_setup
from services.planner.tasks import region_nodes
from services.robot_gateway.adapter import gateway_setup
from services.robot_gateway.config import GatewayConfig
from tests.conftest import wait_linked, wait_queryable
from tests.gateway.fixtures import paper_turtle

ROBOTS = ("nrlab04_1", "kirobot1", "smartcookie1", "nrlab02_1")


def _states(session: Any, key: str) -> dict[str, RobotState]:
    out = {}
    for r in session.get(key, timeout=10.0, consolidation=zenoh.ConsolidationMode.NONE):
        assert r.ok is not None, r.err.payload.to_bytes() if r.err is not None else r
        s = decode(bytes(r.ok.payload.to_bytes()), RobotState)
        assert str(r.ok.key_expr) == key.replace("*", s.robot)  # each on its robot's own key
        out[s.robot] = s
    return out


def test_a_dispatcher_started_after_the_gateway_knows_where_its_robots_stand(endpoint: str, keys: Keys) -> None:
    ns = keys.namespace
    kc = KnowledgeCore(paper_turtle(), site_name="paper")
    located = {r: kc.ondemand(r).located_at for r in ROBOTS}
    sessions = [open_session(ZenohSettings(mode="peer", listen=(endpoint,)))]
    ks = sessions[0].__enter__()
    opened = [ks]
    for _ in range(3):
        cm = open_session(ZenohSettings(mode="peer", connect=(endpoint,)))
        sessions.append(cm)
        opened.append(cm.__enter__())
    _, gs, ds, cs = opened
    handles: list[Any] = []
    try:
        for s in opened[1:]:
            wait_linked(s, ks)
        handles += knowledge_setup(kc, keys)(ks, "k1")
        handles += planner_setup(keys)(ks, "p1")
        wait_queryable(gs, keys.plan)
        handles += gateway_setup(keys, GatewayConfig(robots=ROBOTS, speedup=0.0), region_nodes=region_nodes)(gs, "g1")
        handles.append(gs.liveliness().declare_token(keys.alive("gateway", "g1")))
        for r in ROBOTS:
            wait_queryable(cs, keys.robot(r, "state"))
        # the gateway put its robots' states before any dispatcher was there to hear them
        states = _states(cs, keys.robot("*", "state"))
        assert sorted(states) == sorted(ROBOTS)
        assert {r: s.place for r, s in states.items()} == located
        assert list(_states(cs, keys.robot("kirobot1", "state"))) == ["kirobot1"]
        assert _states(cs, keys.robot("nobody", "state")) == {}  # no gateway drives it: no answer

        handles += dispatcher_setup(keys, DispatcherConfig(speedup=0.0))(ds, "d1")
        wait_queryable(cs, fleet_key(ns, "submit"))
        goal = "room111"
        rep = None
        for _ in range(50):  # until the dispatcher has seen the gateway's robots (its liveliness)
            rep = request(cs, fleet_key(ns, "submit"), SubmitRequest(task=TaskKind.GUIDANCE, goal=goal,
                                                                     id=f"g-{_}"), SubmitReply, 60.0)
            if rep.status is SubmitStatus.ASSIGNED:
                break
        assert rep is not None and rep.status is SubmitStatus.ASSIGNED, rep
        by_robot = {c.robot: c for c in rep.candidates}
        # every robot is weighed from where it stands (unknown, it would be planned from "" for every task)
        assert all(by_robot[r].from_place == located[r] for r in ROBOTS), rep.candidates
        # and the bounds spared plans: a robot that cannot finish sooner, or at all, was not planned
        assert any(not c.planned for c in rep.candidates), rep.candidates
    finally:
        for h in reversed(handles):
            h.undeclare()
        for cm in reversed(sessions):
            cm.__exit__(None, None, None)
