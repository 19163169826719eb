"""A stand-in ROS 2 robot on the Zenoh bus, as rmw_zenoh shows one: Nav2's NavigateToPose action
server, AMCL's transient-local `amcl_pose`, and the site's Open-RMF door and lift adapters.

`python -m tests.ros2_robot --connect tcp/127.0.0.1:7447 --namespace /kirobot1 --x 1 --y 2`
prints one JSON line per thing it did (ready, goal, cancel, result, door, lift) and reads commands
from stdin: `stall` (the next goal moves until cancelled), `silent` (no amcl_pose during the next
goal: feedback only), `quit`. It ends on stdin's end or SIGINT.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from typing import Any

import numpy as np
import zenoh
import zenoh.ext

from . import wire
from .wire import T

NAV = "nav2_msgs/action/NavigateToPose"
POSE = "geometry_msgs/msg/PoseWithCovarianceStamped"


def zenoh_config(connect: str) -> Any:
    """As rmw_zenoh's default session config: a peer, no multicast, timestamps (which the
    publication caches of transient-local publishers need)."""
    return zenoh.Config.from_json5(json.dumps({"mode": "peer", "connect": {"endpoints": [connect]},
                                               "scouting": {"multicast": {"enabled": False}},
                                               "timestamping": {"enabled": True}}))


_OUT = threading.Lock()


def say(**kw: Any) -> None:
    """One JSON line on stdout, whole: the action server's, door and lift threads all report."""
    with _OUT:
        sys.stdout.write(json.dumps(kw) + "\n")
        sys.stdout.flush()


def stamp(ns: int) -> Any:
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def pose_stamped(x: float, y: float, yaw: float, frame: str) -> Any:
    return T["geometry_msgs/msg/PoseStamped"](
        header=T["std_msgs/msg/Header"](stamp=stamp(time.time_ns()), frame_id=frame),
        pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                         orientation=T["geometry_msgs/msg/Quaternion"](
                                             x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))))


