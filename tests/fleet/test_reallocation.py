"""On the bus: a robot whose gateway drops off (its liveliness token goes) has its running task
re-assigned to a robot of another gateway, which finishes it; every move has an event saying why."""

from __future__ import annotations

import threading
from typing import Any

from schemas import Keys, TaskKind, decode
from schemas.fleet import (
    FleetEvent,
    FleetTaskState,
    SubmitReply,
    SubmitRequest,
    TaskList,
    TasksRequest,
    fleet_key,
)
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


class Events:
    def __init__(self) -> None:
        self.items: list[FleetEvent] = []
        self.cond = threading.Condition()

    def __call__(self, sample: Any) -> None:
        with self.cond:
            self.items.append(decode(bytes(sample.payload.to_bytes()), FleetEvent))
            self.cond.notify_all()

    def wait(self, pred: Any, timeout: float = 60.0) -> FleetEvent:
        with self.cond:
            ok = self.cond.wait_for(lambda: any(pred(e) for e in self.items), timeout)
            assert ok, [(e.task_id, e.state.value, e.robot, e.reason) for e in self.items]
            return [e for e in self.items if pred(e)][0]


def test_lost_gateway_hands_its_running_task_to_another(endpoint: str, keys: Keys) -> None:
    ns = keys.namespace
    sessions = [open_session(ZenohSettings(mode="peer", listen=(endpoint,)))]
    ks = sessions[0].__enter__()
    opened = [ks]
    for _ in range(5):
        cm = open_session(ZenohSettings(mode="peer", connect=(endpoint,)))
        sessions.append(cm)
        opened.append(cm.__enter__())
    _, ps, ga, gb, ds, cs = opened
    handles: list[Any] = []
    a_handles: list[Any] = []
    try:
        for s in opened[1:]:
            wait_linked(s, ks)
        handles += knowledge_setup(KnowledgeCore(paper_turtle(), site_name="paper"), keys)(ks, "k1")
        handles += planner_setup(keys)(ps, "p1")
        wait_queryable(ga, keys.plan)
        # gateway A: nrlab04_1, slow enough (2x) to be killed mid-task; the dispatcher sees only it at first
        a_handles += gateway_setup(keys, GatewayConfig(robots=("nrlab04_1",), speedup=2.0),
                                   region_nodes=region_nodes)(ga, "gA")
        token_a = ga.liveliness().declare_token(keys.alive("gateway", "gA"))
        handles += dispatcher_setup(keys, DispatcherConfig(speedup=2.0))(ds, "d1")
        events = Events()
        handles.append(cs.declare_subscriber(fleet_key(ns, "events/*"), events))
        wait_queryable(cs, fleet_key(ns, "submit"))
        rep = request(cs, fleet_key(ns, "submit"), SubmitRequest(task=TaskKind.GUIDANCE, goal="room111"),
                      SubmitReply, 60.0)
        # nrlab04_1 is the only live robot: it gets the task now, or as soon as the dispatcher has seen it
        assert rep.robot in ("nrlab04_1", ""), rep.reason
        events.wait(lambda e: e.task_id == rep.task_id and e.state is FleetTaskState.EXECUTING
                    and e.robot == "nrlab04_1")
        # gateway B with kirobot1 comes up, then A's token goes (its robots leave the bus)
        handles += gateway_setup(keys, GatewayConfig(robots=("kirobot1",), speedup=0.0),
                                 region_nodes=region_nodes)(gb, "gB")
        handles.append(gb.liveliness().declare_token(keys.alive("gateway", "gB")))
        token_a.undeclare()
        moved = events.wait(lambda e: e.task_id == rep.task_id and "nrlab04_1 left the bus" in e.reason)
        assert moved.state in (FleetTaskState.ASSIGNED, FleetTaskState.QUEUED)
        for h in reversed(a_handles):  # now the gateway itself stops (its running task is cancelled)
            h.undeclare()
        a_handles = []
        end = events.wait(lambda e: e.task_id == rep.task_id and e.final, timeout=120.0)
        assert end.state is FleetTaskState.SUCCEEDED and end.robot == "kirobot1", end
        tl = request(cs, fleet_key(ns, "tasks"), TasksRequest(task_ids=(rep.task_id,)), TaskList, 10.0)
        [t] = tl.tasks
        hist = [(h.state, h.robot) for h in t.history]
        first = next(h for h in hist if h[0] is FleetTaskState.ASSIGNED)
        assert first == (FleetTaskState.ASSIGNED, "nrlab04_1") and hist[-1] == (FleetTaskState.SUCCEEDED, "kirobot1")
        assert (FleetTaskState.EXECUTING, "kirobot1") in hist and t.attempts == 2
        assert "nrlab04_1" not in tl.robots
    finally:
        for h in reversed(a_handles + handles):
            h.undeclare()
        for cm in reversed(sessions):
            cm.__exit__(None, None, None)
