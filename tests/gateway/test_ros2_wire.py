"""The ROS 2 driver's wire format, pinned: golden CDR bytes with a comment per field, golden keys,
type hashes checked against values published by ROS 2 itself (rmw_zenoh's AddTwoInts example,
action_msgs' CancelGoal), liveliness tokens in rmw_zenoh's documented form, the attachment, and
every message as a round trip."""

from __future__ import annotations

import dataclasses
import math

import pytest

from schemas.sensors import Pose
from services.robot_gateway.ros2 import (
    ODOMETRY,
    POSE_COV_STAMPED,
    POSE_STAMPED,
    Convention,
    Ros2Config,
    Ros2Error,
    StampedPose,
    attachment,
    cdr,
    decode_pose,
    encode_goal,
    encode_pose,
    liveliness_token,
    msgs,
    node_token,
    parse_attachment,
    topic_key,
    type_hash,
)
from services.robot_gateway.ros2.keys import Entity, Kind, Qos, action_name

STAMP = 1_700_000_000_500_000_000  # 1700000000 s + 0.5 s

# geometry_msgs/msg/PoseStamped, x 1.5, y -2.0, yaw pi/2, frame "map", stamp STAMP (76 bytes)
GOAL_CDR = bytes.fromhex(
    "00010000"          # encapsulation header: CDR little-endian, options 0
    "00f15365"          # header.stamp.sec      int32  1700000000
    "0065cd1d"          # header.stamp.nanosec  uint32 500000000
    "04000000"          # header.frame_id       string length 4 (3 characters + NUL)
    "6d617000"          #                       "map\0" (ends at data offset 16: doubles are aligned)
    "000000000000f83f"  # pose.position.x       float64 1.5
    "00000000000000c0"  # pose.position.y       float64 -2.0
    "0000000000000000"  # pose.position.z       float64 0.0
    "0000000000000000"  # pose.orientation.x    float64 0.0
    "0000000000000000"  # pose.orientation.y    float64 0.0
    "cc3b7f669ea0e63f"  # pose.orientation.z    float64 sin(pi/4) = 0.7071067811865475
    "cd3b7f669ea0e63f"  # pose.orientation.w    float64 cos(pi/4) = 0.7071067811865476
)

# geometry_msgs/msg/PoseWithCovarianceStamped, x 3.0, y 4.0, yaw -pi/2, var(x) 0.25 (364 bytes)
AMCL_CDR = bytes.fromhex(
    "00010000"          # encapsulation header
    "00f15365"          # header.stamp.sec      1700000000
    "0065cd1d"          # header.stamp.nanosec  500000000
    "04000000"          # header.frame_id length 4
    "6d617000"          # "map\0"
    "0000000000000840"  # pose.pose.position.x  3.0
    "0000000000001040"  # pose.pose.position.y  4.0
    "0000000000000000"  # pose.pose.position.z  0.0
    "0000000000000000"  # pose.pose.orientation.x 0.0
    "0000000000000000"  # pose.pose.orientation.y 0.0
    "cc3b7f669ea0e6bf"  # pose.pose.orientation.z sin(-pi/4) = -0.7071067811865475
    "cd3b7f669ea0e63f"  # pose.pose.orientation.w cos(-pi/4) = 0.7071067811865476
    "000000000000d03f"  # pose.covariance[0]    0.25 (x variance)
) + bytes(35 * 8)       # pose.covariance[1..35] 0.0

HASH_POSE_STAMPED = "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
HASH_POSE_COV = "RIHS01_26432f9803e43727d3c8f668d1fdb3c630f548af631e2f4e31382371bfea3b6e"


def test_goal_matches_golden_cdr() -> None:
    assert encode_goal(1.5, -2.0, math.pi / 2, "map", STAMP) == GOAL_CDR
    assert len(GOAL_CDR) == 76


