"""Simulated sensor streams of the gateway: RGB-D frames and ultrasonic pings from the sim world.

Pure: given a robot's state, its on-demand database and the sim world at the robot's simulated
time, produce the frames perception consumes. The world's truth enters here — doors open or
closed as the sim has them, barricade boxes standing in blocked places — so that perception must
find them from pixels and echoes, not from the map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from schemas import OnDemandDatabase
from schemas.robot import RobotState
from schemas.sensors import CameraIntrinsics, Pose, RgbdFrame, UltrasonicScan

from .sensors import SimBox, ping_ultrasonic, render_rgbd, world_from_ondemand
from .world import World

__all__ = ["SensorRig"]

INTRINSICS = CameraIntrinsics(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)


@dataclass
class SensorRig:
    """Renders a robot's camera and ultrasonic at a fixed simulated rate (`hz`)."""

    robot: str
    hz: float = 1.0
    seed: int = 0
    intrinsics: CameraIntrinsics = INTRINSICS
    _last: float = field(default=-math.inf)
    _rng: np.random.Generator | None = None

    def due(self, state: RobotState) -> bool:
        return self.hz > 0 and state.sim_time - self._last >= 1.0 / self.hz - 1e-9

    def frames(self, state: RobotState, db: OnDemandDatabase, world: World) -> tuple[RgbdFrame, UltrasonicScan]:
        if self._rng is None:
            self._rng = np.random.default_rng([self.seed, sum(map(ord, self.robot))])
        self._last = state.sim_time
        t = state.sim_time
        angles = {}
        for o in db.objects:
            if any(c.endswith("Door") or c == "Gate" for c in o.classes):
                st = world.door_state(o.name, t)
                angles[o.name] = {"closed": 0.0, "ajar": math.radians(30.0)}.get(st, math.radians(90.0))
        barricades = []
        for p in db.places:
            if p.is_leaf and p.x is not None and p.y is not None and world.blocked(p.name, t):
                barricades.append(SimBox(name=f"barricade_{p.name}", object_class="Barricade", x=p.x, y=p.y,
                                         z=float(p.z or 0.0) + 0.6, w=1.6, d=1.2, h=1.2))
        view = world_from_ondemand(db, door_angles=angles, extra=barricades)
        pose = Pose(x=state.x, y=state.y, z=state.z, yaw=state.yaw)
        frame = render_rgbd(view, pose, self.intrinsics, self._rng, robot=self.robot, stamp=t, place=state.place)
        ping = ping_ultrasonic(view, pose, self._rng, robot=self.robot, stamp=t, place=state.place)
        return frame, ping
