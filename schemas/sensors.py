"""Sensor and perception messages: RGB-D frames, ultrasonic scans, detected objects, door states,
blocked places. Published by the robot gateway (sensors) and the perception service (reports).

Frames. World frame: x east, y north, z up (metres), yaw counter-clockwise from +x (radians). A
`Pose` of the robot is in the world; the camera's `mount` is the camera body pose in the robot
frame (x forward, y left, z up; the camera looks along its own +x, pitch positive looks down).
The camera's world pose is `robot_pose ∘ mount`. Image pixels follow the optical convention
(u right, v down); intrinsics are calibrated (cx, cy need not be the image centre).
"""

from __future__ import annotations

import enum

from .base import Message, message, record
from .keys import KeyInfo, KeyKind, register_key_rows
from .messages import DoorState, SensorKind

__all__ = [
    "Pose", "CameraIntrinsics", "ImageFormat", "RgbdFrame", "UltrasonicReading", "UltrasonicScan",
    "DetectedObject", "DetectedObjects", "DoorState", "SensorKind", "DoorStateReport", "BlockedReport",
    "sensor_key", "blocked_key",
]


@record
class Pose:
    x: float
    y: float
    z: float = 0.0
    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0


@record
class CameraIntrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int


class ImageFormat(enum.StrEnum):
    PNG = "png"
    JPEG = "jpeg"


@message("tosm.RgbdFrame")
class RgbdFrame(Message):
    """One colour + depth frame of a robot's camera (registered: the same pixel grid and intrinsics).

    `color` is an encoded 8-bit BGR image (`color_format`); `depth` a 16-bit single-channel PNG in
    millimetres, 0 = no return. `place` is the leaf place the robot is in, when the gateway knows it.
    """

    robot: str
    stamp: float  # seconds, the gateway's (simulated) clock
    seq: int
    intrinsics: CameraIntrinsics
    robot_pose: Pose
    mount: Pose
    color: bytes
    depth: bytes
    color_format: ImageFormat = ImageFormat.PNG
    place: str | None = None


@record
class UltrasonicReading:
    name: str
    mount: Pose  # the transducer in the robot frame; it points along its +x
    half_angle: float  # beam half-angle (radians)
    max_range: float  # metres
    range: float | None = None  # metres; None = no echo


@message("tosm.UltrasonicScan")
class UltrasonicScan(Message):
    """One ping of each ultrasonic transducer of a robot (glass is seen here, not by depth)."""

    robot: str
    stamp: float
    seq: int
    robot_pose: Pose
    readings: tuple[UltrasonicReading, ...]
    place: str | None = None


@record
class DetectedObject:
    track: int  # the tracker's id, stable while the object is tracked
    object_class: str  # ontology class (local name)
    x: float
    y: float
    z: float
    sigma: float  # 1-sigma position uncertainty (m)
    hits: int  # frames that confirmed it
    name: str | None = None  # the map individual it was matched to, once matched
    place: str | None = None  # the leaf place whose boundary holds it


@message("tosm.DetectedObjects")
class DetectedObjects(Message):
    """The objects a robot's perception currently tracks, in the world frame."""

    robot: str
    stamp: float
    seq: int
    objects: tuple[DetectedObject, ...] = ()
    place: str | None = None


@message("tosm.DoorStateReport")
class DoorStateReport(Message):
    """A door's sensed state, from the sensor its material calls for (glass: ultrasonic)."""

    door: str
    state: DoorState
    confidence: float
    sensor: SensorKind
    robot: str = ""
    stamp: float = 0.0
    reason: str = ""


@message("tosm.BlockedReport")
class BlockedReport(Message):
    """An obstruction on a robot's way: the place it stands in and how much passage is left."""

    robot: str
    place: str
    blocked: bool
    stamp: float = 0.0
    x: float | None = None  # the obstruction's nearest point (world)
    y: float | None = None
    clearance: float | None = None  # widest free gap across the way (m)
    points: int = 0  # depth points found on the way
    reason: str = ""


def sensor_key(namespace: str, robot: str, sensor: str) -> str:
    """`<ns>/sensors/<robot>/<sensor>` (sensor: rgbd | ultrasonic)."""
    return f"{namespace}/sensors/{robot}/{sensor}"


def blocked_key(namespace: str, robot: str) -> str:
    return f"{namespace}/perception/blocked/{robot}"


def _rows(ns: str) -> tuple[KeyInfo, ...]:
    mp = "application/msgpack"
    return (
        KeyInfo(key=f"{ns}/sensors/<robot>/rgbd", kind=KeyKind.PUT, payload="tosm.RgbdFrame", encoding=mp,
                declared_by="robot_gateway"),
        KeyInfo(key=f"{ns}/sensors/<robot>/ultrasonic", kind=KeyKind.PUT, payload="tosm.UltrasonicScan", encoding=mp,
                declared_by="robot_gateway"),
        KeyInfo(key=f"{ns}/perception/objects/<robot>", kind=KeyKind.PUT, payload="tosm.DetectedObjects", encoding=mp,
                declared_by="perception"),
        KeyInfo(key=f"{ns}/perception/door/<door>", kind=KeyKind.PUT, payload="tosm.DoorStateReport", encoding=mp,
                declared_by="perception"),
        KeyInfo(key=f"{ns}/perception/blocked/<robot>", kind=KeyKind.PUT, payload="tosm.BlockedReport", encoding=mp,
                declared_by="perception"),
    )


register_key_rows(40, _rows)
