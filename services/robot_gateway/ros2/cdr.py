"""CDR of the ROS 2 messages the driver speaks, made and read with rosbags (no ROS installed).

rosbags carries every message of each distribution; what it lacks is defined here from the
interface files with its typesys: Nav2's NavigateToPose action (goal, result, feedback and the
action's services and feedback message, as rosidl generates them), action_msgs' CancelGoal
service, and Open-RMF's door and lift messages. `type_hash` gives RIHS01 (REP 2016) for messages
and for services (their request/response/event description), checked against rmw_zenoh's
published AddTwoInts key. Payloads are a 4-byte encapsulation header then XCDR1 little-endian.
"""

from __future__ import annotations

import hashlib
import json
import math
from functools import cache
from typing import Any

from .config import ODOMETRY, POSE_COV_STAMPED, POSE_STAMPED, Ros2Error

__all__ = ["store", "type_hash", "encode", "decode", "quat", "yaw_of", "header", "pose_msg", "NAV", "SEND_GOAL",
           "GET_RESULT", "CANCEL_GOAL", "FEEDBACK_MSG", "STATUS_ARRAY", "DOOR_REQUEST", "DOOR_STATE",
           "LIFT_REQUEST", "LIFT_STATE"]

NAV = "nav2_msgs/action/NavigateToPose"
SEND_GOAL = f"{NAV}_SendGoal"
GET_RESULT = f"{NAV}_GetResult"
FEEDBACK_MSG = f"{NAV}_FeedbackMessage"
CANCEL_GOAL = "action_msgs/srv/CancelGoal"
STATUS_ARRAY = "action_msgs/msg/GoalStatusArray"
DOOR_REQUEST = "rmf_door_msgs/msg/DoorRequest"
DOOR_STATE = "rmf_door_msgs/msg/DoorState"
LIFT_REQUEST = "rmf_lift_msgs/msg/LiftRequest"
LIFT_STATE = "rmf_lift_msgs/msg/LiftState"

_EVENT = "service_msgs/ServiceEventInfo info\n{t}_Request[<=1] request\n{t}_Response[<=1] response\n"
_SERVICE = "{t}_Request request_message\n{t}_Response response_message\n{t}_Event event_message\n"
_UUID = "unique_identifier_msgs/UUID goal_id\n"

# nav2_msgs/action/NavigateToPose.action (Iron, Jazzy, Kilted; Humble's result is std_msgs/Empty)
_NAV_GOAL = "geometry_msgs/PoseStamped pose\nstring behavior_tree\n"
_NAV_RESULT = {"humble": "std_msgs/Empty result\n", "other": "uint16 error_code\nstring error_msg\n"}
_NAV_FEEDBACK = ("geometry_msgs/PoseStamped current_pose\nbuiltin_interfaces/Duration navigation_time\n"
                 "builtin_interfaces/Duration estimated_time_remaining\nint16 number_of_recoveries\n"
                 "float32 distance_remaining\n")
# rmf_door_msgs and rmf_lift_msgs (open-rmf/rmf_internal_msgs); constants are in rmf.py
_RMF = {
    "rmf_door_msgs/msg/DoorMode": "uint32 value\n",
    DOOR_REQUEST: "builtin_interfaces/Time request_time\nstring requester_id\nstring door_name\n"
                  "rmf_door_msgs/DoorMode requested_mode\n",
    DOOR_STATE: "builtin_interfaces/Time door_time\nstring door_name\nrmf_door_msgs/DoorMode current_mode\n",
    LIFT_REQUEST: "string lift_name\nbuiltin_interfaces/Time request_time\nstring session_id\nuint8 request_type\n"
                  "string destination_floor\nuint8 door_state\n",
    LIFT_STATE: "builtin_interfaces/Time lift_time\nstring lift_name\nstring[] available_floors\n"
                "string current_floor\nstring destination_floor\nuint8 door_state\nuint8 motion_state\n"
                "uint8[] available_modes\nuint8 current_mode\nstring session_id\n",
}


def _definitions(distro: str) -> dict[str, str]:
    defs = {
        f"{NAV}_Goal": _NAV_GOAL,
        f"{NAV}_Result": _NAV_RESULT["humble" if distro == "humble" else "other"],
        f"{NAV}_Feedback": _NAV_FEEDBACK,
        f"{SEND_GOAL}_Request": _UUID + f"{NAV}_Goal goal\n",
        f"{SEND_GOAL}_Response": "bool accepted\nbuiltin_interfaces/Time stamp\n",
        f"{GET_RESULT}_Request": _UUID,
        f"{GET_RESULT}_Response": f"int8 status\n{NAV}_Result result\n",
        FEEDBACK_MSG: _UUID + f"{NAV}_Feedback feedback\n",
        f"{CANCEL_GOAL}_Request": "action_msgs/GoalInfo goal_info\n",
        f"{CANCEL_GOAL}_Response": "int8 return_code\naction_msgs/GoalInfo[] goals_canceling\n",
        **_RMF,
    }
    if distro != "humble":  # services have type hashes (and event messages) from Iron on
        for srv in (SEND_GOAL, GET_RESULT, CANCEL_GOAL):
            defs[f"{srv}_Event"] = _EVENT.format(t=srv)
            defs[srv] = _SERVICE.format(t=srv)
    return defs


