"""Through the bus: knowledge and planner adapters in-process on loopback, the perception adapter,
frames put on the sensor keys. A closed wooden door (depth) and a closed glass door (ultrasonic)
reach knowledge as DOOR_STATE changes, and the planner's next plan accounts for them."""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np

from schemas import ChangeKind, Keys, MapChanged, PlanReply, PlanRequest, PlanStatus, TaskKind, decode, encode
from schemas.sensors import DoorStateReport, Pose, sensor_key
from services.common.bus import Publisher
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.perception.adapter import perception_setup
from services.planner.adapter import planner_setup
from services.robot_gateway.sim.sensors import (
    DEFAULT_INTRINSICS,
    ping_ultrasonic,
    render_rgbd,
    world_from_ondemand,
)
from tests.conftest import wait_queryable


def _plan(session: Any, keys: Keys, goal: str, start: str) -> PlanReply:
    req = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal=goal, start=start)
    for r in session.get(keys.plan, payload=encode(req), timeout=20.0):
        assert r.ok is not None, r.err.payload.to_bytes()
        return decode(r.ok.payload.to_bytes(), PlanReply)
    raise AssertionError("the planner did not answer")


def test_doors_reach_knowledge_and_the_planner(server_session: Any, client_session: Any, keys: Keys,
                                               paper_turtle: str) -> None:
    kcore = KnowledgeCore(paper_turtle, site_name="paper")
    handles = knowledge_setup(kcore, keys)(server_session, "k1") + planner_setup(keys)(server_session, "p1")
    handles += perception_setup(keys, ("kirobot1",))(client_session, "perc1")
    seen: dict[str, threading.Event] = {"hingeddoor102": threading.Event(), "automaticdoor114": threading.Event()}
    reports: list[DoorStateReport] = []

    def on_event(sample: Any) -> None:
        ev = decode(sample.payload.to_bytes(), MapChanged)
        for c in ev.changes:
            if c.kind is ChangeKind.DOOR_STATE and c.subject in seen and c.state == "closed":
                seen[c.subject].set()

    handles.append(client_session.declare_subscriber(keys.events, on_event))
    handles.append(client_session.declare_subscriber(
        keys.door("*"), lambda s: reports.append(decode(s.payload.to_bytes(), DoorStateReport))))
    try:
        for key in (keys.ondemand("kirobot1"), keys.update, keys.plan):
            wait_queryable(client_session, key)
        assert _plan(client_session, keys, "room111", "corridor12").status is PlanStatus.SOLVED_OPTIMAL
        assert _plan(client_session, keys, "corridor17", "corridor14").status is PlanStatus.SOLVED_OPTIMAL

        world = world_from_ondemand(kcore.ondemand("kirobot1"), door_angles={"hingeddoor102": 0.0,
                                                                            "automaticdoor114": 0.0})
        rng = np.random.default_rng(5)
        pub = Publisher(client_session)
        wood_pose = Pose(x=7.3, y=12.9, yaw=-math.pi / 2)
        glass_pose = Pose(x=38.9, y=12.0, yaw=0.0)
        for seq in range(3):
            pub.put(sensor_key(keys.namespace, "kirobot1", "rgbd"),
                    render_rgbd(world, wood_pose, DEFAULT_INTRINSICS, rng, robot="kirobot1", seq=seq, stamp=seq * 0.1))
        for seq in range(3):
            pub.put(sensor_key(keys.namespace, "kirobot1", "ultrasonic"),
                    ping_ultrasonic(world, glass_pose, rng, robot="kirobot1", seq=seq, stamp=seq * 0.1))
        assert seen["hingeddoor102"].wait(30), "the wooden door's state never reached knowledge"
        assert seen["automaticdoor114"].wait(30), "the glass door's state never reached knowledge"

        assert {(r.door, r.sensor.value) for r in reports} >= {("hingeddoor102", "depth"),
                                                                ("automaticdoor114", "ultrasonic")}
        wood = _plan(client_session, keys, "room111", "corridor12")
        assert wood.status is PlanStatus.UNSOLVABLE and "hingeddoor102 is closed" in wood.reason
        glass = _plan(client_session, keys, "corridor17", "corridor14")
        assert glass.status is PlanStatus.UNSOLVABLE and "doorway114 is blocked" in glass.reason
    finally:
        for h in reversed(handles):
            h.undeclare()