class Robot:
    def __init__(self, session: Any, ns: str, domain: int, x: float, y: float, steps: int = 4,
                 report: Any = say) -> None:
        self.report = report
        self.s, self.ns, self.domain, self.steps = session, ns.strip("/"), domain, steps
        self.x, self.y, self.frame = x, y, "map"
        self.lock = threading.Lock()
        self.seq = 0
        self.gid = bytes(range(16))
        self.goals: dict[bytes, dict[str, Any]] = {}
        self.results: dict[bytes, list[Any]] = {}  # get_result queries waiting for the end
        self.stall = self.silent = False
        self.lift: dict[str, Any] = {"floor": "L1", "session": "", "door": 2, "motion": 0}
        act = f"{self.ns}/navigate_to_pose/_action"
        self.h: list[Any] = []
        self.threads: list[threading.Thread] = []
        self.io = threading.Lock()  # every use of the session, so that close() knows none is under way
        self.closed = False
        self.pose_pub = zenoh.ext.declare_advanced_publisher(
            session, wire.topic(domain, f"{self.ns}/amcl_pose", POSE),
            cache=zenoh.ext.CacheConfig(max_samples=1), publisher_detection=True)
        self.status_pub = zenoh.ext.declare_advanced_publisher(
            session, wire.topic(domain, f"{act}/status", "action_msgs/msg/GoalStatusArray"),
            cache=zenoh.ext.CacheConfig(max_samples=1), publisher_detection=True)
        self.feedback_key = wire.topic(domain, f"{act}/feedback", f"{NAV}_FeedbackMessage")
        self.door_key = wire.topic(domain, "door_states", "rmf_door_msgs/msg/DoorState")
        self.lift_key = wire.topic(domain, "lift_states", "rmf_lift_msgs/msg/LiftState")
        q = session.declare_queryable
        self.h += [q(wire.service(domain, f"{act}/send_goal", f"{NAV}_SendGoal"), self.on_goal, complete=True),
                   q(wire.service(domain, f"{act}/get_result", f"{NAV}_GetResult"), self.on_result, complete=True),
                   q(wire.service(domain, f"{act}/cancel_goal", "action_msgs/srv/CancelGoal"), self.on_cancel,
                     complete=True),
                   session.declare_subscriber(wire.topic(domain, "adapter_door_requests",
                                                         "rmf_door_msgs/msg/DoorRequest"), self.on_door),
                   session.declare_subscriber(wire.topic(domain, "adapter_lift_requests",
                                                         "rmf_lift_msgs/msg/LiftRequest"), self.on_lift),
                   session.liveliness().declare_token(
                       f"@ros2_lv/{domain}/{session.zid()}/0/0/NN/%/%{self.ns}/bt_navigator")]

    def att(self) -> bytes:
        with self.lock:
            self.seq += 1
            return wire.att(self.seq, time.time_ns(), self.gid)

    def put_pose(self) -> None:
        p = pose_stamped(self.x, self.y, 0.0, self.frame)
        msg = T[POSE](header=p.header, pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=p.pose, covariance=np.zeros(36)))
        self.put(self.pose_pub, None, wire.ser(msg, POSE))

    def put_status(self) -> None:
        lst = [T["action_msgs/msg/GoalStatus"](goal_info=T["action_msgs/msg/GoalInfo"](
            goal_id=T["unique_identifier_msgs/msg/UUID"](uuid=np.frombuffer(g, dtype=np.uint8).copy()),
            stamp=stamp(0)), status=v["status"]) for g, v in list(self.goals.items())]
        self.put(self.status_pub, None, wire.ser(T["action_msgs/msg/GoalStatusArray"](status_list=lst),
                                                 "action_msgs/msg/GoalStatusArray"))

    # ------------------------------------------------------------------------------ the action server
    def put(self, target: Any, key: str | None, data: bytes) -> None:
        """A sample on a publisher (key None) or the session; nothing once closing."""
        with self.io:
            if self.closed:
                return
            if key is None:
                target.put(data, attachment=self.att())
            else:
                target.put(key, data, attachment=self.att())

    def reply(self, query: Any, msg: Any, typename: str) -> None:
        seq, _ts, gid = wire.read_att(query.attachment.to_bytes())
        with self.io:
            if not self.closed:
                query.reply(query.key_expr, wire.ser(msg, typename), attachment=wire.att(seq, time.time_ns(), gid))

    def on_goal(self, query: Any) -> None:
        req = wire.de(query.payload.to_bytes(), f"{NAV}_SendGoal_Request")
        gid = bytes(req.goal_id.uuid)
        p = req.goal.pose
        seq, ts, cgid = wire.read_att(query.attachment.to_bytes())
        goal = {"status": 2, "x": float(p.pose.position.x), "y": float(p.pose.position.y), "stall": self.stall,
                "silent": self.silent}
        self.stall = self.silent = False
        with self.lock:
            self.goals[gid] = goal
        self.report(event="goal", x=goal["x"], y=goal["y"], frame=str(p.header.frame_id), key=str(query.key_expr),
            seq=seq, gid=cgid.hex(), stall=goal["stall"], silent=goal["silent"])
        self.reply(query, T[f"{NAV}_SendGoal_Response"](accepted=True, stamp=stamp(time.time_ns())),
                   f"{NAV}_SendGoal_Response")
        self.put_status()
        t = threading.Thread(target=self.drive, args=(gid, goal), daemon=True)
        self.threads.append(t)
        t.start()

    def drive(self, gid: bytes, goal: dict[str, Any]) -> None:
        x0, y0 = self.x, self.y
        i = 0
        while goal["status"] == 2:
            i = min(i + 1, self.steps - 1) if goal["stall"] else i + 1
            f = i / self.steps
            self.x, self.y = x0 + (goal["x"] - x0) * f, y0 + (goal["y"] - y0) * f
            fb = T[f"{NAV}_Feedback"](
                current_pose=pose_stamped(self.x, self.y, 0.0, self.frame),
                navigation_time=T["builtin_interfaces/msg/Duration"](sec=i, nanosec=0),
                estimated_time_remaining=T["builtin_interfaces/msg/Duration"](sec=self.steps - i, nanosec=0),
                number_of_recoveries=0, distance_remaining=float(math.hypot(goal["x"] - self.x, goal["y"] - self.y)))
            self.put(self.s, self.feedback_key, wire.ser(T[f"{NAV}_FeedbackMessage"](goal_id=T[
                "unique_identifier_msgs/msg/UUID"](uuid=np.frombuffer(gid, dtype=np.uint8).copy()), feedback=fb),
                f"{NAV}_FeedbackMessage"))
            self.report(event="feedback", x=self.x, y=self.y, silent=goal["silent"])
            if not goal["silent"]:
                self.put_pose()
            if i >= self.steps:
                goal["status"] = 4
            time.sleep(0.05)  # the robot's own pace of motion (it is the world here, not a sync)
        self.put_status()
        self.finish(gid)

    def on_result(self, query: Any) -> None:
        gid = bytes(wire.de(query.payload.to_bytes(), f"{NAV}_GetResult_Request").goal_id.uuid)
        with self.lock:
            self.results.setdefault(gid, []).append(query)
            done = self.goals.get(gid, {}).get("status", 2) != 2
        if done:
            self.finish(gid)

    def finish(self, gid: bytes) -> None:
        with self.lock:
            status = self.goals.get(gid, {}).get("status", 0)
            waiting = self.results.pop(gid, []) if status != 2 else []
        for q in waiting:
            self.reply(q, T[f"{NAV}_GetResult_Response"](status=status, result=T[f"{NAV}_Result"](
                error_code=0, error_msg="")), f"{NAV}_GetResult_Response")
            q.drop()
            self.report(event="result", status=status)

    def on_cancel(self, query: Any) -> None:
        req = wire.de(query.payload.to_bytes(), "action_msgs/srv/CancelGoal_Request")
        gid = bytes(req.goal_info.goal_id.uuid)
        key = str(query.key_expr)
        goal = self.goals.get(gid)
        ok = goal is not None and goal["status"] == 2
        if ok and goal is not None:
            goal["status"] = 5
        self.report(event="cancel", ok=ok, hash_ok=key.endswith(wire.CANCEL_GOAL_HASH))
        self.reply(query, T["action_msgs/srv/CancelGoal_Response"](
            return_code=0 if ok else 2, goals_canceling=[req.goal_info] if ok else []),
            "action_msgs/srv/CancelGoal_Response")

    # ------------------------------------------------------------------------------ doors and lifts
    def on_door(self, sample: Any) -> None:
        r = wire.de(sample.payload.to_bytes(), "rmf_door_msgs/msg/DoorRequest")
        self.report(event="door", door=str(r.door_name), mode=int(r.requested_mode.value), by=str(r.requester_id))
        self.put(self.s, self.door_key, wire.ser(T["rmf_door_msgs/msg/DoorState"](
            door_time=stamp(time.time_ns()), door_name=r.door_name, current_mode=r.requested_mode),
            "rmf_door_msgs/msg/DoorState"))

    def lift_state(self, name: str, dest: str) -> None:
        lf = self.lift
        self.put(self.s, self.lift_key, wire.ser(T["rmf_lift_msgs/msg/LiftState"](
            lift_time=stamp(time.time_ns()), lift_name=name, available_floors=["L1", "L2", "L3"],
            current_floor=lf["floor"], destination_floor=dest, door_state=lf["door"], motion_state=lf["motion"],
            available_modes=np.array([1, 2], dtype=np.uint8), current_mode=2, session_id=lf["session"]),
            "rmf_lift_msgs/msg/LiftState"))

    def on_lift(self, sample: Any) -> None:
        r = wire.de(sample.payload.to_bytes(), "rmf_lift_msgs/msg/LiftRequest")
        self.report(event="lift", lift=str(r.lift_name), type=int(r.request_type), floor=str(r.destination_floor),
            session=str(r.session_id))
        lf = self.lift
        if r.request_type == 0:
            lf.update(session="", door=0)
            self.lift_state(r.lift_name, lf["floor"])
            return
        lf["session"] = str(r.session_id)
        if r.destination_floor != lf["floor"]:
            lf.update(door=0, motion=1)
            self.lift_state(r.lift_name, r.destination_floor)
        lf.update(floor=str(r.destination_floor), door=2, motion=0)
        self.lift_state(r.lift_name, lf["floor"])

    def close(self) -> None:
        """End every goal still moving, wait for their threads, then undeclare (in that order: a
        thread must not publish on a publisher being undeclared)."""
        with self.lock:
            for g in self.goals.values():
                if g["status"] == 2:
                    g["status"] = 6  # aborted: the robot goes down
        for t in self.threads:
            t.join(10)
        with self.io:
            self.closed = True
        for h in reversed(self.h):
            h.undeclare()
        self.pose_pub.undeclare()
        self.status_pub.undeclare()