def test_pose_with_covariance_decodes_from_golden_cdr_and_encodes_back() -> None:
    pose = decode_pose(AMCL_CDR, POSE_COV_STAMPED)
    assert (pose.x, pose.y, pose.frame_id, pose.stamp_ns) == (3.0, 4.0, "map", STAMP)
    assert pose.yaw == pytest.approx(-math.pi / 2, abs=1e-12)
    assert encode_pose(StampedPose(pose=Pose(x=3.0, y=4.0, yaw=-math.pi / 2), frame_id="map", stamp_ns=STAMP),
                       POSE_COV_STAMPED,
                       covariance=(0.25,) + (0.0,) * 35) == AMCL_CDR


@pytest.mark.parametrize("typename", [POSE_COV_STAMPED, ODOMETRY, POSE_STAMPED])
def test_pose_round_trips(typename: str) -> None:
    p = StampedPose(pose=Pose(x=-12.25, y=7.5, z=8.0, yaw=2.5), frame_id="map", stamp_ns=42)
    got = decode_pose(encode_pose(p, typename), typename)
    assert (got.x, got.y, got.z, got.frame_id, got.stamp_ns) == (p.x, p.y, p.z, p.frame_id, p.stamp_ns)
    assert got.yaw == pytest.approx(2.5)


def test_garbage_gives_a_ros2_error() -> None:
    with pytest.raises(Ros2Error, match="not CDR"):
        decode_pose(b"\x07\x07\x07\x07", POSE_COV_STAMPED)
    with pytest.raises(Ros2Error, match="cannot decode"):
        decode_pose(AMCL_CDR[:40], POSE_COV_STAMPED)
    with pytest.raises(Ros2Error, match="carries no pose"):
        decode_pose(AMCL_CDR, "std_msgs/msg/String")


def test_golden_keys() -> None:
    assert type_hash("std_msgs/msg/String") == \
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"  # as rmw_zenoh talkers publish
    assert topic_key("goal_pose", POSE_STAMPED, Ros2Config()) == \
        f"0/goal_pose/geometry_msgs::msg::dds_::PoseStamped_/{HASH_POSE_STAMPED}"
    assert topic_key("goal_pose", POSE_STAMPED, Ros2Config(namespace="/robot1", domain=7)) == \
        f"7/robot1/goal_pose/geometry_msgs::msg::dds_::PoseStamped_/{HASH_POSE_STAMPED}"
    assert topic_key("amcl_pose", POSE_COV_STAMPED, Ros2Config(namespace="/robot1")) == \
        f"0/robot1/amcl_pose/geometry_msgs::msg::dds_::PoseWithCovarianceStamped_/{HASH_POSE_COV}"
    assert topic_key("/goal_pose", POSE_STAMPED, Ros2Config(namespace="/robot1", distro="humble")) == \
        "0/goal_pose/geometry_msgs::msg::dds_::PoseStamped_/TypeHashNotSupported"  # absolute name
    bridge = Ros2Config(convention=Convention.BRIDGE, namespace="/robot1")
    assert topic_key("goal_pose", POSE_STAMPED, bridge) == "robot1/goal_pose"
    assert topic_key("goal_pose", POSE_STAMPED, Ros2Config(convention=Convention.BRIDGE, bridge_namespace="fleet",
                                                           namespace="/robot1")) == "fleet/robot1/goal_pose"


def test_attachment_is_the_zenoh_serialization_rmw_zenoh_expects() -> None:
    import zenoh.ext as ze

    gid = bytes(range(16))
    att = attachment(1, STAMP, gid)
    assert att == bytes.fromhex(
        "0100000000000000"  # sequence number int64 LE = 1
        "0065f753fe9c9717"  # source timestamp int64 LE = STAMP ns
        "10"                # GID length (LEB128) = 16
        "000102030405060708090a0b0c0d0e0f")  # GID
    assert att == ze.z_serialize((ze.Int64(1), ze.Int64(STAMP), gid)).to_bytes()
    assert parse_attachment(att) == (1, STAMP, gid)
    with pytest.raises(Ros2Error):
        Ros2Config(distro="rolling-ish")




