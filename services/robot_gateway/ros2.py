"""A ROS 2 robot driver that speaks through Zenoh with no ROS installed (docs/ros2.md).

Navigation goals go out as `geometry_msgs/msg/PoseStamped` on `goal_pose` (what Nav2's
bt_navigator takes from RViz's "2D Goal Pose"); the robot's pose comes back from `amcl_pose`
(`geometry_msgs/msg/PoseWithCovarianceStamped`) or `odom` (`nav_msgs/msg/Odometry`). Payloads are
CDR as ROS serializes them (4-byte encapsulation header, then XCDR1 little-endian), made and read
with `rosbags`. Two key conventions:

* rmw_zenoh (`RMW_IMPLEMENTATION=rmw_zenoh_cpp`): `<domain>/<fully qualified name without the
  leading '/'>/<pkg>::msg::dds_::<Type>_/<RIHS01 type hash>` (Humble: `TypeHashNotSupported`),
  with a 33-byte attachment on every sample: int64 sequence number, int64 source timestamp (ns),
  then the 16-byte publisher GID as a length-prefixed sequence (`0x10`, 16 bytes).
* zenoh-bridge-ros2dds (a DDS robot behind the bridge): the name without the leading '/', prefixed
  by the bridge's `namespace` setting if it has one; no type, no hash, no attachment.

The encode/decode functions are pure. `Ros2Driver` is the thin bus part: it is handed an open
Zenoh session (it imports nothing of zenoh: the session is duck-typed), puts goals and keeps the
last pose it heard.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import math
import struct
import threading
import time
from collections.abc import Callable
from functools import cache
from typing import Any

from schemas.errors import ErrorCode, TosmError
from schemas.sensors import Pose

__all__ = ["Convention", "Ros2Config", "StampedPose", "Ros2Error", "dds_type_name", "type_hash", "topic_key",
           "encode_goal", "decode_pose", "encode_pose", "attachment", "parse_attachment", "gid_for",
           "Ros2Driver", "Ros2Robot", "Ros2Fleet", "build_fleet", "PASSIVE_ACTIONS", "POSE_STAMPED",
           "POSE_COV_STAMPED", "ODOMETRY"]

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POSE_COV_STAMPED = "geometry_msgs/msg/PoseWithCovarianceStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
_NO_HASH = "TypeHashNotSupported"  # what rmw_zenoh on Humble writes instead of a hash
_DISTROS = ("humble", "iron", "jazzy", "kilted")


class Ros2Error(TosmError, ValueError):
    code = ErrorCode.BAD_REQUEST


class Convention(enum.StrEnum):
    RMW_ZENOH = "rmw_zenoh"
    BRIDGE = "zenoh-bridge-ros2dds"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Ros2Config:
    convention: Convention = Convention.RMW_ZENOH
    domain: int = 0  # ROS_DOMAIN_ID (rmw_zenoh only)
    namespace: str = ""  # the robot's ROS namespace, e.g. "/robot1"
    bridge_namespace: str = ""  # zenoh-bridge-ros2dds `namespace` option
    distro: str = "jazzy"
    goal_topic: str = "goal_pose"
    pose_topic: str = "amcl_pose"
    pose_type: str = POSE_COV_STAMPED  # or ODOMETRY with pose_topic "odom"
    frame_id: str = "map"

    def __post_init__(self) -> None:
        if self.distro not in _DISTROS:
            raise Ros2Error(f"ROS 2 distro {self.distro!r} is not supported; use one of {', '.join(_DISTROS)}")
        if self.pose_type not in (POSE_COV_STAMPED, ODOMETRY, POSE_STAMPED):
            raise Ros2Error(f"pose type {self.pose_type!r}: use {POSE_COV_STAMPED}, {ODOMETRY} or {POSE_STAMPED}")
        if self.domain < 0 or self.domain > 232:
            raise Ros2Error(f"ROS_DOMAIN_ID {self.domain} is outside 0..232")


@dataclasses.dataclass(frozen=True, kw_only=True)
class StampedPose:
    """A ROS pose message's content: the one Pose (yaw counter-clockwise from +x) and its header."""

    pose: Pose
    frame_id: str = ""
    stamp_ns: int = 0

    @property
    def x(self) -> float:
        return self.pose.x

    @property
    def y(self) -> float:
        return self.pose.y

    @property
    def z(self) -> float:
        return self.pose.z

    @property
    def yaw(self) -> float:
        return self.pose.yaw


