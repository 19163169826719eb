"""The perception core: sensor messages in, reports and map updates out. Pure: no bus, no clock
(stamps come from the messages), and the map comes in as the robot's on-demand database.

Per RGB-D frame: decode, detect, position (`config.method`), camera -> robot -> world, track; note
which known objects the camera looked at without finding them; check the depth-sensed doors in
view; look for an obstruction on the way. Per ultrasonic scan: check the glass doors in front.
When the robot enters another leaf place (a behavior ended), the confirmed tracks outside the new
place are reconciled with the map (`identity.reconcile`) and sent as one MapUpdate. Door states
and blocked places go out at once (debounced), since the planner must re-plan around them.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict, deque

import cv2
import numpy as np

from schemas.messages import ChangeKind, MapChange, MapUpdate, ObjectInfo, OnDemandDatabase
from schemas.sensors import (
    BlockedReport,
    CameraIntrinsics,
    DetectedObject,
    DetectedObjects,
    DoorState,
    DoorStateReport,
    RgbdFrame,
    SensorKind,
    UltrasonicScan,
)
from services.domain.frames import DoorGeometry, camera_to_world, door_geometry
from services.domain.objects import BY_NAME, size_radius

from .blocked import WayConfig, find_obstruction
from .detect import ArucoDetector, Detection, Detector
from .doors import DoorReading, depth_door_state, sensor_for, ultrasonic_door_state
from .errors import FrameError
from .identity import IdentityConfig, TrackView, known_objects, reconcile
from .places import place_of
from .position import estimate
from .tracking import Measurement, Tracker, TrackerConfig

__all__ = ["PerceptionConfig", "FrameResult", "PerceptionCore", "decode_rgbd", "naive_config"]


@dataclasses.dataclass(frozen=True)
class PerceptionConfig:
    method: str = "ours"  # paper | band | ours (position.py)
    tracker: TrackerConfig = TrackerConfig()
    identity: IdentityConfig = IdentityConfig()
    way: WayConfig = WayConfig()
    door_debounce: int = 2  # equal readings in a row before the map is told
    door_range: float = 5.0
    blocked_frames: int = 3
    max_range: float = 5.5  # detections farther than this are dropped


def naive_config() -> PerceptionConfig:
    """The paper's pipeline as written: eqs. 1-3, a plain KF gate, nearest-within-0.6 m matching."""
    return PerceptionConfig(method="paper", tracker=TrackerConfig(naive=True, gate_min=0.6),
                            identity=IdentityConfig(naive=True, gate_min=0.6))


@dataclasses.dataclass(frozen=True)
class FrameResult:
    objects: DetectedObjects | None = None
    doors: tuple[DoorStateReport, ...] = ()
    blocked: BlockedReport | None = None
    updates: tuple[MapUpdate, ...] = ()
    detections: int = 0


def decode_rgbd(frame: RgbdFrame) -> tuple[np.ndarray, np.ndarray]:
    """(BGR image, depth in metres) of a frame; FrameError when they do not decode or fit."""
    img = cv2.imdecode(np.frombuffer(frame.color, np.uint8), cv2.IMREAD_COLOR)
    dep = cv2.imdecode(np.frombuffer(frame.depth, np.uint8), cv2.IMREAD_UNCHANGED)
    k = frame.intrinsics
    if img is None or dep is None:
        raise FrameError(f"frame {frame.seq} of {frame.robot}: colour or depth image does not decode")
    if dep.dtype != np.uint16 or dep.ndim != 2:
        raise FrameError(f"frame {frame.seq} of {frame.robot}: depth must be a 16-bit one-channel PNG (mm)")
    if img.shape[:2] != (k.height, k.width) or dep.shape != (k.height, k.width):
        raise FrameError(f"frame {frame.seq} of {frame.robot}: images {img.shape[1]}x{img.shape[0]} / "
                         f"{dep.shape[1]}x{dep.shape[0]} do not match intrinsics {k.width}x{k.height}")
    return img, dep.astype(np.float32) * 0.001