def _service(pkg: str, name: str, request: str, response: str) -> str:
    """A service defined the way cdr.py defines the action's services, for a published hash."""
    srv = f"{pkg}/srv/{name}"
    defs = {f"{srv}_Request": request, f"{srv}_Response": response, f"{srv}_Event": cdr._EVENT.format(t=srv),
            srv: cdr._SERVICE.format(t=srv)}
    from rosbags.typesys import get_types_from_msg

    types = {}
    for n, text in defs.items():
        types.update({cdr._rename(k): cdr._rename(v) for k, v in get_types_from_msg(text, n).items()})
    cdr.store("jazzy").register(types)
    return srv


def test_service_hashes_match_what_ros_publishes() -> None:
    """rmw_zenoh's design doc: `2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/RIHS01_e118...`;
    CancelGoal's hash as ROS 2 generates it (573d8b0a...). A service hashes its request, response and
    event messages, `char` counted as uint8."""
    srv = _service("example_interfaces", "AddTwoInts", "int64 a\nint64 b\n", "int64 sum\n")
    assert topic_key("add_two_ints", srv, Ros2Config(domain=2)) == \
        "2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/" \
        "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
    assert type_hash(cdr.CANCEL_GOAL) == "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a"
    assert type_hash(cdr.SEND_GOAL, "humble") == "TypeHashNotSupported"
    with pytest.raises(Ros2Error, match="unknown ROS 2 type"):
        type_hash("nav2_msgs/action/NoSuch")


def test_action_keys() -> None:
    cfg = Ros2Config(namespace="/kirobot1", domain=4)
    assert topic_key(action_name("navigate_to_pose", "send_goal"), cdr.SEND_GOAL, cfg) == (
        "4/kirobot1/navigate_to_pose/_action/send_goal/nav2_msgs::action::dds_::NavigateToPose_SendGoal_/"
        f"{type_hash(cdr.SEND_GOAL)}")
    assert topic_key(action_name("navigate_to_pose", "feedback"), cdr.FEEDBACK_MSG, cfg).startswith(
        "4/kirobot1/navigate_to_pose/_action/feedback/nav2_msgs::action::dds_::NavigateToPose_FeedbackMessage_/RIHS01_")
    assert topic_key("/door_states", cdr.DOOR_STATE, cfg).startswith("4/door_states/rmf_door_msgs::msg::dds_::DoorState_/")


def test_liveliness_tokens_in_the_documented_form() -> None:
    """docs/design.md's examples: `@ros2_lv/2/<zid>/0/0/NN/%/%/listener` and
    `.../0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/RIHS01_df66.../::,10:,:,:,,`."""
    cfg = Ros2Config(domain=2, node="listener")
    zid = "aac3178e146ba6f1fc6e6a4085e77f21"
    assert node_token(cfg, zid, 0) == f"@ros2_lv/2/{zid}/0/0/NN/%/%/listener"
    chatter = Entity(kind=Kind.SUBSCRIPTION, name="chatter", typename="std_msgs/msg/String")
    assert liveliness_token(cfg, zid, 0, 10, chatter) == (
        f"@ros2_lv/2/{zid}/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,")
    ns = Ros2Config(namespace="/fleet/k1", node="tosmnav_gateway")
    amcl = Entity(kind=Kind.SUBSCRIPTION, name="amcl_pose", typename=POSE_COV_STAMPED,
                  qos=Qos(depth=1, transient_local=True))
    assert liveliness_token(ns, zid, 3, 7, amcl) == (
        f"@ros2_lv/0/{zid}/3/7/MS/%/%fleet%k1/tosmnav_gateway/%fleet%k1%amcl_pose/"
        f"geometry_msgs::msg::dds_::PoseWithCovarianceStamped_/{HASH_POSE_COV}/:1:,1:,:,:,,")
    assert Qos(depth=5, best_effort=True).keyexpr() == "2::,5:,:,:,,"


GID = bytes(range(16))
P = StampedPose(pose=Pose(x=1.25, y=-2.5, yaw=0.75), frame_id="map", stamp_ns=STAMP)