def _rename(obj: Any) -> Any:
    """rosbags files every type under <pkg>/msg/; ours live under srv/ and action/."""
    if isinstance(obj, str):
        return obj.replace("/srv/msg/", "/srv/").replace("/action/msg/", "/action/")
    if isinstance(obj, (list, tuple)):
        return type(obj)(_rename(x) for x in obj)
    return obj


@cache
def store(distro: str) -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore({"humble": Stores.ROS2_HUMBLE, "iron": Stores.ROS2_IRON, "jazzy": Stores.ROS2_JAZZY,
                        "kilted": Stores.ROS2_KILTED}[distro])
    types: dict[str, Any] = {}
    for name, text in _definitions(distro).items():
        types.update({_rename(k): _rename(v) for k, v in get_types_from_msg(text, name).items()})
    ts.register(types)
    return ts


_TID = {"int8": 2, "uint8": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7, "int64": 8, "uint64": 9,
        "float32": 10, "float64": 11, "float128": 12, "char": 3, "bool": 15, "byte": 16, "string": 17}


@cache
def _rihs01(distro: str, typename: str) -> str:
    """REP 2016's hash over the type description. As rosidl does, `char` counts as uint8 (the .msg
    to .idl conversion maps it so), which matters for services: their event message holds
    service_msgs/ServiceEventInfo's `char[16] client_gid`."""
    from rosbags.interfaces import Nodetype

    defs = store(distro).fielddefs
    structs: dict[str, Any] = {}

    def field(name: str, desc: Any) -> dict[str, Any]:
        inc = cap = scap = 0
        sub = ""
        if desc[0] == Nodetype.ARRAY:
            inc, cap, (kind, rest) = 48, desc[1][1], desc[1][0]
        elif desc[0] == Nodetype.SEQUENCE:
            inc, cap = (96, desc[1][1]) if desc[1][1] else (144, 0)
            kind, rest = desc[1][0]
        else:
            kind, rest = desc
        if kind == Nodetype.NAME:
            tid, sub = inc + 1, rest
            struct(sub)
        elif rest[0] == "string" and rest[1]:
            tid, scap = inc + 21, rest[1]
        else:
            tid = inc + _TID[rest[0]]
        return {"name": name, "type": {"type_id": tid, "capacity": cap, "string_capacity": scap,
                                       "nested_type_name": sub}}

    def struct(name: str) -> dict[str, Any]:
        if name not in structs:
            fields = defs[name][1] or [("structure_needs_at_least_one_member", (Nodetype.BASE, ("uint8", 0)))]
            structs[name] = {"type_name": name, "fields": [field(n, d) for n, d in fields]}
        return structs[name]

    top = struct(typename)
    doc = {"type_description": top, "referenced_type_descriptions": [v for k, v in sorted(structs.items())
                                                                    if k != typename]}
    return "RIHS01_" + hashlib.sha256(json.dumps(doc).encode()).hexdigest()


def type_hash(typename: str, distro: str = "jazzy") -> str:
    """RIHS01 of a message or service type; Humble's rmw_zenoh writes `TypeHashNotSupported`."""
    if distro == "humble":
        return "TypeHashNotSupported"
    if typename not in store(distro).fielddefs:
        raise Ros2Error(f"unknown ROS 2 type {typename!r}")
    return _rihs01(distro, typename)


def encode(msg: Any, typename: str, distro: str = "jazzy") -> bytes:
    return bytes(store(distro).serialize_cdr(msg, typename))


def decode(data: bytes, typename: str, distro: str = "jazzy") -> Any:
    """A message from CDR; Ros2Error (not rosbags' several kinds) if the bytes are not one."""
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise Ros2Error(f"not CDR: the encapsulation header is {bytes(data[:4]).hex() or 'missing'}")
    try:
        return store(distro).deserialize_cdr(bytes(data), typename)
    except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds; translate at the boundary
        raise Ros2Error(f"{typename}: cannot decode {len(data)} bytes of CDR ({type(exc).__name__}: {exc})") from None


def quat(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def yaw_of(q: Any) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def stamp(distro: str, ns: int) -> Any:
    return store(distro).types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header(distro: str, frame_id: str, stamp_ns: int) -> Any:
    return store(distro).types["std_msgs/msg/Header"](stamp=stamp(distro, stamp_ns), frame_id=frame_id)


def pose_msg(distro: str, x: float, y: float, z: float, yaw: float) -> Any:
    t = store(distro).types
    qx, qy, qz, qw = quat(yaw)
    return t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z)),
                                       orientation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))


def pose_stamped(distro: str, x: float, y: float, yaw: float, frame_id: str, stamp_ns: int) -> Any:
    return store(distro).types[POSE_STAMPED](header=header(distro, frame_id, stamp_ns),
                                             pose=pose_msg(distro, x, y, 0.0, yaw))


POSE_TYPES = (POSE_COV_STAMPED, ODOMETRY, POSE_STAMPED)
