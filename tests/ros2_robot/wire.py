"""The stand-in robot's own view of the wire, from rmw_zenoh's docs/design.md and the interface
files, with nothing of the gateway's ROS 2 driver: types from IDL text through rosbags' IDL
parser, message hashes from rosbags, keys and attachments written out by hand."""

from __future__ import annotations

import struct
from typing import Any

from rosbags.typesys import Stores, get_types_from_idl, get_typestore

# rosidl's IDL for the interfaces rosbags does not carry (Jazzy: nav2_msgs 1.3, rmf_internal_msgs)
IDL = """
module nav2_msgs { module action {
  struct NavigateToPose_Goal { geometry_msgs::msg::PoseStamped pose; string behavior_tree; };
  struct NavigateToPose_Result { uint16 error_code; string error_msg; };
  struct NavigateToPose_Feedback {
    geometry_msgs::msg::PoseStamped current_pose; builtin_interfaces::msg::Duration navigation_time;
    builtin_interfaces::msg::Duration estimated_time_remaining; int16 number_of_recoveries;
    float distance_remaining; };
  struct NavigateToPose_SendGoal_Request { unique_identifier_msgs::msg::UUID goal_id;
    nav2_msgs::action::NavigateToPose_Goal goal; };
  struct NavigateToPose_SendGoal_Response { boolean accepted; builtin_interfaces::msg::Time stamp; };
  struct NavigateToPose_GetResult_Request { unique_identifier_msgs::msg::UUID goal_id; };
  struct NavigateToPose_GetResult_Response { int8 status; nav2_msgs::action::NavigateToPose_Result result; };
  struct NavigateToPose_FeedbackMessage { unique_identifier_msgs::msg::UUID goal_id;
    nav2_msgs::action::NavigateToPose_Feedback feedback; };
}; };
module action_msgs { module srv {
  struct CancelGoal_Request { action_msgs::msg::GoalInfo goal_info; };
  struct CancelGoal_Response { int8 return_code; sequence<action_msgs::msg::GoalInfo> goals_canceling; };
}; };
module rmf_door_msgs { module msg {
  struct DoorMode { uint32 value; };
  struct DoorRequest { builtin_interfaces::msg::Time request_time; string requester_id; string door_name;
    rmf_door_msgs::msg::DoorMode requested_mode; };
  struct DoorState { builtin_interfaces::msg::Time door_time; string door_name;
    rmf_door_msgs::msg::DoorMode current_mode; };
}; };
module rmf_lift_msgs { module msg {
  struct LiftRequest { string lift_name; builtin_interfaces::msg::Time request_time; string session_id;
    uint8 request_type; string destination_floor; uint8 door_state; };
  struct LiftState { builtin_interfaces::msg::Time lift_time; string lift_name; sequence<string> available_floors;
    string current_floor; string destination_floor; uint8 door_state; uint8 motion_state;
    sequence<uint8> available_modes; uint8 current_mode; string session_id; };
}; };
"""

TS: Any = get_typestore(Stores.ROS2_JAZZY)
TS.register(get_types_from_idl(IDL))
T = TS.types
CANCEL_GOAL_HASH = "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a"  # as ROS 2 Jazzy has it


def dds(typename: str) -> str:
    pkg, kind, name = typename.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def topic(domain: int, name: str, typename: str) -> str:
    """`<domain>/<fully qualified name>/<dds type>/<RIHS01 hash>` for a message type rosbags knows."""
    return f"{domain}/{name.strip('/')}/{dds(typename)}/{TS.hash_rihs01(typename)}"


def service(domain: int, name: str, typename: str) -> str:
    """A service's key with any hash: the stand-in records the hash the client used."""
    return f"{domain}/{name.strip('/')}/{dds(typename)}/*"


def att(seq: int, ts: int, gid: bytes) -> bytes:
    return struct.pack("<qqB", seq, ts, len(gid)) + gid


def read_att(data: bytes) -> tuple[int, int, bytes]:
    seq, ts, n = struct.unpack_from("<qqB", data)
    return seq, ts, data[17:17 + n]


def ser(msg: Any, typename: str) -> bytes:
    return bytes(TS.serialize_cdr(msg, typename))


def de(data: bytes, typename: str) -> Any:
    return TS.deserialize_cdr(data, typename)
