"""Blocked places: road3's boxes, seen from road2, make road3 blocked; a clear road does not."""

from __future__ import annotations

import math

import numpy as np

from schemas import ChangeKind, MapUpdate
from schemas.sensors import Pose
from services.knowledge.core import KnowledgeCore
from services.perception.core import PerceptionCore
from services.robot_gateway.sim.sensors import (
    DEFAULT_INTRINSICS,
    SimBox,
    encode_frame,
    render_arrays,
    world_from_ondemand,
)

BOXES = tuple(SimBox(name=f"box{i}", object_class=None, x=73.4 + 0.6 * i, y=39.6, z=0.3, w=0.55, d=0.55, h=0.6)
              for i in range(3))


def _drive(kcore: KnowledgeCore, boxes: tuple[SimBox, ...]) -> tuple[list, list]:
    db = kcore.ondemand("smartcookie1")
    core = PerceptionCore("smartcookie1", db)
    world = world_from_ondemand(db, extra=boxes)
    rng = np.random.default_rng(11)
    reports, changes = [], []
    for seq in range(5):
        pose = Pose(x=74.0, y=37.0 + 0.1 * seq, yaw=math.pi / 2)
        img, depth = render_arrays(world, pose, DEFAULT_INTRINSICS, rng)
        frame = encode_frame(img[:2, :2], depth[:2, :2], robot="smartcookie1", robot_pose=pose,
                             intrinsics=DEFAULT_INTRINSICS, seq=seq)
        res = core.process(frame, img, depth)
        if res.blocked is not None:
            reports.append(res.blocked)
        changes += [c for u in res.updates for c in u.changes]
    return reports, changes


def test_road3_boxes_block_road3(kcore: KnowledgeCore) -> None:
    reports, changes = _drive(kcore, BOXES)
    assert reports and all(r.place == "road3" and r.blocked for r in reports)
    assert all(abs(r.y - 39.6 + 0.275) < 0.2 for r in reports), [r.y for r in reports]
    assert [(c.kind, c.subject) for c in changes] == [(ChangeKind.PLACE_BLOCKED, "road3")]
    kcore.apply(MapUpdate(changes=tuple(changes), source="test"))
    assert next(p for p in kcore.ondemand("smartcookie1").places if p.name == "road3").blocked


def test_clear_road_is_not_blocked(kcore: KnowledgeCore) -> None:
    reports, changes = _drive(kcore, ())
    assert reports == [] and changes == []
