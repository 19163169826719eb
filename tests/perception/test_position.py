"""Position estimators against hand-computed values and rendered truth."""

from __future__ import annotations

import math

import numpy as np

from schemas.sensors import CameraIntrinsics, Pose
from services.domain.frames import DEFAULT_MOUNT, camera_to_world, world_to_camera
from services.perception.detect import ArucoDetector
from services.perception.position import band_position, estimate, paper_position
from services.robot_gateway.sim.sensors import DEFAULT_INTRINSICS, SimBox, WorldView, render_arrays

K = CameraIntrinsics(fx=500.0, fy=500.0, cx=330.0, cy=235.0, width=640, height=480)


def test_paper_equations_use_the_image_centre() -> None:
    depth = np.full((480, 640), 2.0, np.float32)
    box = (400, 200, 420, 260)
    p = paper_position(depth, box, K)
    u_mean, v_mean = (400 + 419) / 2, (200 + 259) / 2
    assert p is not None
    assert p == __import__("pytest").approx([2.0 / 500 * (u_mean - 319.5), 2.0 / 500 * (v_mean - 239.5), 2.0])
    b = band_position(depth, box, K)  # calibrated principal point
    assert b is not None and abs(b[0] - 2.0 / 500 * (u_mean - 330.0)) < 1e-6


def test_band_drops_the_background() -> None:
    depth = np.full((480, 640), 6.0, np.float32)
    depth[210:250, 405:415] = 2.0  # the object fills the middle of its box
    box = (400, 200, 420, 260)
    assert paper_position(depth, box, K)[2] > 3.5  # type: ignore[index]
    assert abs(band_position(depth, box, K)[2] - 2.0) < 1e-6  # type: ignore[index]


def test_transforms_round_trip() -> None:
    pose, mount = Pose(x=3.0, y=-2.0, z=0.1, yaw=0.7), Pose(x=0.2, y=0.05, z=1.1, yaw=0.1, pitch=0.2)
    m = camera_to_world(pose, mount)
    assert np.allclose(world_to_camera(pose, mount) @ m, np.eye(4))
    # the optical axis (z) points along the robot's heading (tilted down by the pitch)
    fwd = m[:3, :3] @ np.array([0.0, 0.0, 1.0])
    assert math.atan2(fwd[1], fwd[0]) == __import__("pytest").approx(0.8) and fwd[2] < 0


def test_ours_beats_the_paper_on_rendered_boxes() -> None:
    boxes = (SimBox(name="c", object_class="Cabinet", x=3.0, y=0.5, z=0.6, w=0.8, d=0.5, h=1.2, yaw=0.3),
             SimBox(name="s", object_class="Shelf", x=4.5, y=-1.0, z=0.9, w=1.0, d=0.4, h=1.8, yaw=-0.4))
    world = WorldView(boxes=boxes)
    rng = np.random.default_rng(2)
    det = ArucoDetector()
    err: dict[str, list[float]] = {"paper": [], "ours": []}
    for i in range(6):
        pose = Pose(x=-0.5 * i, y=0.3 * (i % 3 - 1), yaw=0.1 * (i % 2))
        img, depth = render_arrays(world, pose, DEFAULT_INTRINSICS, rng)
        c2w = camera_to_world(pose, DEFAULT_MOUNT)
        for d in det.detect(img, DEFAULT_INTRINSICS):
            truth = next(b for b in boxes if b.object_class == d.object_class)
            for m in err:
                e = estimate(m, depth, d, DEFAULT_INTRINSICS)
                assert e is not None
                p = c2w @ np.array([*e.point, 1.0])
                err[m].append(math.hypot(p[0] - truth.x, p[1] - truth.y))
    assert len(err["ours"]) >= 8
    assert np.median(err["ours"]) < 0.1 and np.median(err["ours"]) < 0.5 * np.median(err["paper"])
