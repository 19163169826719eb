"""Simulated sensors: an RGB-D camera rendered with OpenCV, and ultrasonic transducers. Pure: the
world is passed in, noise comes from an injected `numpy.random.Generator`, nothing is read or sent.

The world is boxes (objects and obstructions; a box with a class gets an ArUco marker on each side
face, coding its class and face: see services/domain/objects.py) and vertical panels (door
leaves and walls). Glass panels are invisible to depth (the camera sees through them; only a
faint tint shows in colour) but return specular ultrasonic echoes; that is why the paper checks
glass doors with ultrasound.

Depth noise is a Kinect-like model: sigma(z) = 1.2 mm + 1.9 mm * (z - 0.4)^2, 0.5 % dropouts, no
return beyond `max_range`, millimetre quantisation. Echo model (after Kuc & Siegel): a flat surface
answers only if the foot of the perpendicular from the transducer lies on it and within the beam
cone; the range is that perpendicular distance.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Iterable, Mapping

import cv2
import numpy as np

from schemas.messages import OnDemandDatabase
from schemas.sensors import CameraIntrinsics, ImageFormat, Pose, RgbdFrame, UltrasonicReading, UltrasonicScan
from services.domain.frames import DEFAULT_MOUNT, DoorGeometry, door_geometry, world_to_camera
from services.domain.objects import BY_NAME, MARKER_DICT, marker_id, marker_layout

__all__ = ["SimBox", "SimPanel", "WorldView", "DepthNoise", "render_rgbd", "render_arrays", "ping_ultrasonic",
           "DEFAULT_INTRINSICS", "DEFAULT_TRANSDUCERS", "door_panel", "world_from_ondemand", "encode_frame"]

DEFAULT_INTRINSICS = CameraIntrinsics(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)
DEFAULT_TRANSDUCERS: tuple[UltrasonicReading, ...] = tuple(
    UltrasonicReading(name=n, mount=Pose(x=0.25, y=0.0, z=0.4, yaw=math.radians(a)), half_angle=math.radians(15.0),
                      max_range=4.0)
    for n, a in (("front", 0.0), ("front_left", 30.0), ("front_right", -30.0)))
NEAR = 0.05


@dataclasses.dataclass(frozen=True)
class SimBox:
    """An upright box; (x, y, z) is its centre. `object_class` None: an unmarked obstruction."""

    name: str
    object_class: str | None
    x: float
    y: float
    z: float
    w: float
    d: float
    h: float
    yaw: float = 0.0
    color: tuple[int, int, int] = (90, 110, 150)


@dataclasses.dataclass(frozen=True)
class SimPanel:
    """A vertical rectangle from a to b (world xy), z0..z1. Glass: `transparent`."""

    name: str
    a: tuple[float, float]
    b: tuple[float, float]
    z0: float
    z1: float
    transparent: bool = False
    color: tuple[int, int, int] = (70, 100, 160)


@dataclasses.dataclass(frozen=True)
class WorldView:
    boxes: tuple[SimBox, ...] = ()
    panels: tuple[SimPanel, ...] = ()
    floor_z: float = 0.0


@dataclasses.dataclass(frozen=True)
class DepthNoise:
    sigma0: float = 0.0012
    sigma2: float = 0.0019
    dropout: float = 0.005
    max_range: float = 6.0
    color_sigma: float = 2.0


_DOOR_COLORS = {"wood": (40, 90, 140), "steel": (150, 150, 155), "glass": (200, 190, 150)}


def door_panel(g: DoorGeometry, angle: float) -> SimPanel:
    a, b = g.leaf(angle)
    return SimPanel(name=g.name, a=a, b=b, z0=g.z0, z1=g.z0 + g.height, transparent=g.material == "glass",
                    color=_DOOR_COLORS.get(g.material, (60, 90, 140)))


def world_from_ondemand(db: OnDemandDatabase, *, moved: Mapping[str, tuple[float, float]] | None = None,
                        door_angles: Mapping[str, float] | None = None, extra: Iterable[SimBox] = (),
                        places: Iterable[str] | None = None) -> WorldView:
    """A world with the map's objects as boxes standing on their floor (at `moved` positions where
    given), each door as a leaf opened by `door_angles` (default: from its mapped state), plus
    `extra` boxes. `places` limits the objects to those inside these places."""
    moved = moved or {}
    door_angles = door_angles or {}
    keep = set(places) if places is not None else None
    by_place = {p.name: p for p in db.places}
    boxes: list[SimBox] = []
    panels: list[SimPanel] = []
    for o in db.objects:
        if keep is not None and o.inside not in keep:
            continue
        if any(c.endswith("Door") or c == "Gate" for c in o.classes):
            dw = by_place.get(o.inside or "")
            g = door_geometry(o, dw) if dw is not None else None
            if g is not None:
                default = {"closed": 0.0, "ajar": math.radians(30.0)}.get(o.state or "open", math.radians(90.0))
                panels.append(door_panel(g, door_angles.get(o.name, default)))
            continue
        cls = next((c for c in o.classes if c in BY_NAME), None)
        if cls is None or o.x is None or o.y is None:
            continue
        w, d, h = BY_NAME[cls].size
        pz = by_place[o.inside].z if o.inside in by_place else None
        floor = float(pz) if pz is not None else 0.0
        x, y = moved.get(o.name, (o.x, o.y))
        boxes.append(SimBox(name=o.name, object_class=cls, x=x, y=y, z=floor + h / 2, w=w, d=d, h=h))
    return WorldView(boxes=(*boxes, *extra), panels=tuple(panels))


# ------------------------------------------------------------------------------- rendering


@functools.lru_cache(maxsize=512)
def _face_texture(marker: int, face_w: float, face_h: float, color: tuple[int, int, int]) -> np.ndarray:
    tw, th, side, quiet = marker_layout(face_w, face_h)
    tex = np.empty((th, tw, 3), np.uint8)
    tex[:] = color
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, MARKER_DICT))
    img = cv2.aruco.generateImageMarker(dictionary, marker, side - 2 * quiet)
    y0, x0 = (th - side) // 2, (tw - side) // 2
    tex[y0:y0 + side, x0:x0 + side] = 255
    tex[y0 + quiet:y0 + side - quiet, x0 + quiet:x0 + side - quiet] = img[:, :, None]
    return tex


def _box_faces(b: SimBox) -> list[tuple[np.ndarray, int | None, float, float]]:
    """(corners 4x3 world: top-left, top-right, bottom-right, bottom-left seen from outside,
    marker or None, face width, face height) for the 4 side faces and the top."""
    c, s = math.cos(b.yaw), math.sin(b.yaw)
    ex, ey = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    ctr = np.array([b.x, b.y, b.z])
    up = np.array([0.0, 0.0, b.h / 2])
    out = []
    for face, (n, half_n, t, half_t) in enumerate(((ex, b.w / 2, ey, b.d / 2), (ey, b.d / 2, -ex, b.w / 2),
                                                   (-ex, b.w / 2, -ey, b.d / 2), (-ey, b.d / 2, ex, b.w / 2))):
        fc = ctr + n * half_n
        right = t  # seen from outside (looking along -n), right = z x n, so the marker is not mirrored
        corners = np.array([fc - right * half_t + up, fc + right * half_t + up,
                            fc + right * half_t - up, fc - right * half_t - up])
        mk = marker_id(b.object_class, face) if b.object_class else None
        out.append((corners, mk, 2 * half_t, b.h))
    top = ctr + up
    corners = np.array([top - ex * b.w / 2 + ey * b.d / 2, top + ex * b.w / 2 + ey * b.d / 2,
                        top + ex * b.w / 2 - ey * b.d / 2, top - ex * b.w / 2 - ey * b.d / 2])
    out.append((corners, None, b.w, b.d))
    return out


def _clip_near(pts: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman against z = NEAR (camera coordinates, Nx3)."""
    out = []
    n = len(pts)
    for i in range(n):
        p, q = pts[i], pts[(i + 1) % n]
        pin, qin = p[2] >= NEAR, q[2] >= NEAR
        if pin:
            out.append(p)
        if pin != qin:
            t = (NEAR - p[2]) / (q[2] - p[2])
            out.append(p + t * (q - p))
    return np.array(out) if out else np.zeros((0, 3))