@pytest.mark.parametrize("distro", ["humble", "jazzy", "kilted"])
def test_action_and_rmf_messages_round_trip(distro: str) -> None:
    d = distro
    gid, pose = msgs.decode_send_goal(msgs.encode_send_goal(GID, 1.25, -2.5, 0.75, "map", STAMP, d), d)
    assert gid == GID and (pose.x, pose.y, pose.frame_id, pose.stamp_ns) == (1.25, -2.5, "map", STAMP)
    assert pose.yaw == pytest.approx(0.75)
    assert msgs.decode_send_goal_reply(msgs.encode_send_goal_reply(True, STAMP, d), d) is True
    assert msgs.decode_get_result(msgs.encode_get_result(GID, d), d) == GID
    want = (6, 0, "") if d == "humble" else (6, 9000, "no path")
    assert msgs.decode_result_reply(msgs.encode_result_reply(6, 9000, "no path", d), d) == want
    assert msgs.decode_cancel(msgs.encode_cancel(GID, 0, d), d) == GID
    assert msgs.decode_cancel_reply(msgs.encode_cancel_reply(0, (GID,), 0, d), d) == (0, (GID,))
    fb = msgs.Feedback(goal_id=GID, pose=P, distance_remaining=3.5, eta_s=4.25, recoveries=2, navigation_s=1.5)
    back = msgs.decode_feedback(msgs.encode_feedback(fb, d), d)
    assert dataclasses.replace(back, pose=P) == fb and back.pose.yaw == pytest.approx(0.75)
    assert msgs.decode_status(msgs.encode_status(((GID, 2), (bytes(16), 4)), 0, d), d) == ((GID, 2), (bytes(16), 4))
    assert msgs.decode_door_request(msgs.encode_door_request("door115", 2, "kirobot1", STAMP, d), d) == \
        ("door115", 2, "kirobot1")
    ds = msgs.DoorStateMsg(door="door115", mode=2, stamp_ns=STAMP)
    assert msgs.decode_door_state(msgs.encode_door_state(ds, d), d) == ds
    assert msgs.decode_lift_request(msgs.encode_lift_request("lift1", "kirobot1", 1, "L2", 2, STAMP, d), d) == \
        ("lift1", "kirobot1", 1, "L2", 2)
    ls = msgs.LiftStateMsg(lift="lift1", current_floor="L1", destination_floor="L2", door_state=0, motion_state=1,
                           session_id="kirobot1", available_floors=("L1", "L2"), stamp_ns=STAMP)
    assert msgs.decode_lift_state(msgs.encode_lift_state(ls, d), d) == ls


# rmf_door_msgs/msg/DoorRequest: request_time 1700000000.5 s, requester "k1", door "d1", mode OPEN (32 bytes)
DOOR_REQUEST_CDR = bytes.fromhex(
    "00010000"          # encapsulation header
    "00f15365"          # request_time.sec     int32  1700000000
    "0065cd1d"          # request_time.nanosec uint32 500000000
    "03000000" "6b3100" "00"  # requester_id string "k1" (length 3 with the NUL), 1 byte padding
    "03000000" "643100" "00"  # door_name    string "d1", 1 byte padding to align the uint32
    "02000000"          # requested_mode.value uint32 2 (MODE_OPEN)
)


def test_door_request_matches_golden_cdr() -> None:
    assert msgs.encode_door_request("d1", 2, "k1", STAMP) == DOOR_REQUEST_CDR


def test_bad_bytes_give_a_ros2_error() -> None:
    for decode in (msgs.decode_feedback, msgs.decode_status, msgs.decode_lift_state, msgs.decode_result_reply):
        with pytest.raises(Ros2Error):
            decode(b"\x00\x01\x00\x00\x01")
        with pytest.raises(Ros2Error, match="not CDR"):
            decode(b"")
    with pytest.raises(Ros2Error, match="16 bytes"):
        msgs.encode_get_result(b"short")
