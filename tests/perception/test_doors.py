"""Door states by material: glass by ultrasonic, wood and steel by depth (rendered frames)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from schemas import ChangeKind, MapUpdate
from schemas.sensors import DoorState, Pose, SensorKind
from services.domain.frames import DEFAULT_MOUNT, world_to_camera
from services.knowledge.core import KnowledgeCore
from services.perception.core import PerceptionCore
from services.perception.doors import depth_door_state, ultrasonic_door_state
from services.robot_gateway.sim.sensors import (
    DEFAULT_INTRINSICS,
    encode_frame,
    ping_ultrasonic,
    render_arrays,
    world_from_ondemand,
)

# robot poses facing each door from its corridor side
WOOD = ("hingeddoor102", Pose(x=7.3, y=12.9, yaw=-math.pi / 2))  # doorway102, from corridor12
GLASS = ("automaticdoor114", Pose(x=38.9, y=12.0, yaw=0.0))  # doorway114, from corridor14


def _depth(kcore: KnowledgeCore, door: str, pose: Pose, angle: float, seed: int = 0) -> DoorState:
    core = PerceptionCore("kirobot1", kcore.ondemand("kirobot1"))
    world = world_from_ondemand(core.db, door_angles={door: angle})  # type: ignore[arg-type]
    _img, depth = render_arrays(world, pose, DEFAULT_INTRINSICS, np.random.default_rng(seed))
    r = depth_door_state(core.doors[door], depth, DEFAULT_INTRINSICS, world_to_camera(pose, DEFAULT_MOUNT))
    assert r.sensor is SensorKind.DEPTH
    return r.state


@pytest.mark.parametrize(("angle", "state"), [(0.0, DoorState.CLOSED), (math.radians(35), DoorState.AJAR),
                                              (math.radians(90), DoorState.OPEN)])
def test_wooden_door_by_depth(kcore: KnowledgeCore, angle: float, state: DoorState) -> None:
    assert _depth(kcore, *WOOD, angle) is state


def test_depth_cannot_see_a_closed_glass_door(kcore: KnowledgeCore) -> None:
    assert _depth(kcore, *GLASS, 0.0) is DoorState.OPEN  # why the paper uses ultrasound for glass


@pytest.mark.parametrize(("angle", "yaw", "state"), [(0.0, 0.0, DoorState.CLOSED), (0.0, 0.15, DoorState.CLOSED),
                                                     (math.radians(90), 0.0, DoorState.OPEN),
                                                     (0.0, math.radians(60), DoorState.UNKNOWN)])
def test_glass_door_by_ultrasonic(kcore: KnowledgeCore, angle: float, yaw: float, state: DoorState) -> None:
    core = PerceptionCore("kirobot1", kcore.ondemand("kirobot1"))
    door, pose = GLASS
    world = world_from_ondemand(core.db, door_angles={door: angle})  # type: ignore[arg-type]
    scan = ping_ultrasonic(world, Pose(x=pose.x, y=pose.y, yaw=yaw), np.random.default_rng(1))
    r = ultrasonic_door_state(core.doors[door], scan)
    assert r.sensor is SensorKind.ULTRASONIC
    assert r.state is state, r.reason
    if state is DoorState.UNKNOWN:
        assert "square up" in r.reason


def test_core_reports_each_door_by_its_own_sensor(kcore: KnowledgeCore) -> None:
    db = kcore.ondemand("kirobot1")
    core = PerceptionCore("kirobot1", db)
    world = world_from_ondemand(db, door_angles={WOOD[0]: 0.0, GLASS[0]: 0.0})
    rng = np.random.default_rng(3)
    changes = []
    for seq in range(2):
        img, depth = render_arrays(world, WOOD[1], DEFAULT_INTRINSICS, rng)
        frame = encode_frame(img, depth, robot="kirobot1", robot_pose=WOOD[1], intrinsics=DEFAULT_INTRINSICS, seq=seq)
        res = core.on_rgbd(frame)
        assert any(r.door == WOOD[0] and r.state is DoorState.CLOSED and r.sensor is SensorKind.DEPTH
                   for r in res.doors)
        changes += [c for u in res.updates for c in u.changes]
        scan = ping_ultrasonic(world, GLASS[1], rng, robot="kirobot1", seq=seq)
        res = core.on_ultrasonic(scan)
        assert [(r.door, r.state, r.sensor) for r in res.doors] == [(GLASS[0], DoorState.CLOSED, SensorKind.ULTRASONIC)]
        changes += [c for u in res.updates for c in u.changes]
    kinds = {(c.kind, c.subject, c.state) for c in changes}
    assert (ChangeKind.DOOR_STATE, WOOD[0], "closed") in kinds
    assert (ChangeKind.DOOR_STATE, GLASS[0], "closed") in kinds
    # the automatic door that stays shut blocks its doorway for the planner
    assert (ChangeKind.PLACE_BLOCKED, "doorway114", None) in kinds
    # debounced: one report per door, not one per frame
    assert sum(1 for c in changes if c.kind is ChangeKind.DOOR_STATE and c.subject == WOOD[0]) == 1
    kcore.apply(MapUpdate(changes=tuple(changes), source="test"))
    door = next(o for o in kcore.ondemand("kirobot1").objects if o.name == WOOD[0])
    assert door.state == "closed"