class PerceptionCore:
    def __init__(self, robot: str, db: OnDemandDatabase | None = None, *, detector: Detector | None = None,
                 config: PerceptionConfig | None = None) -> None:
        self.robot = robot
        self.config = config or PerceptionConfig()
        self.detector = detector or ArucoDetector()
        self.tracker = Tracker(self.config.tracker)
        self.db: OnDemandDatabase | None = None
        self.doors: dict[str, DoorGeometry] = {}
        self._door_hist: dict[str, deque[DoorState]] = defaultdict(lambda: deque(maxlen=self.config.door_debounce))
        self._door_told: dict[str, str | None] = {}
        self._blocked_by_us: set[str] = set()
        self._blocked_told: set[str] = set()
        self._blocked_run: tuple[str | None, int] = (None, 0)
        self._looked: dict[str, int] = defaultdict(int)
        self._found: dict[str, int] = defaultdict(int)
        self._taken: set[str] = set()
        self._place: str | None = None
        self._nupd = 0
        if db is not None:
            self.set_database(db)

    # ------------------------------------------------------------------ the map
    def set_database(self, db: OnDemandDatabase) -> None:
        self.db = db
        places = {p.name: p for p in db.places}
        self.doors = {}
        for o in db.objects:
            if any(c.endswith("Door") or c == "Gate" for c in o.classes) and o.inside in places:
                g = door_geometry(o, places[o.inside])
                if g is not None:
                    self.doors[o.name] = g
                    self._door_told.setdefault(o.name, o.state)
        blocked = {p.name for p in db.places if p.blocked}
        self._blocked_told = {p for p in self._blocked_told if p in blocked} | blocked

    def _objects(self) -> tuple[ObjectInfo, ...]:
        return self.db.objects if self.db is not None else ()

    def _floor(self, place: str | None) -> float:
        for p in self.db.places if self.db is not None else ():
            if p.name == place and p.z is not None:
                return float(p.z)
        return 0.0

    def _update(self, changes: list[MapChange]) -> MapUpdate:
        self._nupd += 1
        self._apply_local(changes)
        return MapUpdate(changes=tuple(changes), source=f"perception:{self.robot}", request_id=f"{self.robot}-p{self._nupd}")

    def _apply_local(self, changes: list[MapChange]) -> None:
        """Keep the local copy of the map in step until the next set_database (avoids adding an object twice)."""
        if self.db is None:
            return
        objs = {o.name: o for o in self.db.objects}
        for ch in changes:
            if ch.kind is ChangeKind.OBJECT_ADDED:
                objs[ch.subject] = ObjectInfo(name=ch.subject, classes=(ch.object_class or "",), inside=ch.place,
                                              x=ch.x, y=ch.y, z=ch.z)
                self._taken.add(ch.subject)
            elif ch.kind is ChangeKind.OBJECT_MOVED and ch.subject in objs:
                objs[ch.subject] = dataclasses.replace(objs[ch.subject], x=ch.x, y=ch.y, z=ch.z,
                                                       inside=ch.place or objs[ch.subject].inside)
            elif ch.kind is ChangeKind.DOOR_STATE and ch.subject in objs:
                objs[ch.subject] = dataclasses.replace(objs[ch.subject], state=ch.state)
        self.db = dataclasses.replace(self.db, objects=tuple(objs.values()))

    # ------------------------------------------------------------------ frames
    def on_rgbd(self, frame: RgbdFrame) -> FrameResult:
        img, depth = decode_rgbd(frame)
        return self.process(frame, img, depth)

    def process(self, frame: RgbdFrame, img: np.ndarray, depth: np.ndarray) -> FrameResult:
        k = frame.intrinsics
        c2w = camera_to_world(frame.robot_pose, frame.mount)
        w2c = np.linalg.inv(c2w)
        place = frame.place or (place_of(self.db.places, frame.robot_pose.x, frame.robot_pose.y, frame.robot_pose.z)
                                if self.db is not None else None)
        updates: list[MapUpdate] = []
        if self._place is not None and place is not None and place != self._place:
            up = self.flush(keep_place=place)
            if up is not None:
                updates.append(up)
        self._place = place or self._place
        dets = self.detector.detect(img, k)
        meas = self._measure(dets, depth, k, c2w)
        self.tracker.step(meas)
        self._note_absent(meas, depth, k, w2c)
        doors = self._depth_doors(depth, k, w2c, c2w, frame.stamp, updates)
        blocked = self._blocked(depth, k, c2w, frame, place, updates)
        return FrameResult(objects=self.snapshot(frame.stamp, frame.seq), doors=tuple(doors), blocked=blocked,
                           updates=tuple(updates), detections=len(dets))

    def _measure(self, dets: list[Detection], depth: np.ndarray, k: CameraIntrinsics, c2w: np.ndarray) -> list[Measurement]:
        out = []
        for d in dets:
            e = estimate(self.config.method, depth, d, k)
            if e is None or e.point[2] > self.config.max_range:
                continue
            p = c2w @ np.array([*e.point, 1.0])
            out.append(Measurement(object_class=e.object_class, point=(float(p[0]), float(p[1]), float(p[2])),
                                   sigma=e.sigma))
        return out

    def _note_absent(self, meas: list[Measurement], depth: np.ndarray, k: CameraIntrinsics, w2c: np.ndarray) -> None:
        for o, cls in known_objects(self._objects()):
            zc = self._floor(o.inside) + BY_NAME[cls].size[2] / 2
            pc = w2c[:3, :3] @ np.array([o.x, o.y, zc]) + w2c[:3, 3]
            if not 0.8 < pc[2] < 4.5:
                continue
            u, v = k.fx * pc[0] / pc[2] + k.cx, k.fy * pc[1] / pc[2] + k.cy
            if not (30 <= u < k.width - 30 and 30 <= v < k.height - 30):
                continue
            m = float(depth[int(v), int(u)])
            if 0 < m < pc[2] - 0.5 - size_radius(cls):
                continue  # something nearer hides it
            self._looked[o.name] += 1
            gate = max(0.6, 1.5 * size_radius(cls))
            if any(mm.object_class == cls and math.hypot(mm.point[0] - o.x, mm.point[1] - o.y) < gate  # type: ignore[operator]
                   for mm in meas):
                self._found[o.name] += 1

    def absent(self) -> dict[str, int]:
        return {n: c for n, c in self._looked.items() if self._found.get(n, 0) == 0}

    def snapshot(self, stamp: float, seq: int) -> DetectedObjects:
        objs = []
        for t in self.tracker.tracks:
            x, y, z = t.position
            objs.append(DetectedObject(track=t.id, object_class=t.object_class, x=round(x, 3), y=round(y, 3),
                                       z=round(z, 3), sigma=round(t.sigma, 3), hits=t.hits,
                                       place=place_of(self.db.places, x, y, z) if self.db is not None else None))
        return DetectedObjects(robot=self.robot, stamp=stamp, seq=seq, objects=tuple(objs), place=self._place)

    # ------------------------------------------------------------------ identity
    def flush(self, keep_place: str | None = None) -> MapUpdate | None:
        """Reconcile confirmed tracks (except those inside `keep_place`, still being observed) with the map."""
        if self.db is None:
            return None
        views, done = [], []
        for t in self.tracker.tracks:
            x, y, z = t.position
            if t.hits < self.config.identity.min_hits:
                continue
            if keep_place is not None and place_of(self.db.places, x, y, z) == keep_place:
                continue
            views.append(TrackView(track=t.id, object_class=t.object_class, x=x, y=y, z=z, sigma=t.sigma, hits=t.hits))
            done.append(t)
        if not views:
            return None
        res = reconcile(views, self.db.objects, self.db.places, absent=self.absent(), taken=self._taken,
                        cfg=self.config.identity)
        self.tracker.remove(done)
        for name in res.names.values():
            self._looked.pop(name, None)
            self._found.pop(name, None)
        return self._update(list(res.changes)) if res.changes else None

    # ------------------------------------------------------------------ doors
    def _door_changes(self, r: DoorReading, updates: list[MapUpdate]) -> None:
        if r.state is DoorState.UNKNOWN:
            return
        hist = self._door_hist[r.door]
        hist.append(r.state)
        if len(hist) < self.config.door_debounce or len(set(hist)) != 1:
            return
        g = self.doors[r.door]
        automatic = "AutomaticDoor" in g.classes
        changes: list[MapChange] = []
        if self._door_told.get(r.door) != r.state.value or automatic:
            changes.append(MapChange(kind=ChangeKind.DOOR_STATE, subject=r.door, state=r.state,
                                     confidence=r.confidence))
        if automatic:  # an automatic door that stays shut in front of the robot blocks its doorway
            if r.state is DoorState.CLOSED and g.doorway not in self._blocked_told:
                changes.append(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject=g.doorway))
                self._blocked_told.add(g.doorway)
                self._blocked_by_us.add(g.doorway)
            elif r.state is DoorState.OPEN and g.doorway in self._blocked_by_us:
                changes.append(MapChange(kind=ChangeKind.PLACE_CLEARED, subject=g.doorway))
                self._blocked_by_us.discard(g.doorway)
                self._blocked_told.discard(g.doorway)
            elif self._door_told.get(r.door) == r.state.value:
                changes = [c for c in changes if c.kind is not ChangeKind.DOOR_STATE]
        self._door_told[r.door] = r.state.value
        if changes:
            updates.append(self._update(changes))

    def _report(self, r: DoorReading, stamp: float) -> DoorStateReport:
        return DoorStateReport(door=r.door, state=r.state, confidence=r.confidence, sensor=r.sensor, robot=self.robot,
                               stamp=stamp, reason=r.reason)

    def _depth_doors(self, depth: np.ndarray, k: CameraIntrinsics, w2c: np.ndarray, c2w: np.ndarray, stamp: float,
                     updates: list[MapUpdate]) -> list[DoorStateReport]:
        out = []
        cx, cy = c2w[0, 3], c2w[1, 3]
        for _name, g in sorted(self.doors.items()):
            if sensor_for(g.material, None) is not SensorKind.DEPTH:
                continue
            if math.hypot(g.cx - cx, g.cy - cy) > self.config.door_range or abs(g.z0 - self._floor(self._place)) > 1.5:
                continue
            r = depth_door_state(g, depth, k, w2c, max_range=self.config.door_range)
            if r.state is DoorState.UNKNOWN:
                continue
            self._door_changes(r, updates)
            out.append(self._report(r, stamp))
        return out

    def on_ultrasonic(self, scan: UltrasonicScan) -> FrameResult:
        updates: list[MapUpdate] = []
        out = []
        rp = scan.robot_pose
        for _name, g in sorted(self.doors.items()):
            if sensor_for(g.material, None) is not SensorKind.ULTRASONIC:
                continue
            if math.hypot(g.cx - rp.x, g.cy - rp.y) > 4.0 or abs(g.z0 - rp.z) > 1.5:
                continue
            r = ultrasonic_door_state(g, scan)
            self._door_changes(r, updates)
            out.append(self._report(r, scan.stamp))
        return FrameResult(doors=tuple(out), updates=tuple(updates))

    # ------------------------------------------------------------------ blocked places
    def _blocked(self, depth: np.ndarray, k: CameraIntrinsics, c2w: np.ndarray, frame: RgbdFrame, place: str | None,
                 updates: list[MapUpdate]) -> BlockedReport | None:
        if self.db is None:
            return None
        known = [(float(o.x or 0.0), float(o.y or 0.0), size_radius(cls) + 0.15) for o, cls in known_objects(self.db.objects)]
        way = dataclasses.replace(self.config.way, footprint=self.db.footprint or self.config.way.footprint)
        ob = find_obstruction(depth, k, c2w, frame.robot_pose, known=known, doors=self.doors.values(),
                              floor_z=self._floor(place), cfg=way)
        if ob is None:
            self._blocked_run = (None, 0)
            return None
        where = place_of(self.db.places, ob.x, ob.y, frame.robot_pose.z) or place or ""
        run = self._blocked_run[1] + 1 if self._blocked_run[0] == where else 1
        self._blocked_run = (where, run)
        if run >= self.config.blocked_frames and where and where != place and where not in self._blocked_told:
            updates.append(self._update([MapChange(kind=ChangeKind.PLACE_BLOCKED, subject=where)]))
            self._blocked_told.add(where)
        return BlockedReport(robot=self.robot, place=where, blocked=True, stamp=frame.stamp, x=round(ob.x, 3),
                             y=round(ob.y, 3), clearance=ob.clearance, points=ob.points,
                             reason=f"{ob.points} depth points on the way {ob.distance:.1f} m ahead, in {where or '?'}")
