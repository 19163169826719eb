"""The ROS 2 link against the stand-in robot (tests/ros2_robot, written from rmw_zenoh's
documented format with its own rosbags types) on one Zenoh bus in this process: the pose from
the publisher's cache, liveliness tokens as `ros2 node list` reads them, the NavigateToPose
action with feedback and cancel, and the RMF door and lift topics."""

from __future__ import annotations

import threading
from typing import Any

from services.robot_gateway.ros2 import GoalStatus, Ros2Config, Ros2Link
from services.robot_gateway.ros2.rmf import DoorMode, LiftDoor, LiftRequestType
from tests.conftest import wait_linked, wait_queryable, wait_subscriber
from tests.ros2_robot import wire
from tests.ros2_robot.robot import Robot, zenoh_config

CFG = Ros2Config(namespace="/kirobot1", domain=0)


def _until(link: Ros2Link, pred: Any, timeout: float = 10.0) -> bool:
    with link.changed:
        return link.changed.wait_for(pred, timeout)


def test_the_link_drives_the_stand_in(endpoint: str, server_session: Any, client_session: Any) -> None:
    import zenoh

    with zenoh.open(zenoh_config(endpoint)) as robot_session:
        wait_linked(robot_session, server_session)
        _drive(robot_session, client_session)


def _drive(server_session: Any, client_session: Any) -> None:
    events: list[dict[str, Any]] = []
    got = threading.Condition()

    def report(**kw: Any) -> None:
        with got:
            events.append(kw)
            got.notify_all()

    robot = Robot(server_session, "/kirobot1", 0, 2.0, 3.0, steps=3, report=report)
    robot.put_pose()  # before the link exists: it must come from the publisher's cache
    with Ros2Link(client_session, CFG) as link:
        assert _until(link, lambda: link.pose() is not None), "no amcl_pose from the cache on connect"
        pose = link.pose()
        assert pose is not None and (pose.x, pose.y) == (2.0, 3.0)

        # what `ros2 node list` / `ros2 topic list` read: the tokens, as the design doc writes them
        toks = {str(r.ok.key_expr) for r in server_session.liveliness().get("@ros2_lv/0/**", timeout=5)}
        zid = str(client_session.zid())
        assert f"@ros2_lv/0/{zid}/0/0/NN/%/%kirobot1/tosmnav_gateway" in toks
        pose_tok = next(t for t in toks if "%kirobot1%amcl_pose" in t)
        assert pose_tok.split("/")[5:] == ["MS", "%", "%kirobot1", "tosmnav_gateway", "%kirobot1%amcl_pose",
                                           "geometry_msgs::msg::dds_::PoseWithCovarianceStamped_",
                                           wire.TS.hash_rihs01("geometry_msgs/msg/PoseWithCovarianceStamped"), ":1:,1:,:,:,,"]
        cancel_tok = next(t for t in toks if "_action%cancel_goal" in t)
        assert cancel_tok.split("/")[5] == "SC" and cancel_tok.split("/")[-2] == wire.CANCEL_GOAL_HASH
        assert {t.split("/")[9] for t in toks if t.split("/")[5] != "NN"} >= {
            f"%kirobot1%navigate_to_pose%_action%{p}" for p in
            ("send_goal", "cancel_goal", "get_result", "feedback", "status")}

        # a goal, its feedback and its result
        wait_queryable(client_session, link.keys["send_goal"])
        wait_subscriber(server_session, link.keys["feedback"])
        fed: list[Any] = []
        link.on_feedback = fed.append
        h = link.send_goal(5.0, 7.0, 0.5, "map")
        assert h.accepted and _until(link, lambda: h.done), h
        assert h.status == GoalStatus.SUCCEEDED and h.feedbacks >= 3 and len(fed) >= 3
        assert fed[-1].distance_remaining == 0.0 and (fed[-1].pose.x, fed[-1].pose.y) == (5.0, 7.0)
        goal = next(e for e in events if e["event"] == "goal")
        assert (goal["x"], goal["y"], goal["frame"]) == (5.0, 7.0, "map")
        assert goal["key"] == link.keys["send_goal"] and goal["gid"] == link.gid.hex() and goal["seq"] >= 1

        # a goal that does not end until cancelled
        robot.stall = True
        h2 = link.send_goal(9.0, 9.0, 0.0)
        assert _until(link, lambda: h2.feedbacks > 0)
        assert link.cancel_goal(h2)
        assert _until(link, lambda: h2.done) and h2.status == GoalStatus.CANCELED
        assert any(e["event"] == "cancel" and e["ok"] and e["hash_ok"] for e in events)

        # RMF: a door opens, a lift comes to our floor for our session
        wait_subscriber(client_session, link.keys["door_requests"])
        wait_subscriber(server_session, link.keys["door_states"])
        link.request_door("door115", DoorMode.OPEN, "kirobot1")
        assert _until(link, lambda: "door115" in link.doors) and link.doors["door115"].mode == DoorMode.OPEN
        wait_subscriber(client_session, link.keys["lift_requests"])
        link.request_lift("elevator2", "kirobot1", LiftRequestType.AGV_MODE, "L3", LiftDoor.OPEN)
        assert _until(link, lambda: link.lifts.get("elevator2") is not None
                      and link.lifts["elevator2"].current_floor == "L3")
        st = link.lifts["elevator2"]
        assert (st.session_id, st.door_state, st.motion_state) == ("kirobot1", LiftDoor.OPEN, 0)
        assert link.errors == 0
    for h_ in reversed(robot.h):
        h_.undeclare()
    robot.pose_pub.undeclare()
    robot.status_pub.undeclare()
