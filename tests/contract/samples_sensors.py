"""One sample of each sensor / perception message (golden corpus)."""

from __future__ import annotations

from typing import Any

from schemas.sensors import (
                             BlockedReport,
                             CameraIntrinsics,
                             DetectedObject,
                             DetectedObjects,
                             DoorState,
                             DoorStateReport,
                             ImageFormat,
                             Pose,
                             RgbdFrame,
                             SensorKind,
                             UltrasonicReading,
                             UltrasonicScan,
)

_pose = Pose(x=7.3, y=12.9, z=0.0, yaw=-1.5708)
SENSOR_SAMPLES: list[Any] = [
    RgbdFrame(robot="kirobot1", stamp=12.5, seq=3,
              intrinsics=CameraIntrinsics(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480),
              robot_pose=_pose, mount=Pose(x=0.15, y=0.0, z=1.0, pitch=0.14), color=b"\x89PNG-colour",
              depth=b"\x89PNG-depth", color_format=ImageFormat.PNG, place="corridor12"),
    UltrasonicScan(robot="kirobot1", stamp=12.5, seq=3, robot_pose=_pose,
                   readings=(UltrasonicReading(name="front", mount=Pose(x=0.25, y=0.0, z=0.4), half_angle=0.26,
                                               max_range=4.0, range=1.25),
                             UltrasonicReading(name="front_left", mount=Pose(x=0.25, y=0.0, z=0.4, yaw=0.52),
                                               half_angle=0.26, max_range=4.0)), place="corridor14"),
    DetectedObjects(robot="kirobot1", stamp=12.5, seq=3, place="corridor11",
                    objects=(DetectedObject(track=4, object_class="TrashCan", x=24.6, y=13.17, z=0.32, sigma=0.04,
                                            hits=12, name="trashcan1", place="corridor11"),)),
    DoorStateReport(door="automaticdoor114", state=DoorState.CLOSED, confidence=0.9, sensor=SensorKind.ULTRASONIC,
                    robot="kirobot1", stamp=12.5, reason="1 echo(es) from the plane of door automaticdoor114"),
    BlockedReport(robot="smartcookie1", place="road3", blocked=True, stamp=40.0, x=74.0, y=39.3, clearance=0.6,
                  points=412, reason="412 depth points on the way 2.3 m ahead, in road3"),
]
