"""Seeded synthetic scenes for perception tests and the benchmark: a robot driving through the
paper site's places past the objects of the map, some of them moved and some new."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import numpy as np

from schemas.messages import ChangeKind, MapUpdate, OnDemandDatabase
from schemas.sensors import Pose
from services.perception.core import FrameResult, PerceptionCore
from services.robot_gateway.sim.sensors import (
    DEFAULT_INTRINSICS,
    SimBox,
    WorldView,
    encode_frame,
    render_arrays,
    world_from_ondemand,
)

__all__ = ["Scene", "corridor_scene", "drive_poses", "run_drive", "updates_of", "object_changes"]

PLACES = ("corridor12", "corridor11", "corridor14")


@dataclasses.dataclass(frozen=True)
class Scene:
    world: WorldView
    truth: dict[str, tuple[str, float, float]]  # map name (or "new:<i>") -> (class, x, y)
    moved: dict[str, tuple[float, float]]
    new: tuple[SimBox, ...]


def corridor_scene(db: OnDemandDatabase) -> Scene:
    """Floor 1 west: corridor12 -> corridor11 -> corridor14. The trash can of corridor11 stands
    2.5 m from where the map has it; a chair the map does not know stands in corridor11."""
    objs = {o.name: o for o in db.objects if o.inside in PLACES and not any(c.endswith("Door") for c in o.classes)}
    trash = next(n for n, o in objs.items() if "TrashCan" in o.classes and o.inside == "corridor11")
    moved = {trash: (24.5, 13.2)}
    chair = SimBox(name="chair_new", object_class="Chair", x=16.0, y=13.3, z=0.45, w=0.5, d=0.5, h=0.9, yaw=0.4)
    world = world_from_ondemand(db, moved=moved, extra=(chair,), places=PLACES)
    truth: dict[str, tuple[str, float, float]] = {}
    for n, o in objs.items():
        if o.x is None or o.y is None:
            raise ValueError(f"object {n} has no position: it cannot be a scene's ground truth")
        truth[n] = (o.classes[0], *moved.get(n, (o.x, o.y)))
    truth["new:chair"] = ("Chair", chair.x, chair.y)
    return Scene(world=world, truth=truth, moved=moved, new=(chair,))


def drive_poses(x0: float = 7.0, x1: float = 39.0, y: float = 10.6, step: float = 0.4,
                sway: float = 0.35) -> Iterator[Pose]:
    n = int((x1 - x0) / step) + 1
    for i in range(n):
        yield Pose(x=x0 + i * step, y=y, yaw=sway * math.sin(i * 0.45) + 0.12)


def run_drive(core: PerceptionCore, world: WorldView, poses: Iterator[Pose], rng: np.random.Generator, *,
              encode: bool = False, robot: str = "kirobot1") -> list[FrameResult]:
    out = []
    for seq, pose in enumerate(poses):
        img, depth = render_arrays(world, pose, DEFAULT_INTRINSICS, rng)
        frame = encode_frame(img, depth if encode else depth[:1, :1] * 0, robot=robot, robot_pose=pose,
                             intrinsics=DEFAULT_INTRINSICS, stamp=seq * 0.1, seq=seq) if encode else \
            encode_frame(img[:2, :2], depth[:2, :2], robot=robot, robot_pose=pose, intrinsics=DEFAULT_INTRINSICS,
                         stamp=seq * 0.1, seq=seq)
        out.append(core.on_rgbd(frame) if encode else core.process(frame, img, depth))
    up = core.flush()
    if up is not None:
        out.append(FrameResult(updates=(up,)))
    return out


def updates_of(results: list[FrameResult]) -> list[MapUpdate]:
    return [u for r in results for u in r.updates]


def object_changes(results: list[FrameResult]) -> list[tuple[ChangeKind, str]]:
    return [(c.kind, c.subject) for u in updates_of(results) for c in u.changes
            if c.kind in (ChangeKind.OBJECT_ADDED, ChangeKind.OBJECT_MOVED)]
