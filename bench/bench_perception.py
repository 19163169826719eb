"""Perception benchmark on seeded synthetic scenes (rendered by services/robot_gateway/sim/sensors.py).

    python -m bench.bench_perception [--quick]

- position: world-frame error of one-frame estimates vs the true 3-D centre (median, p90), for the
  paper's equations 1-3, the depth-band variant and ours (marker-face mask + half-extent shift);
- identity: objects in the map after N passes through corridor12 -> corridor11 -> corridor14 (6 true
  objects: 5 known, one of them moved, and one new), the naive pipeline vs ours, through the real
  KnowledgeCore;
- doors: confusion matrix per material (wood, steel: depth; glass: ultrasonic) and viewing angle;
- fps: frames per second of the whole per-frame pipeline (decode PNGs, ArUco, position, tracking,
  doors, blocked check) at 640x480 on one core (cv2.setNumThreads(1)).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import cv2
import numpy as np

from bench import progress
from bench.perception_scenes import PLACES, corridor_scene, drive_poses, run_drive, updates_of
from schemas.sensors import DoorState, Pose
from services.domain.frames import DEFAULT_MOUNT, camera_to_world, world_to_camera
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.perception.core import PerceptionCore, naive_config
from services.perception.detect import ArucoDetector
from services.perception.doors import depth_door_state, ultrasonic_door_state
from services.perception.position import METHODS, estimate
from services.robot_gateway.sim.sensors import (
    DEFAULT_INTRINSICS,
    SimBox,
    WorldView,
    encode_frame,
    ping_ultrasonic,
    render_arrays,
    world_from_ondemand,
)

__all__ = ["run"]

K = DEFAULT_INTRINSICS


def _stats(v: list[float]) -> dict[str, float]:
    return {"n": len(v), "median_m": round(float(np.median(v)), 4), "p90_m": round(float(np.percentile(v, 90)), 4)} \
        if v else {"n": 0}


def position_errors(views: int, seed: int = 0) -> dict[str, Any]:
    from services.domain.objects import CLASSES

    rng = np.random.default_rng(seed)
    det = ArucoDetector()
    err: dict[str, list[float]] = {m: [] for m in METHODS}
    for _ in range(views):
        boxes = []
        for i in range(4):
            c = CLASSES[int(rng.integers(0, len(CLASSES)))]
            w, d, h = c.size
            if h > 2.2:
                continue
            boxes.append(SimBox(name=f"o{i}", object_class=c.name, x=float(rng.uniform(2.0, 6.0)),
                                y=float(rng.uniform(-2.0, 2.0)), z=h / 2, w=w, d=d, h=h, yaw=float(rng.uniform(-3, 3))))
        by_cls = {b.object_class: b for b in boxes}
        if len(by_cls) < len(boxes):
            continue  # one box per class, so truth is unambiguous
        pose = Pose(x=float(rng.uniform(-1.0, 0.5)), y=float(rng.uniform(-0.5, 0.5)), yaw=float(rng.uniform(-0.3, 0.3)))
        img, depth = render_arrays(WorldView(boxes=tuple(boxes)), pose, K, rng)
        c2w = camera_to_world(pose, DEFAULT_MOUNT)
        for dt in det.detect(img, K):
            t = by_cls.get(dt.object_class)
            if t is None:
                continue
            for m in METHODS:
                e = estimate(m, depth, dt, K)
                if e is not None:
                    p = c2w @ np.array([*e.point, 1.0])
                    err[m].append(float(math.dist(p[:3], (t.x, t.y, t.z))))
    return {m: _stats(v) for m, v in err.items()}


def identity(passes: int, seed: int = 0) -> dict[str, Any]:
    turtle = resolve_site("paper").turtle
    out: dict[str, Any] = {}
    for label, cfg in (("naive", naive_config()), ("ours", None)):
        kc = KnowledgeCore(turtle, site_name="paper")
        db0 = kc.ondemand("kirobot1")
        scene = corridor_scene(db0)
        counts = []
        for k in range(passes):
            core = PerceptionCore("kirobot1", kc.ondemand("kirobot1"), config=cfg)
            for upd in updates_of(run_drive(core, scene.world, drive_poses(), np.random.default_rng(seed + k))):
                kc.apply(upd)
            db = kc.ondemand("kirobot1")
            counts.append(sum(1 for o in db.objects if o.inside in PLACES and not any(c.endswith("Door") for c in o.classes)))
        ids_kept = sum(1 for n in scene.truth if not n.startswith("new:") and any(o.name == n for o in db.objects))
        out[label] = {"objects_after_each_pass": counts, "true_count": len(scene.truth),
                      "known_ids_kept": ids_kept, "known": len(scene.truth) - 1}
    return out


DOORS = (("hingeddoor102", "wood", 1.0), ("hingeddoor107", "steel", -1.0), ("automaticdoor114", "glass", 1.0))


def doors(trials: int, seed: int = 0) -> dict[str, Any]:
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    db = kc.ondemand("kirobot1")
    core = PerceptionCore("kirobot1", db)
    rng = np.random.default_rng(seed)
    states = {"closed": 0.0, "ajar": math.radians(35.0), "open": math.radians(90.0)}
    table: dict[str, Any] = {}
    for door, material, side in DOORS:
        g = core.doors[door]
        nx, ny = g.normal[0] * side, g.normal[1] * side
        for view in (0, 10, 20, 40):
            cell: dict[str, dict[str, int]] = {}
            for truth, angle in states.items():
                world = world_from_ondemand(db, door_angles={door: angle})
                row = {s.value: 0 for s in DoorState}
                for _ in range(trials):
                    dist = float(rng.uniform(1.2, 3.0)) if material == "glass" else float(rng.uniform(2.6, 4.0))
                    a = math.radians(view) * (1 if rng.random() < 0.5 else -1)
                    ca, sa = math.cos(a), math.sin(a)
                    dx, dy = nx * ca - ny * sa, nx * sa + ny * ca
                    x, y = g.cx + dx * dist, g.cy + dy * dist
                    pose = Pose(x=x, y=y, yaw=math.atan2(g.cy - y, g.cx - x))
                    if material == "glass":
                        r = ultrasonic_door_state(g, ping_ultrasonic(world, pose, rng))
                    else:
                        _img, depth = render_arrays(world, pose, K, rng)
                        r = depth_door_state(g, depth, K, world_to_camera(pose, DEFAULT_MOUNT))
                    row[r.state.value] += 1
                cell[truth] = row
            table[f"{material}@{view}deg"] = cell
    return table


def fps(frames: int, seed: int = 0) -> dict[str, Any]:
    cv2.setNumThreads(1)
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    db = kc.ondemand("kirobot1")
    scene = corridor_scene(db)
    rng = np.random.default_rng(seed)
    poses = list(drive_poses())[:frames]
    encoded = []
    for i, p in enumerate(poses):
        img, depth = render_arrays(scene.world, p, K, rng)
        encoded.append(encode_frame(img, depth, robot="kirobot1", robot_pose=p, intrinsics=K, seq=i))
    core = PerceptionCore("kirobot1", db)
    t0 = time.process_time()
    w0 = time.perf_counter()
    for f in encoded:
        core.on_rgbd(f)
    cpu, wall = time.process_time() - t0, time.perf_counter() - w0
    return {"frames": len(encoded), "fps_cpu": round(len(encoded) / cpu, 1), "fps_wall": round(len(encoded) / wall, 1),
            "ms_per_frame_cpu": round(1e3 * cpu / len(encoded), 2), "target_fps": 15, "threads": 1}


def run(quick: bool = False) -> dict[str, Any]:
    progress.total(4)
    progress.step("position errors")
    out: dict[str, Any] = {"position": position_errors(30 if quick else 200)}
    progress.step("identity")
    out["identity"] = identity(2 if quick else 4)
    progress.step("doors")
    out["doors"] = doors(3 if quick else 10)
    progress.step("frames per second")
    out["fps"] = fps(30 if quick else 80)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    print(json.dumps(run(args.quick), indent=1))


if __name__ == "__main__":
    main()
