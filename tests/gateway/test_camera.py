"""The gateway's simulated sensors show the sim world's truth: a barricade where a place is blocked."""

from __future__ import annotations

from functools import cache

import cv2
import numpy as np

from schemas import OnDemandDatabase, decode, encode
from schemas.robot import RobotState, WorldEvent, WorldEventKind
from schemas.sensors import RgbdFrame
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.robot_gateway.sim.camera import SensorRig
from services.robot_gateway.sim.fleet import build_sim_fleet


@cache
def _db() -> OnDemandDatabase:
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    return kc.ondemand("nrlab04_1")


def _depth(frame: RgbdFrame) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(frame.depth, np.uint8), cv2.IMREAD_UNCHANGED)
    assert img is not None, "the depth image does not decode"
    return img


def test_frames_follow_the_rate_and_show_a_blocked_place() -> None:
    db = _db()
    fleet = build_sim_fleet(databases=[db], seed=3)
    places = {p.name: p for p in db.places}
    r2, r3 = places["road2"], places["road3"]
    yaw = float(np.arctan2((r3.y or 0) - (r2.y or 0), (r3.x or 0) - (r2.x or 0)))
    x, y = (r3.x or 0.0) - 2.0 * np.cos(yaw), (r3.y or 0.0) - 2.0 * np.sin(yaw)  # 2 m short of road3's centre
    state = RobotState(robot="nrlab04_1", x=float(x), y=float(y), z=0.0, yaw=yaw, place="road2", sim_time=10.0)
    rig = SensorRig("nrlab04_1", hz=0.5, seed=1)
    assert rig.due(state)
    clear, _ = rig.frames(state, db, fleet.world)
    assert not rig.due(RobotState(**{**state.__dict__, "sim_time": 11.0}))
    ack = fleet.world_event(WorldEvent(kind=WorldEventKind.PLACE_BLOCKED, subject="road3"))
    assert ack.applied, ack.reason
    later = RobotState(**{**state.__dict__, "sim_time": 12.0})
    assert rig.due(later)
    blocked, ping = rig.frames(later, db, fleet.world)
    assert decode(encode(blocked), RgbdFrame) == blocked and ping.readings
    d0, d1 = _depth(clear) / 1000.0, _depth(blocked) / 1000.0  # millimetres -> metres
    h, w = d0.shape
    centre = (slice(h // 3, 2 * h // 3), slice(w // 3, 2 * w // 3))
    m0, m1 = float(np.median(d0[centre])), float(np.median(d1[centre]))
    assert m0 == 0.0 or m0 > 3.0  # open road ahead: no return, or far
    assert 0.8 < m1 < 2.0  # the barricade's face, 2 m ahead less half its depth
