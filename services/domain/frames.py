"""Frames and transforms: poses as 4x4 matrices, camera -> robot -> world, and a door leaf's
geometry from the map. The simulator renders with them and perception inverts them, so both
must agree to the last digit: they share this one module. Pure (numpy only).

Conventions are those of schemas/sensors.py: world x east, y north, z up; robot/camera body x
forward, y left, z up; optical frame x right, y down, z forward.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from schemas.messages import ObjectInfo, PlaceInfo
from schemas.sensors import Pose

__all__ = ["pose_matrix", "camera_to_world", "world_to_camera", "OPTICAL_TO_BODY", "DoorGeometry",
           "door_geometry", "DEFAULT_MOUNT", "DOOR_HEIGHT"]

# columns: optical x (right) = body -y, optical y (down) = body -z, optical z (forward) = body x
OPTICAL_TO_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
DEFAULT_MOUNT = Pose(x=0.15, y=0.0, z=1.0, yaw=0.0, pitch=math.radians(8.0))
DOOR_HEIGHT = 2.1


def _rot(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cy, sy, cp, sp, cr, sr = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])  # positive pitch looks down
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def pose_matrix(p: Pose) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = _rot(p.yaw, p.pitch, p.roll)
    m[:3, 3] = (p.x, p.y, p.z)
    return m


def camera_to_world(robot_pose: Pose, mount: Pose) -> np.ndarray:
    """4x4 transform of optical-frame points to the world: world <- robot <- camera body <- optical."""
    opt = np.eye(4)
    opt[:3, :3] = OPTICAL_TO_BODY
    return pose_matrix(robot_pose) @ pose_matrix(mount) @ opt


def world_to_camera(robot_pose: Pose, mount: Pose) -> np.ndarray:
    m = camera_to_world(robot_pose, mount)
    inv = np.eye(4)
    inv[:3, :3] = m[:3, :3].T
    inv[:3, 3] = -m[:3, :3].T @ m[:3, 3]
    return inv


@dataclasses.dataclass(frozen=True)
class DoorGeometry:
    """A door leaf in its doorway: it spans `width` along `axis` about (cx, cy), from z0 to z0+height,
    hinged at the `axis`-negative end; it swings toward +normal, where normal = axis rotated +90°."""

    name: str
    doorway: str
    material: str
    classes: tuple[str, ...]
    cx: float
    cy: float
    z0: float
    axis: tuple[float, float]
    width: float
    height: float = DOOR_HEIGHT

    @property
    def normal(self) -> tuple[float, float]:
        return (-self.axis[1], self.axis[0])

    @property
    def hinge(self) -> tuple[float, float]:
        return (self.cx - self.axis[0] * self.width / 2, self.cy - self.axis[1] * self.width / 2)

    def leaf(self, angle: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """End points of the leaf opened by `angle` radians (0 = closed)."""
        hx, hy = self.hinge
        ax, ay = self.axis
        ca, sa = math.cos(angle), math.sin(angle)
        dx, dy = ax * ca - ay * sa, ax * sa + ay * ca
        return (hx, hy), (hx + dx * self.width, hy + dy * self.width)


def door_geometry(door: ObjectInfo, doorway: PlaceInfo) -> DoorGeometry | None:
    """The leaf of `door` from its doorway's boundary: along the boundary's long side, as wide as
    the doorway's entrance size (or the long side), centred on the door's position."""
    if not doorway.boundary:
        return None
    xs = [p[0] for p in doorway.boundary]
    ys = [p[1] for p in doorway.boundary]
    dx, dy = max(xs) - min(xs), max(ys) - min(ys)
    axis = (1.0, 0.0) if dx >= dy else (0.0, 1.0)
    long_side = max(dx, dy)
    width = min(doorway.entrance_size or long_side, long_side)
    cx = door.x if door.x is not None else (min(xs) + max(xs)) / 2
    cy = door.y if door.y is not None else (min(ys) + max(ys)) / 2
    z0 = doorway.z if doorway.z is not None else 0.0
    return DoorGeometry(name=door.name, doorway=doorway.name, material=door.material or "wood",
                        classes=door.classes, cx=cx, cy=cy, z0=z0, axis=axis, width=width)