@cache
def _store(distro: str) -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore({"humble": Stores.ROS2_HUMBLE, "iron": Stores.ROS2_IRON, "jazzy": Stores.ROS2_JAZZY,
                          "kilted": Stores.ROS2_KILTED}[distro])


def dds_type_name(typename: str) -> str:
    """`geometry_msgs/msg/PoseStamped` -> `geometry_msgs::msg::dds_::PoseStamped_`."""
    parts = typename.split("/")
    if len(parts) != 3 or not all(parts):
        raise Ros2Error(f"not a ROS 2 type name (pkg/msg/Type): {typename!r}")
    pkg, kind, name = parts
    return f"{pkg}::{kind}::dds_::{name}_"


def type_hash(typename: str, distro: str = "jazzy") -> str:
    if distro == "humble":
        return _NO_HASH
    return str(_store(distro).hash_rihs01(typename))


def _fqn(topic: str, namespace: str) -> str:
    if topic.startswith("/"):
        return topic.strip("/")
    return "/".join(x for x in (namespace.strip("/"), topic.strip("/")) if x)


def topic_key(topic: str, typename: str, cfg: Ros2Config) -> str:
    """The Zenoh key a topic's samples travel on under the configured convention."""
    name = _fqn(topic, cfg.namespace)
    if cfg.convention is Convention.BRIDGE:
        return "/".join(x for x in (cfg.bridge_namespace.strip("/"), name) if x)
    return f"{cfg.domain}/{name}/{dds_type_name(typename)}/{type_hash(typename, cfg.distro)}"


def _subscription_key(topic: str, cfg: Ros2Config) -> str:
    if cfg.convention is Convention.BRIDGE:
        return topic_key(topic, cfg.pose_type, cfg)
    return f"{cfg.domain}/{_fqn(topic, cfg.namespace)}/*/*"  # any type, any hash: decoded by the type chunk


def _quat(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def _yaw(q: Any) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _header(store: Any, frame_id: str, stamp_ns: int) -> Any:
    t = store.types
    return t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000,
                                                                         nanosec=stamp_ns % 1_000_000_000),
                                    frame_id=frame_id)


def _pose(store: Any, x: float, y: float, z: float, yaw: float) -> Any:
    t = store.types
    qx, qy, qz, qw = _quat(yaw)
    return t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z)),
                                       orientation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))


def encode_goal(x: float, y: float, yaw: float, frame_id: str = "map", stamp_ns: int = 0,
                distro: str = "jazzy") -> bytes:
    """A PoseStamped goal as CDR (76 bytes for frame "map")."""
    store = _store(distro)
    msg = store.types[POSE_STAMPED](header=_header(store, frame_id, stamp_ns), pose=_pose(store, x, y, 0.0, yaw))
    return bytes(store.serialize_cdr(msg, POSE_STAMPED))


def encode_pose(pose: StampedPose, typename: str = POSE_COV_STAMPED, distro: str = "jazzy",
                covariance: tuple[float, ...] = (0.0,) * 36) -> bytes:
    """What a robot publishes (for simulators and tests): PoseWithCovarianceStamped, Odometry or PoseStamped."""
    import numpy as np

    store, t = _store(distro), _store(distro).types
    hdr, p = _header(store, pose.frame_id, pose.stamp_ns), _pose(store, pose.x, pose.y, pose.z, pose.yaw)
    cov = np.array(covariance, dtype=np.float64)
    if typename == POSE_STAMPED:
        msg = t[POSE_STAMPED](header=hdr, pose=p)
    elif typename == POSE_COV_STAMPED:
        msg = t[typename](header=hdr, pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=cov))
    elif typename == ODOMETRY:
        vec = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](linear=vec(x=0.0, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36))
        msg = t[typename](header=hdr, child_frame_id="base_link",
                          pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=cov), twist=twist)
    else:
        raise Ros2Error(f"cannot encode a pose as {typename!r}")
    return bytes(store.serialize_cdr(msg, typename))