class _Canvas:
    def __init__(self, k: CameraIntrinsics, w2c: np.ndarray) -> None:
        self.k, self.w2c = k, w2c
        self.depth = np.full((k.height, k.width), np.inf, np.float32)
        self.img = np.empty((k.height, k.width, 3), np.uint8)
        self.img[:] = (200, 200, 195)
        u = (np.arange(k.width, dtype=np.float32) - k.cx) / k.fx
        v = (np.arange(k.height, dtype=np.float32) - k.cy) / k.fy
        self.ru, self.rv = u, v  # normalised ray coordinates (x/z, y/z)

    def cam(self, pts: np.ndarray) -> np.ndarray:
        return pts @ self.w2c[:3, :3].T + self.w2c[:3, 3]

    def project(self, pc: np.ndarray) -> np.ndarray:
        k = self.k
        return np.stack([k.fx * pc[:, 0] / pc[:, 2] + k.cx, k.fy * pc[:, 1] / pc[:, 2] + k.cy], axis=1)

    def quad(self, corners_w: np.ndarray, color: tuple[int, int, int], texture: np.ndarray | None = None,
             transparent: bool = False) -> None:
        pc = self.cam(corners_w)
        n = np.cross(pc[1] - pc[0], pc[3] - pc[0])
        if np.dot(n, pc[0]) <= 0:  # facing away (right x down points into a face seen from outside)
            if not transparent:
                return
            n = -n
        clipped = _clip_near(pc)
        if len(clipped) < 3:
            return
        uv = self.project(clipped)
        k = self.k
        x0, y0 = max(int(np.floor(uv[:, 0].min())), 0), max(int(np.floor(uv[:, 1].min())), 0)
        x1, y1 = min(int(np.ceil(uv[:, 0].max())) + 1, k.width), min(int(np.ceil(uv[:, 1].max())) + 1, k.height)
        if x1 <= x0 or y1 <= y0:
            return
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillConvexPoly(mask, np.round((uv - (x0, y0)) * 16).astype(np.int32), 1, cv2.LINE_8, 4)
        nn = n / np.linalg.norm(n)
        dist = float(np.dot(nn, pc[0]))
        denom = nn[0] * self.ru[None, x0:x1] + nn[1] * self.rv[y0:y1, None] + nn[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = (dist / denom).astype(np.float32)
        region = self.depth[y0:y1, x0:x1]
        win = (mask > 0) & (z > NEAR) & (z < region)
        if not win.any():
            return
        img = self.img[y0:y1, x0:x1]
        if transparent:
            img[win] = (0.8 * img[win] + 0.2 * np.array(color)).astype(np.uint8)
            return
        region[win] = z[win]
        if texture is not None and len(clipped) == 4 and (pc[:, 2] >= NEAR).all():
            th, tw = texture.shape[:2]
            src = np.array([[0, 0], [tw - 1, 0], [tw - 1, th - 1], [0, th - 1]], np.float32)
            hmat = cv2.getPerspectiveTransform(src, (self.project(pc) - (x0, y0)).astype(np.float32))
            warped = cv2.warpPerspective(texture, hmat, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                                         borderMode=cv2.BORDER_REPLICATE)
            img[win] = warped[win]
        else:
            shade = 0.75 + 0.25 * abs(nn[1])  # a little shading by the face's tilt
            img[win] = (np.array(color) * shade).astype(np.uint8)

    def floor(self, c2w: np.ndarray, floor_z: float, max_range: float) -> None:
        r = c2w[:3, :3]
        cz = c2w[2, 3]
        # world z of a ray with optical z = 1: r[2,0]*u + r[2,1]*v + r[2,2]
        dz = r[2, 0] * self.ru[None, :] + r[2, 1] * self.rv[:, None] + r[2, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (floor_z - cz) / dz
        ok = (dz < 0) & (t > NEAR) & (t < max_range * 1.5)
        self.depth[ok] = t[ok]
        # a tiled floor: 0.5 m squares, for a little texture
        wx = c2w[0, 3] + t * (r[0, 0] * self.ru[None, :] + r[0, 1] * self.rv[:, None] + r[0, 2])
        wy = c2w[1, 3] + t * (r[1, 0] * self.ru[None, :] + r[1, 1] * self.rv[:, None] + r[1, 2])
        tile = ((np.floor(wx * 2) + np.floor(wy * 2)) % 2 == 0) & ok
        self.img[ok] = (150, 150, 140)
        self.img[tile] = (130, 130, 120)


def render_arrays(world: WorldView, robot_pose: Pose, intrinsics: CameraIntrinsics, rng: np.random.Generator,
                  *, mount: Pose = DEFAULT_MOUNT, noise: DepthNoise | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(BGR uint8 image, depth in metres float32 with 0 = no return)."""
    noise = noise or DepthNoise()
    w2c = world_to_camera(robot_pose, mount)
    c2w = np.linalg.inv(w2c)
    cv = _Canvas(intrinsics, w2c)
    cv.floor(c2w, world.floor_z, noise.max_range)
    cam_w = c2w[:3, 3]
    boxes = sorted(world.boxes, key=lambda b: -math.hypot(b.x - cam_w[0], b.y - cam_w[1]))
    for b in boxes:
        for corners, mk, fw, fh in _box_faces(b):
            tex = _face_texture(mk, fw, fh, b.color) if mk is not None else None
            cv.quad(corners, b.color, tex)
    for p in sorted(world.panels, key=lambda p: p.transparent):  # opaque first, glass tints what is behind
        (ax, ay), (bx, by) = p.a, p.b
        corners = np.array([[ax, ay, p.z1], [bx, by, p.z1], [bx, by, p.z0], [ax, ay, p.z0]])
        cv.quad(corners, p.color, None, transparent=p.transparent)
        if not p.transparent:
            cv.quad(corners[[1, 0, 3, 2]], p.color, None)  # both sides of a leaf are visible
    depth: np.ndarray = cv.depth
    depth[~np.isfinite(depth)] = 0.0
    depth[depth > noise.max_range] = 0.0
    valid = depth > 0
    sig = noise.sigma0 + noise.sigma2 * (depth - 0.4) ** 2
    depth = np.where(valid, depth + rng.standard_normal(depth.shape, dtype=np.float32) * sig, 0.0)
    if noise.dropout > 0:
        depth[rng.random(depth.shape, dtype=np.float32) < noise.dropout] = 0.0
    depth = np.round(np.clip(depth, 0, 65.0) * 1000.0) / 1000.0
    img: np.ndarray = cv.img
    if noise.color_sigma > 0:
        img = cv2.add(img, rng.normal(0, noise.color_sigma, img.shape).astype(np.int16), dtype=cv2.CV_8U)
    return img, depth.astype(np.float32)


def encode_frame(img: np.ndarray, depth_m: np.ndarray, *, robot: str, robot_pose: Pose, intrinsics: CameraIntrinsics,
                 mount: Pose = DEFAULT_MOUNT, stamp: float = 0.0, seq: int = 0, place: str | None = None,
                 color_format: ImageFormat = ImageFormat.PNG) -> RgbdFrame:
    ext = ".png" if color_format is ImageFormat.PNG else ".jpg"
    params = [cv2.IMWRITE_PNG_COMPRESSION, 1] if ext == ".png" else [cv2.IMWRITE_JPEG_QUALITY, 92]
    ok_c, color = cv2.imencode(ext, img, params)
    ok_d, depth = cv2.imencode(".png", np.round(depth_m * 1000.0).astype(np.uint16), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not (ok_c and ok_d):
        raise ValueError("OpenCV could not encode the frame")
    return RgbdFrame(robot=robot, stamp=stamp, seq=seq, intrinsics=intrinsics, robot_pose=robot_pose, mount=mount,
                     color=color.tobytes(), depth=depth.tobytes(), color_format=color_format, place=place)


def render_rgbd(world: WorldView, robot_pose: Pose, intrinsics: CameraIntrinsics, rng: np.random.Generator, *,
                robot: str = "", mount: Pose = DEFAULT_MOUNT, stamp: float = 0.0, seq: int = 0,
                place: str | None = None, noise: DepthNoise | None = None,
                color_format: ImageFormat = ImageFormat.PNG) -> RgbdFrame:
    """Render the camera of a robot at `robot_pose` and encode it as the gateway publishes it."""
    img, depth = render_arrays(world, robot_pose, intrinsics, rng, mount=mount, noise=noise)
    return encode_frame(img, depth, robot=robot, robot_pose=robot_pose, intrinsics=intrinsics, mount=mount,
                        stamp=stamp, seq=seq, place=place, color_format=color_format)


# ------------------------------------------------------------------------------- ultrasonic


def _segments(world: WorldView, z: float) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    segs = [(p.a, p.b) for p in world.panels if p.z0 <= z <= p.z1]
    for b in world.boxes:
        if not b.z - b.h / 2 <= z <= b.z + b.h / 2:
            continue
        c, s = math.cos(b.yaw), math.sin(b.yaw)
        pts = [(b.x + c * dx - s * dy, b.y + s * dx + c * dy)
               for dx, dy in ((b.w / 2, b.d / 2), (-b.w / 2, b.d / 2), (-b.w / 2, -b.d / 2), (b.w / 2, -b.d / 2))]
        segs += [(pts[i], pts[(i + 1) % 4]) for i in range(4)]
    return segs


def _echo(sx: float, sy: float, heading: float, half: float, max_range: float,
          segs: list[tuple[tuple[float, float], tuple[float, float]]]) -> float | None:
    best: float | None = None
    for (ax, ay), (bx, by) in segs:
        dx, dy = bx - ax, by - ay
        ll = dx * dx + dy * dy
        if ll < 1e-12:
            continue
        t = ((sx - ax) * dx + (sy - ay) * dy) / ll
        if not 0.0 <= t <= 1.0:
            continue
        fx, fy = ax + t * dx, ay + t * dy
        r = math.hypot(fx - sx, fy - sy)
        if r < 0.02 or r > max_range:
            continue
        off = math.atan2(fy - sy, fx - sx) - heading
        if abs(math.atan2(math.sin(off), math.cos(off))) > half:
            continue
        if best is None or r < best:
            best = r
    return best


def ping_ultrasonic(world: WorldView, robot_pose: Pose, rng: np.random.Generator, *, robot: str = "",
                    transducers: tuple[UltrasonicReading, ...] = DEFAULT_TRANSDUCERS, stamp: float = 0.0,
                    seq: int = 0, place: str | None = None) -> UltrasonicScan:
    c, s = math.cos(robot_pose.yaw), math.sin(robot_pose.yaw)
    out = []
    for tr in transducers:
        sx = robot_pose.x + c * tr.mount.x - s * tr.mount.y
        sy = robot_pose.y + s * tr.mount.x + c * tr.mount.y
        r = _echo(sx, sy, robot_pose.yaw + tr.mount.yaw, tr.half_angle, tr.max_range,
                  _segments(world, robot_pose.z + tr.mount.z))
        if r is not None:
            r = round(max(0.02, r + float(rng.normal(0.0, 0.005 + 0.01 * r))), 4)
        out.append(dataclasses.replace(tr, range=r))
    return UltrasonicScan(robot=robot, stamp=stamp, seq=seq, robot_pose=robot_pose, readings=tuple(out), place=place)
