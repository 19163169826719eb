"""The ROS 2 driver: golden CDR bytes and key strings, the rmw_zenoh attachment, and a goal/pose
round trip over Zenoh with a stand-in robot that speaks the wire format (rosbags, not our code)."""

from __future__ import annotations

import math
import threading
from typing import Any

import pytest

from schemas.messages import ActionStep
from schemas.sensors import Pose
from services.robot_gateway.ros2 import (
    ODOMETRY,
    POSE_COV_STAMPED,
    POSE_STAMPED,
    Convention,
    Ros2Config,
    Ros2Driver,
    Ros2Error,
    Ros2Fleet,
    Ros2Robot,
    StampedPose,
    attachment,
    decode_pose,
    encode_goal,
    encode_pose,
    parse_attachment,
    topic_key,
    type_hash,
)
from tests.conftest import wait_subscriber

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


class StandInRobot:
    """A ROS 2 robot as rmw_zenoh would show it on Zenoh: takes PoseStamped goals (decoded with
    rosbags directly) and answers each with an amcl_pose at the goal, unless `stuck`."""

    def __init__(self, session: Any, cfg: Ros2Config, stuck: bool = False) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.ts = get_typestore(Stores.ROS2_JAZZY)
        self.session, self.cfg, self.stuck = session, cfg, stuck
        self.goals: list[tuple[Any, tuple[int, int, bytes]]] = []
        self.pose_key = topic_key(cfg.pose_topic, POSE_COV_STAMPED, cfg)
        self.sub = session.declare_subscriber(topic_key(cfg.goal_topic, POSE_STAMPED, cfg), self.on_goal)

    def on_goal(self, sample: Any) -> None:
        goal: Any = self.ts.deserialize_cdr(sample.payload.to_bytes(), POSE_STAMPED)
        self.goals.append((goal, parse_attachment(sample.attachment.to_bytes())))
        if not self.stuck:
            self.put_pose(goal.pose.position.x, goal.pose.position.y)

    def put_pose(self, x: float, y: float) -> None:
        self.session.put(self.pose_key, encode_pose(StampedPose(pose=Pose(x=x, y=y), frame_id="map")),
                         attachment=attachment(len(self.goals) + 1, 0, bytes(16)))


@pytest.fixture
def paper_db(paper_core: Any) -> Any:
    return paper_core.ondemand("kirobot1")


def _linked(server_session: Any, client_session: Any, key: str) -> None:
    """Wait until `client_session` sees a subscriber on `key` (event-driven)."""
    wait_subscriber(client_session, key)


def test_goal_and_pose_over_zenoh(server_session: Any, client_session: Any) -> None:
    cfg = Ros2Config(namespace="/kirobot1")
    robot = StandInRobot(server_session, cfg)
    got = threading.Event()
    with Ros2Driver(client_session, cfg, clock=lambda: STAMP) as driver:
        driver.on_pose = lambda _p: got.set()
        _linked(server_session, client_session, driver.goal_key)
        _linked(client_session, server_session, robot.pose_key)
        key = driver.send_goal(1.5, -2.0, math.pi / 2)
        assert got.wait(10)
    assert key == f"0/kirobot1/goal_pose/geometry_msgs::msg::dds_::PoseStamped_/{HASH_POSE_STAMPED}"
    goal, (seq, ts, gid) = robot.goals[0]
    assert (goal.pose.position.x, goal.pose.position.y, goal.header.frame_id) == (1.5, -2.0, "map")
    assert (seq, ts, len(gid)) == (1, STAMP, 16)
    pose = driver.pose()
    assert pose is not None and (pose.x, pose.y) == (1.5, -2.0)


def test_gateway_driver_moves_to_places_and_times_out(server_session: Any, client_session: Any, paper_db: Any) -> None:
    from schemas.robot import ActionStatus, FailureReason
    from services.robot_gateway.driver import DRIVERS, load_fleet

    assert DRIVERS["ros2"] == "services.robot_gateway.ros2:build_fleet"
    cfg = Ros2Config(namespace="/kirobot1")
    robot = StandInRobot(server_session, cfg)
    fleet = load_fleet("ros2", databases=[paper_db], session=client_session, configs={"kirobot1": cfg}, slack=5.0)
    assert isinstance(fleet, Ros2Fleet)
    try:
        drv = fleet.drivers["kirobot1"]
        assert isinstance(drv, Ros2Robot)
        _linked(server_session, client_session, drv.link.goal_key)
        _linked(client_session, server_session, robot.pose_key)
        res = drv.execute(ActionStep(name="move_to", args=("corridor14",)))
        assert res.status is ActionStatus.SUCCESS and res.place == "corridor14", res
        c14 = next(p for p in paper_db.places if p.name == "corridor14")
        assert (robot.goals[-1][0].pose.position.x, robot.goals[-1][0].pose.position.y) == (c14.x, c14.y)
        st = drv.state()
        assert (st.place, st.driver, st.x, st.y) == ("corridor14", "ros2", c14.x, c14.y)
        passive = drv.execute(ActionStep(name="check_door", args=("automaticdoor114",)))
        assert passive.status is ActionStatus.SUCCESS and "not actuated" in passive.message
        robot.stuck = True
        drv.slack, drv.slowness = 0.3, 0.0
        res = drv.execute(ActionStep(name="move_to", args=("corridor17",)))
        assert res.status is ActionStatus.FAILED and res.reason is FailureReason.TIMEOUT and res.subject == "corridor17"
        drv.cancel()
        res = drv.execute(ActionStep(name="move_to", args=("corridor11",)))
        assert res.reason is FailureReason.CANCELLED
        assert "simulator only" in fleet.world_event(_ev()).reason
    finally:
        fleet.close()
        robot.sub.undeclare()


def _ev() -> Any:
    from schemas.robot import WorldEvent, WorldEventKind

    return WorldEvent(kind=WorldEventKind.PLACE_BLOCKED, subject="road3")
