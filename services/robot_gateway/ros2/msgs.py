"""Paired encode/decode functions for every ROS 2 message the driver sends or reads (pure).

Our values on one side (StampedPose, GoalId bytes, plain numbers and names), CDR on the other;
the tests run them as round trips and against golden bytes.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from schemas.sensors import Pose

from . import cdr
from .cdr import (
    CANCEL_GOAL,
    DOOR_REQUEST,
    DOOR_STATE,
    FEEDBACK_MSG,
    GET_RESULT,
    LIFT_REQUEST,
    LIFT_STATE,
    NAV,
    SEND_GOAL,
    STATUS_ARRAY,
)
from .config import ODOMETRY, POSE_COV_STAMPED, POSE_STAMPED, Ros2Error

__all__ = ["StampedPose", "Feedback", "DoorStateMsg", "LiftStateMsg", "encode_goal", "encode_pose", "decode_pose",
           "encode_send_goal", "decode_send_goal", "encode_send_goal_reply", "decode_send_goal_reply",
           "encode_get_result", "decode_get_result", "encode_result_reply", "decode_result_reply", "encode_cancel",
           "decode_cancel", "encode_cancel_reply", "decode_cancel_reply", "encode_feedback", "decode_feedback",
           "encode_status", "decode_status", "encode_door_request", "decode_door_request", "encode_door_state",
           "decode_door_state", "encode_lift_request", "decode_lift_request", "encode_lift_state",
           "decode_lift_state"]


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


@dataclasses.dataclass(frozen=True, kw_only=True)
class Feedback:
    """NavigateToPose feedback: where Nav2 has the robot and what it thinks is left."""

    goal_id: bytes
    pose: StampedPose
    distance_remaining: float
    eta_s: float
    recoveries: int
    navigation_s: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class DoorStateMsg:
    door: str
    mode: int
    stamp_ns: int = 0


@dataclasses.dataclass(frozen=True, kw_only=True)
class LiftStateMsg:
    lift: str
    current_floor: str
    destination_floor: str
    door_state: int
    motion_state: int
    session_id: str
    available_floors: tuple[str, ...] = ()
    current_mode: int = 2
    stamp_ns: int = 0


def _t(distro: str) -> Any:
    return cdr.store(distro).types


def _ns(t: Any) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def _uuid(distro: str, goal_id: bytes) -> Any:
    if len(goal_id) != 16:
        raise Ros2Error(f"a goal id is 16 bytes, not {len(goal_id)}")
    return _t(distro)["unique_identifier_msgs/msg/UUID"](uuid=np.frombuffer(goal_id, dtype=np.uint8).copy())


def _dur(distro: str, s: float) -> Any:
    ns = int(round(s * 1e9))
    return _t(distro)["builtin_interfaces/msg/Duration"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _sp(p: Any) -> StampedPose:
    """A PoseStamped message as a StampedPose."""
    return StampedPose(pose=Pose(x=float(p.pose.position.x), y=float(p.pose.position.y),
                                 z=float(p.pose.position.z), yaw=cdr.yaw_of(p.pose.orientation)),
                       frame_id=str(p.header.frame_id), stamp_ns=_ns(p.header.stamp))


# ------------------------------------------------------------------------------------------ poses

def encode_goal(x: float, y: float, yaw: float, frame_id: str = "map", stamp_ns: int = 0,
                distro: str = "jazzy") -> bytes:
    """A PoseStamped goal as CDR (76 bytes for frame "map")."""
    return cdr.encode(cdr.pose_stamped(distro, x, y, yaw, frame_id, stamp_ns), POSE_STAMPED, distro)


def encode_pose(pose: StampedPose, typename: str = POSE_COV_STAMPED, distro: str = "jazzy",
                covariance: tuple[float, ...] = (0.0,) * 36) -> bytes:
    """What a robot publishes: PoseWithCovarianceStamped, Odometry or PoseStamped."""
    t = _t(distro)
    hdr, p = cdr.header(distro, pose.frame_id, pose.stamp_ns), cdr.pose_msg(distro, pose.x, pose.y, pose.z, pose.yaw)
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
    return cdr.encode(msg, typename, distro)


def decode_pose(data: bytes, typename: str, distro: str = "jazzy") -> StampedPose:
    """A pose from PoseWithCovarianceStamped, Odometry or PoseStamped CDR; Ros2Error if it is not one."""
    if typename not in cdr.POSE_TYPES:
        raise Ros2Error(f"{typename!r} carries no pose this driver reads")
    msg = cdr.decode(data, typename, distro)
    if typename == POSE_STAMPED:
        return _sp(msg)
    return _sp(type("P", (), {"pose": msg.pose.pose, "header": msg.header})())


# ------------------------------------------------------------------------ NavigateToPose action

def encode_send_goal(goal_id: bytes, x: float, y: float, yaw: float, frame_id: str, stamp_ns: int,
                     distro: str = "jazzy") -> bytes:
    t = _t(distro)
    goal = t[f"{NAV}_Goal"](pose=cdr.pose_stamped(distro, x, y, yaw, frame_id, stamp_ns), behavior_tree="")
    return cdr.encode(t[f"{SEND_GOAL}_Request"](goal_id=_uuid(distro, goal_id), goal=goal), f"{SEND_GOAL}_Request",
                      distro)


def decode_send_goal(data: bytes, distro: str = "jazzy") -> tuple[bytes, StampedPose]:
    m = cdr.decode(data, f"{SEND_GOAL}_Request", distro)
    return bytes(m.goal_id.uuid), _sp(m.goal.pose)


def encode_send_goal_reply(accepted: bool, stamp_ns: int, distro: str = "jazzy") -> bytes:
    return cdr.encode(_t(distro)[f"{SEND_GOAL}_Response"](accepted=accepted, stamp=cdr.stamp(distro, stamp_ns)),
                      f"{SEND_GOAL}_Response", distro)


def decode_send_goal_reply(data: bytes, distro: str = "jazzy") -> bool:
    return bool(cdr.decode(data, f"{SEND_GOAL}_Response", distro).accepted)


def encode_get_result(goal_id: bytes, distro: str = "jazzy") -> bytes:
    return cdr.encode(_t(distro)[f"{GET_RESULT}_Request"](goal_id=_uuid(distro, goal_id)), f"{GET_RESULT}_Request",
                      distro)


def decode_get_result(data: bytes, distro: str = "jazzy") -> bytes:
    return bytes(cdr.decode(data, f"{GET_RESULT}_Request", distro).goal_id.uuid)


def encode_result_reply(status: int, error_code: int = 0, error_msg: str = "", distro: str = "jazzy") -> bytes:
    t = _t(distro)
    result = (t[f"{NAV}_Result"](result=t["std_msgs/msg/Empty"]()) if distro == "humble"
              else t[f"{NAV}_Result"](error_code=error_code, error_msg=error_msg))
    return cdr.encode(t[f"{GET_RESULT}_Response"](status=status, result=result), f"{GET_RESULT}_Response", distro)


def decode_result_reply(data: bytes, distro: str = "jazzy") -> tuple[int, int, str]:
    """(GoalStatus status, Nav2 error code, error message)."""
    m = cdr.decode(data, f"{GET_RESULT}_Response", distro)
    if distro == "humble":
        return int(m.status), 0, ""
    return int(m.status), int(m.result.error_code), str(m.result.error_msg)


def _goal_info(distro: str, goal_id: bytes, stamp_ns: int) -> Any:
    return _t(distro)["action_msgs/msg/GoalInfo"](goal_id=_uuid(distro, goal_id), stamp=cdr.stamp(distro, stamp_ns))


def encode_cancel(goal_id: bytes, stamp_ns: int = 0, distro: str = "jazzy") -> bytes:
    """Cancel one goal (a zero id and stamp 0 would cancel all: not what we send)."""
    return cdr.encode(_t(distro)[f"{CANCEL_GOAL}_Request"](goal_info=_goal_info(distro, goal_id, stamp_ns)),
                      f"{CANCEL_GOAL}_Request", distro)


def decode_cancel(data: bytes, distro: str = "jazzy") -> bytes:
    return bytes(cdr.decode(data, f"{CANCEL_GOAL}_Request", distro).goal_info.goal_id.uuid)


def encode_cancel_reply(return_code: int, goals: tuple[bytes, ...], stamp_ns: int = 0, distro: str = "jazzy") -> bytes:
    return cdr.encode(_t(distro)[f"{CANCEL_GOAL}_Response"](
        return_code=return_code, goals_canceling=[_goal_info(distro, g, stamp_ns) for g in goals]),
        f"{CANCEL_GOAL}_Response", distro)


def decode_cancel_reply(data: bytes, distro: str = "jazzy") -> tuple[int, tuple[bytes, ...]]:
    m = cdr.decode(data, f"{CANCEL_GOAL}_Response", distro)
    return int(m.return_code), tuple(bytes(g.goal_id.uuid) for g in m.goals_canceling)


def encode_feedback(f: Feedback, distro: str = "jazzy") -> bytes:
    t = _t(distro)
    p = f.pose
    fb = t[f"{NAV}_Feedback"](current_pose=cdr.pose_stamped(distro, p.x, p.y, p.yaw, p.frame_id, p.stamp_ns),
                              navigation_time=_dur(distro, f.navigation_s), estimated_time_remaining=_dur(distro, f.eta_s),
                              number_of_recoveries=f.recoveries, distance_remaining=f.distance_remaining)
    return cdr.encode(t[FEEDBACK_MSG](goal_id=_uuid(distro, f.goal_id), feedback=fb), FEEDBACK_MSG, distro)


def decode_feedback(data: bytes, distro: str = "jazzy") -> Feedback:
    m = cdr.decode(data, FEEDBACK_MSG, distro)
    fb = m.feedback
    return Feedback(goal_id=bytes(m.goal_id.uuid), pose=_sp(fb.current_pose),
                    distance_remaining=float(fb.distance_remaining), eta_s=_ns(fb.estimated_time_remaining) / 1e9,
                    recoveries=int(fb.number_of_recoveries), navigation_s=_ns(fb.navigation_time) / 1e9)


def encode_status(goals: tuple[tuple[bytes, int], ...], stamp_ns: int = 0, distro: str = "jazzy") -> bytes:
    t = _t(distro)
    return cdr.encode(t[STATUS_ARRAY](status_list=[t["action_msgs/msg/GoalStatus"](
        goal_info=_goal_info(distro, g, stamp_ns), status=s) for g, s in goals]), STATUS_ARRAY, distro)


def decode_status(data: bytes, distro: str = "jazzy") -> tuple[tuple[bytes, int], ...]:
    m = cdr.decode(data, STATUS_ARRAY, distro)
    return tuple((bytes(s.goal_info.goal_id.uuid), int(s.status)) for s in m.status_list)


# ------------------------------------------------------------------------- Open-RMF doors and lifts

def encode_door_request(door: str, mode: int, requester: str, stamp_ns: int, distro: str = "jazzy") -> bytes:
    t = _t(distro)
    return cdr.encode(t[DOOR_REQUEST](request_time=cdr.stamp(distro, stamp_ns), requester_id=requester, door_name=door,
                                      requested_mode=t["rmf_door_msgs/msg/DoorMode"](value=mode)), DOOR_REQUEST, distro)


def decode_door_request(data: bytes, distro: str = "jazzy") -> tuple[str, int, str]:
    """(door, requested mode, requester)."""
    m = cdr.decode(data, DOOR_REQUEST, distro)
    return str(m.door_name), int(m.requested_mode.value), str(m.requester_id)


def encode_door_state(s: DoorStateMsg, distro: str = "jazzy") -> bytes:
    t = _t(distro)
    return cdr.encode(t[DOOR_STATE](door_time=cdr.stamp(distro, s.stamp_ns), door_name=s.door,
                                    current_mode=t["rmf_door_msgs/msg/DoorMode"](value=s.mode)), DOOR_STATE, distro)


def decode_door_state(data: bytes, distro: str = "jazzy") -> DoorStateMsg:
    m = cdr.decode(data, DOOR_STATE, distro)
    return DoorStateMsg(door=str(m.door_name), mode=int(m.current_mode.value), stamp_ns=_ns(m.door_time))


def encode_lift_request(lift: str, session: str, request_type: int, floor: str, door_state: int, stamp_ns: int,
                        distro: str = "jazzy") -> bytes:
    return cdr.encode(_t(distro)[LIFT_REQUEST](lift_name=lift, request_time=cdr.stamp(distro, stamp_ns),
                                               session_id=session, request_type=request_type,
                                               destination_floor=floor, door_state=door_state), LIFT_REQUEST, distro)


def decode_lift_request(data: bytes, distro: str = "jazzy") -> tuple[str, str, int, str, int]:
    """(lift, session, request type, destination floor, door state)."""
    m = cdr.decode(data, LIFT_REQUEST, distro)
    return str(m.lift_name), str(m.session_id), int(m.request_type), str(m.destination_floor), int(m.door_state)


def encode_lift_state(s: LiftStateMsg, distro: str = "jazzy") -> bytes:
    return cdr.encode(_t(distro)[LIFT_STATE](
        lift_time=cdr.stamp(distro, s.stamp_ns), lift_name=s.lift, available_floors=list(s.available_floors),
        current_floor=s.current_floor, destination_floor=s.destination_floor, door_state=s.door_state,
        motion_state=s.motion_state, available_modes=np.array([1, 2], dtype=np.uint8), current_mode=s.current_mode,
        session_id=s.session_id), LIFT_STATE, distro)


def decode_lift_state(data: bytes, distro: str = "jazzy") -> LiftStateMsg:
    m = cdr.decode(data, LIFT_STATE, distro)
    return LiftStateMsg(lift=str(m.lift_name), current_floor=str(m.current_floor),
                        destination_floor=str(m.destination_floor), door_state=int(m.door_state),
                        motion_state=int(m.motion_state), session_id=str(m.session_id),
                        available_floors=tuple(str(f) for f in m.available_floors), current_mode=int(m.current_mode),
                        stamp_ns=_ns(m.lift_time))
