"""Blocked places: an obstruction on the robot's way, found in the depth image. Pure (numpy).

The way is a box ahead of the robot: `lookahead` metres long, as wide as the robot's footprint plus
a margin, from just above the floor to head height. Depth points inside it that are not a known
object of the map nor a door leaf are obstructions; enough of them on a few frames in a row make
the place they stand in blocked (road3's boxes).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

import numpy as np

from schemas.sensors import CameraIntrinsics, Pose
from services.domain.frames import DoorGeometry

__all__ = ["WayConfig", "Obstruction", "find_obstruction", "depth_points"]


@dataclasses.dataclass(frozen=True)
class WayConfig:
    lookahead: float = 3.0
    footprint: float = 0.6
    margin: float = 0.15
    z_min: float = 0.12
    z_max: float = 1.6
    min_points: int = 40
    stride: int = 4  # use every n-th pixel in each direction


@dataclasses.dataclass(frozen=True)
class Obstruction:
    x: float
    y: float
    distance: float
    points: int
    clearance: float  # widest free lateral gap within +-(lookahead / 2) at the obstruction (m)


def depth_points(depth: np.ndarray, k: CameraIntrinsics, c2w: np.ndarray, stride: int) -> np.ndarray:
    d = depth[::stride, ::stride]
    v, u = np.mgrid[0:depth.shape[0]:stride, 0:depth.shape[1]:stride]
    ok = d > 0
    d, u, v = d[ok], u[ok].astype(np.float32), v[ok].astype(np.float32)
    pc = np.stack([(u - k.cx) / k.fx * d, (v - k.cy) / k.fy * d, d], axis=1)
    return pc @ c2w[:3, :3].T + c2w[:3, 3]


def find_obstruction(depth: np.ndarray, k: CameraIntrinsics, c2w: np.ndarray, robot: Pose, *,
                     known: Iterable[tuple[float, float, float]] = (), doors: Iterable[DoorGeometry] = (),
                     floor_z: float = 0.0, cfg: WayConfig | None = None) -> Obstruction | None:
    """`known`: (x, y, radius) of map objects to ignore."""
    cfg = cfg or WayConfig()
    pw = depth_points(depth, k, c2w, cfg.stride)
    c, s = math.cos(robot.yaw), math.sin(robot.yaw)
    rel = pw[:, :2] - (robot.x, robot.y)
    fwd = rel[:, 0] * c + rel[:, 1] * s
    lat = -rel[:, 0] * s + rel[:, 1] * c
    h = pw[:, 2] - floor_z
    half = cfg.footprint / 2 + cfg.margin
    band = (fwd > 0.2) & (fwd < cfg.lookahead) & (h > cfg.z_min) & (h < cfg.z_max)
    keep = band & (np.abs(lat) < half)
    for kx, ky, kr in known:
        keep &= np.hypot(pw[:, 0] - kx, pw[:, 1] - ky) > kr
    for g in doors:
        (ax, ay), (bx, by) = g.leaf(0.0)
        dx, dy = bx - ax, by - ay
        t = np.clip(((pw[:, 0] - ax) * dx + (pw[:, 1] - ay) * dy) / (dx * dx + dy * dy), 0, 1)
        keep &= np.hypot(pw[:, 0] - (ax + t * dx), pw[:, 1] - (ay + t * dy)) > g.width + 0.1
    n = int(keep.sum())
    if n < cfg.min_points:
        return None
    i = int(np.argmin(np.where(keep, fwd, np.inf)))
    near = float(fwd[i])
    # lateral profile of everything in the way's height band at the obstruction's distance
    at = band & (np.abs(fwd - near) < 0.5) & (np.abs(lat) < cfg.lookahead / 2)
    ys = np.sort(np.concatenate([lat[at], [-cfg.lookahead / 2, cfg.lookahead / 2]]))
    gap = float(np.max(np.diff(ys))) if len(ys) > 1 else cfg.lookahead
    return Obstruction(x=float(pw[i, 0]), y=float(pw[i, 1]), distance=near, points=n, clearance=round(gap, 3))
