"""Door states by the sensor the door's material calls for. Pure (numpy).

- Wood and steel (`depth`): points on the closed leaf's plane (from the map's doorway) are projected
  into the depth image and compared with the depth measured there. A column of the doorway is
  "leaf" when most of its points lie on the plane, "clear" when the camera sees well past it (or
  gets no return); closed = nearly all columns leaf, open = nearly all clear, ajar otherwise.
- Glass (`ultrasonic`): the depth camera sees through glass, so a closed glass door is checked by
  its specular echo: a transducer facing the door within its beam half-angle must read the distance
  to the door plane. No such transducer: unknown (the robot must square up to the door).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from schemas.sensors import CameraIntrinsics, DoorState, Pose, SensorKind, UltrasonicScan
from services.domain.frames import DoorGeometry

__all__ = ["DoorReading", "depth_door_state", "ultrasonic_door_state", "sensor_for"]


@dataclasses.dataclass(frozen=True)
class DoorReading:
    door: str
    state: DoorState
    confidence: float
    sensor: SensorKind
    reason: str


def sensor_for(material: str | None, sensing: str | None = None) -> SensorKind:
    if sensing in ("ultrasonic", "depth"):
        return SensorKind(sensing)
    return SensorKind.ULTRASONIC if material == "glass" else SensorKind.DEPTH


def depth_door_state(g: DoorGeometry, depth: np.ndarray, k: CameraIntrinsics, w2c: np.ndarray, *,
                     max_range: float = 5.0, cols: int = 16, rows: int = 12) -> DoorReading:
    def rd(state: DoorState, conf: float, why: str) -> DoorReading:
        return DoorReading(g.name, state, round(conf, 3), SensorKind.DEPTH, why)

    (ax, ay), (bx, by) = g.leaf(0.0)
    s = (np.arange(cols) + 0.5) / cols
    zz = g.z0 + 0.15 + (np.arange(rows) + 0.5) / rows * (g.height - 0.4)
    px = ax + (bx - ax) * s[None, :]
    py = ay + (by - ay) * s[None, :]
    pts = np.stack([np.broadcast_to(px, (rows, cols)), np.broadcast_to(py, (rows, cols)),
                    np.broadcast_to(zz[:, None], (rows, cols))], axis=-1).reshape(-1, 3)
    pc = pts @ w2c[:3, :3].T + w2c[:3, 3]
    e = pc[:, 2]
    mid = np.array([g.cx, g.cy, g.z0 + 1.0]) @ w2c[:3, :3].T + w2c[:3, 3]
    if mid[2] <= 0.3 or float(np.linalg.norm(mid)) > max_range:
        return rd(DoorState.UNKNOWN, 0.0, f"door {g.name} is not in front of the camera within {max_range} m")
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.round(k.fx * pc[:, 0] / e + k.cx).astype(np.int64)
        v = np.round(k.fy * pc[:, 1] / e + k.cy).astype(np.int64)
    inview = (e > 0.3) & (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
    if inview.mean() < 0.6:
        return rd(DoorState.UNKNOWN, 0.0, f"only {inview.mean():.0%} of door {g.name}'s doorway is in view")
    m = np.zeros(len(pts))
    m[inview] = depth[v[inview], u[inview]]
    tol = 0.08 + 0.02 * e
    leaf = inview & (m > 0) & (np.abs(m - e) < tol)
    clear = inview & ((m == 0) | (m > e + 0.3))
    near = inview & (m > 0) & (m < e - tol)
    occluded = near & (m < e - 1.0)  # something well in front: cannot see the door there
    ajar_front = near & ~occluded  # the leaf swung toward the camera
    observed = inview & ~occluded
    if observed.mean() < 0.5:
        return rd(DoorState.UNKNOWN, 0.0, f"door {g.name} is hidden behind something nearer to the camera")
    colv = lambda a: a.reshape(rows, cols).sum(axis=0)  # noqa: E731
    n_obs = np.maximum(colv(observed), 1)
    f_leaf, f_clear = colv(leaf) / n_obs, colv(clear) / n_obs
    seen_cols = colv(observed) >= rows // 3
    ncol = int(seen_cols.sum())
    if ncol < cols // 2:
        return rd(DoorState.UNKNOWN, 0.0, f"too little of door {g.name} is observed ({ncol}/{cols} columns)")
    c_leaf = float(((f_leaf >= 0.6) & seen_cols).sum()) / ncol
    c_clear = float(((f_clear >= 0.6) & seen_cols).sum()) / ncol
    if c_leaf >= 0.8:
        return rd(DoorState.CLOSED, c_leaf, f"{c_leaf:.0%} of the doorway lies on the closed leaf's plane")
    if c_clear >= 0.85:
        return rd(DoorState.OPEN, c_clear, f"{c_clear:.0%} of the doorway is clear")
    front = float(ajar_front[observed].mean())
    return rd(DoorState.AJAR, max(0.5, 1.0 - c_leaf - c_clear + front),
              f"the leaf covers {c_leaf:.0%} of the doorway and {c_clear:.0%} is clear")


def ultrasonic_door_state(g: DoorGeometry, scan: UltrasonicScan, *, tol: float = 0.10) -> DoorReading:
    def rd(state: DoorState, conf: float, why: str) -> DoorReading:
        return DoorReading(g.name, state, round(conf, 3), SensorKind.ULTRASONIC, why)

    (ax, ay), (bx, by) = g.leaf(0.0)
    rp: Pose = scan.robot_pose
    c, s = math.cos(rp.yaw), math.sin(rp.yaw)
    best_err: float | None = None
    votes: list[DoorState] = []
    for r in scan.readings:
        sx = rp.x + c * r.mount.x - s * r.mount.y
        sy = rp.y + s * r.mount.x + c * r.mount.y
        dx, dy = bx - ax, by - ay
        t = ((sx - ax) * dx + (sy - ay) * dy) / (dx * dx + dy * dy)
        if not 0.05 <= t <= 0.95:
            continue
        fx, fy = ax + t * dx, ay + t * dy
        expected = math.hypot(fx - sx, fy - sy)
        off = math.atan2(fy - sy, fx - sx) - (rp.yaw + r.mount.yaw)
        err = abs(math.atan2(math.sin(off), math.cos(off)))
        best_err = err if best_err is None else min(best_err, err)
        if err > r.half_angle or expected > r.max_range:
            continue
        if r.range is not None and abs(r.range - expected) <= tol + 0.03 * expected:
            votes.append(DoorState.CLOSED)
        elif r.range is None or r.range > expected + 0.3:
            votes.append(DoorState.OPEN)
        # a shorter echo: something stands between the robot and the door; no vote
    if not votes:
        if best_err is None:
            return rd(DoorState.UNKNOWN, 0.0, f"no transducer is in front of door {g.name}")
        return rd(DoorState.UNKNOWN, 0.0, f"no transducer faces door {g.name} within its beam (best heading error "
                                          f"{math.degrees(best_err):.0f}°): square up to the door and ping again")
    if DoorState.CLOSED in votes:
        return rd(DoorState.CLOSED, 0.9 if len(votes) == votes.count(DoorState.CLOSED) else 0.7,
                  f"{votes.count(DoorState.CLOSED)} echo(es) from the plane of door {g.name}")
    return rd(DoorState.OPEN, 0.75, f"no echo from the plane of door {g.name} ({len(votes)} transducer(s) facing it)")
