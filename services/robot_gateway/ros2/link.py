"""One robot's ROS 2 entities on an open Zenoh session (the session is duck-typed; the two
zenoh-ext calls are in adapter.py): the node and its liveliness tokens, the pose subscription
with its transient-local history, the NavigateToPose action client, and the Open-RMF door and
lift topics. Keys are keys.py's; payloads msgs.py's. Every callback runs on a Zenoh thread and
only stores what it got and notifies `changed`.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from services.common.logs import get_logger, kv

from . import msgs
from .adapter import history_subscriber, service_call
from .cdr import (
    CANCEL_GOAL,
    DOOR_REQUEST,
    DOOR_STATE,
    FEEDBACK_MSG,
    GET_RESULT,
    LIFT_REQUEST,
    LIFT_STATE,
    SEND_GOAL,
    STATUS_ARRAY,
)
from .config import Convention, Ros2Config, Ros2Error
from .keys import (
    Entity,
    Kind,
    Qos,
    action_name,
    attachment,
    fqn,
    gid_for,
    liveliness_token,
    node_token,
    parse_attachment,
    topic_key,
    type_of_key,
)

__all__ = ["Ros2Link", "GoalHandle", "GoalStatus", "entities"]

log = get_logger("robot_gateway.ros2")


class GoalStatus:
    """action_msgs/msg/GoalStatus values."""

    UNKNOWN, ACCEPTED, EXECUTING, CANCELING, SUCCEEDED, CANCELED, ABORTED = range(7)
    TERMINAL = (SUCCEEDED, CANCELED, ABORTED)
    NAMES = ("unknown", "accepted", "executing", "canceling", "succeeded", "canceled", "aborted")


@dataclasses.dataclass
class GoalHandle:
    """A NavigateToPose goal as the client knows it (mutable: the Zenoh threads fill it in)."""

    goal_id: bytes
    accepted: bool = False
    status: int = GoalStatus.UNKNOWN
    error_code: int = 0
    error_msg: str = ""
    feedback: msgs.Feedback | None = None
    feedbacks: int = 0

    @property
    def done(self) -> bool:
        return self.status in GoalStatus.TERMINAL


def entities(cfg: Ros2Config) -> list[Entity]:
    """What the driver declares for one robot, as `ros2 topic list` / `ros2 action list` show it."""
    a = cfg.action
    out = [Entity(kind=Kind.SUBSCRIPTION, name=cfg.pose_topic, typename=cfg.pose_type,
                  qos=Qos(depth=1, transient_local=True)),
           Entity(kind=Kind.CLIENT, name=action_name(a, "send_goal"), typename=SEND_GOAL),
           Entity(kind=Kind.CLIENT, name=action_name(a, "cancel_goal"), typename=CANCEL_GOAL),
           Entity(kind=Kind.CLIENT, name=action_name(a, "get_result"), typename=GET_RESULT),
           Entity(kind=Kind.SUBSCRIPTION, name=action_name(a, "feedback"), typename=FEEDBACK_MSG),
           Entity(kind=Kind.SUBSCRIPTION, name=action_name(a, "status"), typename=STATUS_ARRAY,
                  qos=Qos(depth=1, transient_local=True))]
    if cfg.rmf.enabled:
        r = cfg.rmf
        out += [Entity(kind=Kind.PUBLISHER, name=r.door_requests, typename=DOOR_REQUEST),
                Entity(kind=Kind.SUBSCRIPTION, name=r.door_states, typename=DOOR_STATE),
                Entity(kind=Kind.PUBLISHER, name=r.lift_requests, typename=LIFT_REQUEST),
                Entity(kind=Kind.SUBSCRIPTION, name=r.lift_states, typename=LIFT_STATE)]
    return out


class Ros2Link:
    """`with Ros2Link(session, Ros2Config(namespace="/robot1")) as link: h = link.send_goal(3, 4, 0)`."""

    def __init__(self, session: Any, cfg: Ros2Config | None = None, *, node_id: int = 0,
                 ids: Iterator[int] | None = None, clock: Callable[[], int] = time.time_ns,
                 goal_ids: Callable[[], bytes] = lambda: os.urandom(16), service_timeout: float = 10.0) -> None:
        cfg = cfg or Ros2Config()
        self.session, self.cfg, self.clock, self.goal_ids = session, cfg, clock, goal_ids
        self.node_id = node_id
        self.ids = ids if ids is not None else itertools.count(node_id + 1)
        self.service_timeout = service_timeout
        self.changed = threading.Condition()
        self.errors = 0  # samples that did not decode
        self.goals: dict[bytes, GoalHandle] = {}
        self.doors: dict[str, msgs.DoorStateMsg] = {}
        self.lifts: dict[str, msgs.LiftStateMsg] = {}
        self.on_pose: Callable[[msgs.StampedPose], None] | None = None
        self.on_feedback: Callable[[msgs.Feedback], None] | None = None
        self._pose: msgs.StampedPose | None = None
        self._pose_at = 0.0
        self._seq = itertools.count(1)
        self._handles: list[Any] = []
        self.gid = gid_for(f"{cfg.namespace}/{cfg.node}")
        self.pose_name = fqn(cfg.pose_topic, cfg.namespace)
        a = cfg.action
        self.keys = {part: topic_key(action_name(a, part), t, cfg) for part, t in
                     (("send_goal", SEND_GOAL), ("cancel_goal", CANCEL_GOAL), ("get_result", GET_RESULT),
                      ("feedback", FEEDBACK_MSG), ("status", STATUS_ARRAY))}
        if cfg.rmf.enabled:
            r = cfg.rmf
            self.keys |= {"door_requests": topic_key(r.door_requests, DOOR_REQUEST, cfg),
                          "door_states": topic_key(r.door_states, DOOR_STATE, cfg),
                          "lift_requests": topic_key(r.lift_requests, LIFT_REQUEST, cfg),
                          "lift_states": topic_key(r.lift_states, LIFT_STATE, cfg)}
        self.tokens: list[str] = []

    # -------------------------------------------------------------------------------- lifecycle
    def start(self) -> Ros2Link:
        cfg, s = self.cfg, self.session
        rmw = cfg.convention is Convention.RMW_ZENOH
        pose_key = (f"{cfg.domain}/{self.pose_name[1:]}/*/*" if rmw else topic_key(cfg.pose_topic, cfg.pose_type, cfg))
        subs: list[tuple[str, Callable[[Any], None], int]] = [
            (pose_key, self._on_pose, 1), (self.keys["feedback"], self._on_feedback, 0),
            (self.keys["status"], self._on_status, 1)]
        if cfg.rmf.enabled:
            subs += [(self.keys["door_states"], self._on_door, 0), (self.keys["lift_states"], self._on_lift, 0)]
        for key, cb, depth in subs:
            self._handles.append(history_subscriber(s, key, cb, depth) if depth and rmw
                                 else s.declare_subscriber(key, cb))
        if rmw:
            sid = str(s.zid())
            self.tokens = [node_token(cfg, sid, self.node_id)]
            self.tokens += [liveliness_token(cfg, sid, self.node_id, next(self.ids), e) for e in entities(cfg)]
            self._handles += [s.liveliness().declare_token(t) for t in self.tokens]
        return self

    def __enter__(self) -> Ros2Link:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        for h in reversed(self._handles):
            h.undeclare()
        self._handles = []

    def _notify(self) -> None:
        with self.changed:
            self.changed.notify_all()

    def _attachment(self) -> dict[str, Any]:
        if self.cfg.convention is not Convention.RMW_ZENOH:
            return {}
        return {"attachment": attachment(next(self._seq), self.clock(), self.gid)}

    # -------------------------------------------------------------------------------- the pose
    def _on_pose(self, sample: Any) -> None:
        typename = type_of_key(str(sample.key_expr)) or self.cfg.pose_type
        try:
            pose = msgs.decode_pose(sample.payload.to_bytes(), typename, self.cfg.distro)
        except Ros2Error:
            self.errors += 1
            return
        with self.changed:
            self._pose, self._pose_at = pose, time.monotonic()
            self.changed.notify_all()
        if self.on_pose is not None:
            self.on_pose(pose)

    def pose(self) -> msgs.StampedPose | None:
        """The last pose the robot published on its pose topic, None before the first."""
        with self.changed:
            return self._pose

    def pose_age(self) -> float:
        with self.changed:
            return time.monotonic() - self._pose_at if self._pose is not None else float("inf")

    # -------------------------------------------------------------------------------- the action
    def _call(self, part: str, payload: bytes, timeout: float) -> bytes:
        """A blocking service call: the reply's payload, or Ros2Error naming the service."""
        done = threading.Event()
        got: list[tuple[bytes | None, str]] = []

        def on_reply(data: bytes | None, att: bytes | None, err: str) -> None:
            if att is not None:
                try:
                    parse_attachment(att)
                except Ros2Error:
                    err = err or "a reply without rmw_zenoh's attachment"
            got.append((data, err))
            done.set()

        service_call(self.session, self.keys[part], payload, self._attachment().get("attachment", b""), timeout,
                     on_reply)
        name = fqn(action_name(self.cfg.action, part), self.cfg.namespace)
        if not done.wait(timeout):
            raise Ros2Error(f"no answer from {name} within {timeout:.0f} s: is Nav2's bt_navigator running "
                            f"in ROS_DOMAIN_ID {self.cfg.domain}?")
        data, err = got[0]
        if data is None:
            raise Ros2Error(f"{name} answered with an error: {err}")
        return data

    def send_goal(self, x: float, y: float, yaw: float, frame: str | None = None) -> GoalHandle:
        """Send a NavigateToPose goal and ask for its result; Ros2Error if the server does not answer."""
        d = self.cfg.distro
        h = GoalHandle(goal_id=self.goal_ids())
        with self.changed:
            for gid in [g for g, old in self.goals.items() if old.done]:  # ended goals: nothing more comes
                del self.goals[gid]
            self.goals[h.goal_id] = h
        try:
            reply = self._call("send_goal", msgs.encode_send_goal(h.goal_id, x, y, yaw, frame or self.cfg.frame_id,
                                                                  self.clock(), d), self.service_timeout)
        except Ros2Error:
            with self.changed:
                self.goals.pop(h.goal_id, None)
            raise
        h.accepted = msgs.decode_send_goal_reply(reply, d)
        if not h.accepted:
            with self.changed:
                h.status = GoalStatus.ABORTED
                h.error_msg = "the goal was rejected"
                self.changed.notify_all()
            return h
        with self.changed:
            h.status = max(h.status, GoalStatus.ACCEPTED)

        def on_result(data: bytes | None, _att: bytes | None, err: str) -> None:
            with self.changed:
                if data is None:
                    h.error_msg = err
                else:
                    try:
                        h.status, h.error_code, h.error_msg = msgs.decode_result_reply(data, d)
                    except Ros2Error as exc:
                        h.error_msg = exc.message
                        h.status = GoalStatus.ABORTED
                self.changed.notify_all()

        service_call(self.session, self.keys["get_result"], msgs.encode_get_result(h.goal_id, d),
                     self._attachment().get("attachment", b""), 24 * 3600.0, on_result)
        return h

    def cancel_goal(self, h: GoalHandle, timeout: float = 2.0) -> bool:
        """Ask Nav2 to cancel a goal; True if it is canceling (or already done). Short: it runs
        when a task is cancelled or the gateway stops, which must not wait on a robot that is gone."""
        if h.done:
            return True
        try:
            code, goals = msgs.decode_cancel_reply(
                self._call("cancel_goal", msgs.encode_cancel(h.goal_id, 0, self.cfg.distro),
                           min(timeout, self.service_timeout)),
                self.cfg.distro)
        except Ros2Error as exc:
            log.warning("cancel failed", extra=kv(goal=h.goal_id.hex(), error=exc.message))
            return False
        return code == 0 and h.goal_id in goals

    def _on_feedback(self, sample: Any) -> None:
        try:
            fb = msgs.decode_feedback(sample.payload.to_bytes(), self.cfg.distro)
        except Ros2Error:
            self.errors += 1
            return
        with self.changed:
            h = self.goals.get(fb.goal_id)
            if h is None:
                return  # another client's goal
            h.feedback, h.feedbacks = fb, h.feedbacks + 1
            h.status = max(h.status, GoalStatus.EXECUTING) if not h.done else h.status
            self.changed.notify_all()
        if self.on_feedback is not None:
            self.on_feedback(fb)

    def _on_status(self, sample: Any) -> None:
        try:
            statuses = msgs.decode_status(sample.payload.to_bytes(), self.cfg.distro)
        except Ros2Error:
            self.errors += 1
            return
        with self.changed:
            for gid, st in statuses:
                h = self.goals.get(gid)
                if h is not None and not h.done and st not in GoalStatus.TERMINAL:
                    h.status = st  # terminal states come with the result (and its error code)
            self.changed.notify_all()

    # -------------------------------------------------------------------------------- doors and lifts
    def _put(self, key: str, data: bytes) -> None:
        self.session.put(self.keys[key], data, encoding="application/cdr", **self._attachment())

    def request_door(self, door: str, mode: int, requester: str) -> None:
        self._put("door_requests", msgs.encode_door_request(door, mode, requester, self.clock(), self.cfg.distro))

    def request_lift(self, lift: str, session: str, request_type: int, floor: str, door_state: int) -> None:
        self._put("lift_requests", msgs.encode_lift_request(lift, session, request_type, floor, door_state,
                                                            self.clock(), self.cfg.distro))

    def _on_door(self, sample: Any) -> None:
        try:
            st = msgs.decode_door_state(sample.payload.to_bytes(), self.cfg.distro)
        except Ros2Error:
            self.errors += 1
            return
        with self.changed:
            self.doors[st.door] = st
            self.changed.notify_all()

    def _on_lift(self, sample: Any) -> None:
        try:
            st = msgs.decode_lift_state(sample.payload.to_bytes(), self.cfg.distro)
        except Ros2Error:
            self.errors += 1
            return
        with self.changed:
            self.lifts[st.lift] = st
            self.changed.notify_all()