def decode_pose(data: bytes, typename: str, distro: str = "jazzy") -> StampedPose:
    """A pose from PoseWithCovarianceStamped, Odometry or PoseStamped CDR; Ros2Error if it is not one."""
    if typename not in (POSE_COV_STAMPED, ODOMETRY, POSE_STAMPED):
        raise Ros2Error(f"{typename!r} carries no pose this driver reads")
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise Ros2Error(f"not CDR: the encapsulation header is {bytes(data[:4]).hex() or 'missing'}")
    try:
        msg = _store(distro).deserialize_cdr(bytes(data), typename)
    except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds; translate at the boundary
        raise Ros2Error(f"{typename}: cannot decode {len(data)} bytes of CDR ({type(exc).__name__}: {exc})") from None
    pose = msg.pose if typename == POSE_STAMPED else msg.pose.pose
    stamp = msg.header.stamp
    return StampedPose(pose=Pose(x=float(pose.position.x), y=float(pose.position.y), z=float(pose.position.z),
                                 yaw=_yaw(pose.orientation)),
                       frame_id=str(msg.header.frame_id), stamp_ns=int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))


def gid_for(name: str) -> bytes:
    """A stable 16-byte publisher GID. rmw_zenoh derives its own from a hash of the entity's
    liveliness key; subscribers only compare GIDs, so any stable 16 bytes serve."""
    return hashlib.blake2b(name.encode(), digest_size=16).digest()


