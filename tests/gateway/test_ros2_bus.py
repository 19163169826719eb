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
        zid = str(client_session.zid())
        toks: set[str] = set()
        seen = threading.Condition()

        def on_token(sample: Any) -> None:
            with seen:
                toks.add(str(sample.key_expr))
                seen.notify_all()

        lv = server_session.liveliness().declare_subscriber("@ros2_lv/0/**", on_token, history=True)
        with seen:  # ours are all there: the node and one per entity (6 for the action and pose, 4 for RMF)
            assert seen.wait_for(lambda: len([t for t in toks if f"/{zid}/" in t]) == 1 + 10, 10), toks
        lv.undeclare()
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
        fed_cv = threading.Condition()

        def on_feedback(fb: Any) -> None:
            with fed_cv:
                fed.append(fb)
                fed_cv.notify_all()

        link.on_feedback = on_feedback
        h = link.send_goal(5.0, 7.0, 0.5, "map")
        # the result (a query's reply) may overtake the last feedback (a sample on another key)
        assert h.accepted and _until(link, lambda: h.done and h.feedbacks >= 3), h
        with fed_cv:
            assert fed_cv.wait_for(lambda: len(fed) >= 3, 10)
        assert h.status == GoalStatus.SUCCEEDED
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
    robot.close()


def test_the_driver_times_out_cancels_and_reports_doors_and_lifts_that_do_not_answer(
        endpoint: str, server_session: Any, client_session: Any) -> None:
    """Against the stand-in: a stalled goal times out and is cancelled on the robot; a task's
    cancel during a goal cancels it too (triggered from Nav2's feedback); a door or lift whose
    state never comes is DOOR_CLOSED / ELEVATOR_UNREACHABLE with what was seen."""
    import dataclasses

    import zenoh

    from schemas.messages import ActionStep
    from schemas.robot import ActionStatus, FailureReason
    from services.knowledge.core import KnowledgeCore
    from services.robot_gateway.ros2 import RmfConfig, build_fleet
    from tests.gateway.fixtures import paper_turtle

    db = KnowledgeCore(paper_turtle(), site_name="paper").ondemand("kirobot1")
    c11 = next(p for p in db.places if p.name == "corridor11")
    assert c11.x is not None and c11.y is not None
    events: list[dict[str, Any]] = []
    cfg = dataclasses.replace(CFG, rmf=RmfConfig(door_states="/nobody/door_states", lift_states="/nobody/lift_states",
                                                 timeout=0.3))
    with zenoh.open(zenoh_config(endpoint)) as rs:
        wait_linked(rs, server_session)
        robot = Robot(rs, "/kirobot1", 0, c11.x, c11.y, steps=3, report=lambda **kw: events.append(kw))
        robot.put_pose()
        fleet = build_fleet(databases=[db], session=client_session, configs={"kirobot1": cfg}, slack=0.5,
                            slowness=0.0)
        try:
            drv = fleet.drivers["kirobot1"]
            link = drv.link
            assert _until(link, lambda: link.pose() is not None)
            wait_queryable(client_session, link.keys["send_goal"])
            wait_subscriber(rs, link.keys["feedback"])
            ok = drv.execute(ActionStep(name="move_to", args=("corridor13",)))
            assert ok.status is ActionStatus.SUCCESS and ok.place == "corridor13" and "feedbacks" in ok.message, ok

            robot.stall = True
            res = drv.execute(ActionStep(name="move_to", args=("corridor16",)))
            assert (res.status, res.reason, res.subject) == (ActionStatus.FAILED, FailureReason.TIMEOUT, "corridor16")
            assert "the goal was cancelled" in res.message
            assert [e["ok"] for e in events if e["event"] == "cancel"] == [True]

            robot.stall = True
            res = drv.execute(ActionStep(name="move_to", args=("corridor16",)), lambda _state: drv.cancel())
            assert res.reason is FailureReason.CANCELLED and "Nav2 goal was cancelled" in res.message
            assert [e["ok"] for e in events if e["event"] == "cancel"] == [True, True]
            drv.clear_cancel()

            wait_subscriber(client_session, link.keys["door_requests"])
            door = drv.execute(ActionStep(name="check_door", args=("hingeddoor302",)))
            assert (door.reason, door.subject) == (FailureReason.DOOR_CLOSED, "hingeddoor302")
            assert "no DoorState from its adapter" in door.message
            lift = drv.execute(ActionStep(name="wait_until_opened", args=("elevator2",)))
            assert (lift.reason, lift.subject) == (FailureReason.ELEVATOR_UNREACHABLE, "elevator2")
            assert "was not at L1" in lift.message
            passive = drv.execute(ActionStep(name="give_stuff", args=("stuff1",)))
            assert passive.status is ActionStatus.SUCCESS and "not actuated" in passive.message
        finally:
            fleet.close()
            robot.close()


def test_no_action_server_is_a_clear_error(client_session: Any) -> None:
    import pytest

    from services.robot_gateway.ros2 import Ros2Error

    with Ros2Link(client_session, CFG, service_timeout=0.3) as link:
        with pytest.raises(Ros2Error) as e:
            link.send_goal(1.0, 2.0, 0.0)
        assert "no answer from /kirobot1/navigate_to_pose/_action/send_goal" in e.value.message
        assert "is Nav2's bt_navigator running in ROS_DOMAIN_ID 0?" in e.value.message
        assert link.goals == {}