def attachment(sequence: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """rmw_zenoh's per-sample attachment in the Zenoh serializer's format (33 bytes)."""
    if len(gid) != 16:
        raise Ros2Error(f"a GID has 16 bytes, not {len(gid)}")
    return struct.pack("<qqB", sequence, source_timestamp_ns, 16) + gid


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    if len(data) != 33 or data[16] != 16:
        raise Ros2Error(f"not an rmw_zenoh attachment ({len(data)} bytes)")
    seq, ts = struct.unpack_from("<qq", data)
    return seq, ts, bytes(data[17:])


def _type_of_key(key: str) -> str | None:
    """`0/amcl_pose/geometry_msgs::msg::dds_::PoseWithCovarianceStamped_/RIHS01_...` -> the ROS type."""
    for chunk in key.split("/"):
        if "::dds_::" in chunk:
            pkg, kind, _dds, name = chunk.split("::")
            return f"{pkg}/{kind}/{name.rstrip('_')}"
    return None


class Ros2Driver:
    """Sends navigation goals to a ROS 2 robot and tracks its pose, over an open Zenoh session.

    `with Ros2Driver(session, Ros2Config(namespace="/robot1")) as d: d.send_goal(3.0, 4.0, 0.0)`.
    """

    def __init__(self, session: Any, cfg: Ros2Config = Ros2Config(), *, node: str = "tosmnav_gateway",
                 clock: Callable[[], int] = time.time_ns) -> None:
        self.session = session
        self.cfg = cfg
        self.clock = clock
        self.gid = gid_for(f"{cfg.namespace}/{node}/{cfg.goal_topic}")
        self._seq = 0
        self._pose: StampedPose | None = None
        self._lock = threading.Lock()
        self._sub: Any = None
        self.errors = 0  # samples on the pose key that did not decode
        self.goal_key = topic_key(cfg.goal_topic, POSE_STAMPED, cfg)
        self.on_pose: Callable[[StampedPose], None] | None = None  # called on the Zenoh thread

    def start(self) -> Ros2Driver:
        self._sub = self.session.declare_subscriber(_subscription_key(self.cfg.pose_topic, self.cfg), self._on_pose)
        return self

    def __enter__(self) -> Ros2Driver:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None

    def _on_pose(self, sample: Any) -> None:
        typename = _type_of_key(str(sample.key_expr)) or self.cfg.pose_type
        try:
            pose = decode_pose(sample.payload.to_bytes(), typename, self.cfg.distro)
        except Ros2Error:
            self.errors += 1
            return
        with self._lock:
            self._pose = pose
        if self.on_pose is not None:
            self.on_pose(pose)

    def send_goal(self, x: float, y: float, yaw: float, frame: str | None = None) -> str:
        """Publish a goal pose; returns the key it went out on."""
        now = self.clock()
        data = encode_goal(x, y, yaw, frame or self.cfg.frame_id, now, self.cfg.distro)
        with self._lock:
            self._seq += 1
            seq = self._seq
        kwargs: dict[str, Any] = {"encoding": "application/cdr"}
        if self.cfg.convention is Convention.RMW_ZENOH:
            kwargs["attachment"] = attachment(seq, now, self.gid)
        self.session.put(self.goal_key, data, **kwargs)
        return self.goal_key

    def pose(self) -> StampedPose | None:
        """The last pose the robot published, or None before the first."""
        with self._lock:
            return self._pose


# ------------------------------------------------------------------------------ the gateway driver

# Actions with no standard ROS 2 interface (Nav2 moves; doors, elevator buttons and hand-overs are
# robot-specific). The driver reports them done without actuating, and says so in the result.
PASSIVE_ACTIONS = frozenset({"check_door", "wait_until_opened", "call_elevator", "push_button", "select_floor",
                             "wait_until_arrived", "get_stuff", "give_stuff", "rotate", "detect_people", "look"})


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Spot:
    x: float
    y: float
    z: float
    floor: int | None
    boundary: tuple[tuple[float, float], ...]
    leaf: bool


class Ros2Robot:
    """The gateway's `Driver` for one ROS 2 robot: moving actions become Nav2 goals at the target
    place's position, and end when the reported pose comes within `tolerance` metres of it (or
    fail with TIMEOUT after distance / velocity x `slowness` + `slack` seconds)."""

    name = "ros2"

    def __init__(self, robot: str, link: Ros2Driver, db: Any, *, tolerance: float = 0.5, slowness: float = 3.0,
                 slack: float = 10.0, monotonic: Callable[[], float] = time.monotonic) -> None:
        self.robot = robot
        self.link = link
        self.velocity = float(db.velocity or 0.5)
        self.tolerance, self.slowness, self.slack = tolerance, slowness, slack
        self.monotonic = monotonic
        self.t0 = monotonic()
        self.spots = {p.name: _Spot(x=p.x, y=p.y, z=p.z or 0.0, floor=p.floor, boundary=p.boundary,
                            leaf=p.is_leaf)
                      for p in db.places if p.x is not None and p.y is not None}
        self.connections = tuple(db.connections)
        self._place = db.located_at or ""
        self._cancel = threading.Event()
        self._moved = threading.Condition()
        link.on_pose = self._on_pose

    def _on_pose(self, _pose: StampedPose) -> None:
        with self._moved:
            self._moved.notify_all()

    def cancel(self) -> None:
        self._cancel.set()
        self._on_pose(StampedPose(pose=Pose(x=0.0, y=0.0)))

    def clear_cancel(self) -> None:
        self._cancel.clear()

    def _where(self, pose: StampedPose | None) -> str:
        from services.domain.geometry import contains

        if pose is None:
            return self._place
        here = self.spots.get(self._place)
        if here is not None and here.boundary and contains(here.boundary, pose.x, pose.y):
            return self._place
        floor = here.floor if here is not None else None
        for name, s in self.spots.items():  # the leaf place on this floor that holds the pose
            if s.leaf and s.boundary and (floor is None or s.floor == floor) and contains(s.boundary, pose.x, pose.y):
                return name
        return self._place

    def state(self) -> Any:
        from schemas.robot import RobotState

        pose = self.link.pose()
        spot = self.spots.get(self._place)
        return RobotState(robot=self.robot, x=pose.x if pose else (spot.x if spot else 0.0),
                          y=pose.y if pose else (spot.y if spot else 0.0), z=spot.z if spot else 0.0,
                          yaw=pose.yaw if pose else 0.0, place=self._where(pose),
                          floor=spot.floor if spot else None, sim_time=round(self.monotonic() - self.t0, 3),
                          driver=self.name)

    def _target(self, action: Any) -> str | None:
        if action.name in ("move_to", "enter_elevator", "leave_elevator") and action.args:
            return str(action.args[0])
        if action.name == "find_elevator" and action.args:  # the elevator's doorway on this floor
            ev = action.args[0]
            here = self.spots[self._place].floor if self._place in self.spots else None
            doors = sorted(a if b == ev else b for a, b in self.connections if ev in (a, b))
            return next((d for d in doors if d in self.spots and self.spots[d].floor == here), ev)
        return None

    def execute(self, action: Any, on_progress: Any = None) -> Any:
        from schemas.robot import ActionResult, ActionStatus, FailureReason

        from .errors import UnknownAction

        started = round(self.monotonic() - self.t0, 3)

        def result(**kw: Any) -> Any:
            return ActionResult(action=action.name, args=tuple(action.args), started=started,
                                ended=round(self.monotonic() - self.t0, 3), place=self._where(self.link.pose()), **kw)

        if self._cancel.is_set():
            return result(status=ActionStatus.FAILED, reason=FailureReason.CANCELLED, message="cancelled")
        if action.name in PASSIVE_ACTIONS:
            return result(message=f"{action.name}: not actuated (no standard ROS 2 interface); assumed done")
        target = self._target(action)
        if target is None:
            raise UnknownAction(f"the ROS 2 driver does not know the action {action.name!r}")
        spot = self.spots.get(target)
        if spot is None:
            return result(status=ActionStatus.FAILED, reason=FailureReason.TIMEOUT, subject=target,
                          message=f"{target} has no position in the map; no goal sent")
        pose = self.link.pose()
        dist = math.hypot(spot.x - pose.x, spot.y - pose.y) if pose else 0.0
        yaw = math.atan2(spot.y - pose.y, spot.x - pose.x) if pose and dist > 1e-6 else (pose.yaw if pose else 0.0)
        self.link.send_goal(spot.x, spot.y, yaw)
        deadline = self.monotonic() + dist / max(self.velocity, 1e-3) * self.slowness + self.slack
        with self._moved:
            while True:
                pose = self.link.pose()
                if pose is not None and math.hypot(spot.x - pose.x, spot.y - pose.y) <= self.tolerance:
                    break
                if self._cancel.is_set():
                    return result(status=ActionStatus.FAILED, reason=FailureReason.CANCELLED, subject=target,
                                  message="cancelled")
                left = deadline - self.monotonic()
                if left <= 0:
                    return result(status=ActionStatus.FAILED, reason=FailureReason.TIMEOUT, subject=target,
                                  message=f"no pose within {self.tolerance} m of {target} in time")
                self._moved.wait(left)
                if on_progress is not None and self.link.pose() is not None:
                    on_progress(self.state())
        self._place = target
        return result()


@dataclasses.dataclass
class Ros2Fleet:
    drivers: dict[str, Ros2Robot]

    def world_event(self, event: Any) -> Any:
        from schemas.robot import WorldAck

        return WorldAck(applied=False, reason=f"{event.kind.value}: the world of a ROS 2 robot is the real one; "
                                              "world events apply to the simulator only")

    def place_robot(self, robot: str, place: str) -> str:
        return f"cannot place {robot}: a ROS 2 robot is where it is (set its initial pose in ROS)"

    def close(self) -> None:
        for d in self.drivers.values():
            d.link.close()


def build_fleet(*, databases: Any, session: Any, configs: Any = None, **options: Any) -> Ros2Fleet:
    """The `ros2` entry of `driver.DRIVERS`: one Ros2Robot per database, over `session`.

    `configs` maps a robot to its Ros2Config (default: namespace "/<robot>", rmw_zenoh, domain 0);
    other options (tolerance, slowness, slack, monotonic) go to every Ros2Robot."""
    configs = dict(configs or {})
    drivers = {}
    for db in databases:
        cfg = configs.get(db.robot) or Ros2Config(namespace=f"/{db.robot}")
        drivers[db.robot] = Ros2Robot(db.robot, Ros2Driver(session, cfg).start(), db,
                                      **{k: v for k, v in options.items()
                                         if k in ("tolerance", "slowness", "slack", "monotonic")})
    return Ros2Fleet(drivers)
