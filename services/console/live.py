"""What the bus says now, and its fan-out to every open page, without I/O.

The adapter hands every message it receives to `LiveState.apply`, which keeps the latest pose of
each robot, the plan it executes (the planner's intent for its task, not for a cost estimate), the
behavior it is executing, and each task's re-plans with their reasons, and returns the events the
page gets. `Hub` fans events out to the
subscribers (one per open event stream); each subscriber bounds its own queue, so a slow page
loses its oldest events rather than growing the console. Memory is bounded: the re-plan record
keeps the newest `MAX_TASKS` tasks.
"""

from __future__ import annotations

import collections
import dataclasses
import itertools
import threading
from collections.abc import Callable
from typing import Any

from schemas import BehaviorSequence, ChangeKind, MapChanged, Message
from schemas.fleet import FleetEvent
from schemas.robot import RobotState, TaskEvent, TaskEventKind

from .core import message_json
from .sitemap import plan_places

__all__ = ["LiveState", "Hub", "Event", "MAX_TASKS"]

Event = dict[str, Any]  # {"type": ..., "data": ...}: one Server-Sent Event
MAX_TASKS = 2000


class LiveState:
    """The latest of everything the page shows live. Thread-safe (Zenoh calls from many threads)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.poses: dict[str, RobotState] = {}
        self.intents: dict[str, BehaviorSequence] = {}  # the plan each robot is executing
        self._latest: dict[str, BehaviorSequence] = {}  # the newest intent, dry runs included
        self._awaiting: set[str] = set()  # robots whose task was planned before its intent came
        self.behavior: dict[str, dict[str, Any]] = {}  # robot -> {task_id, index, behavior}
        self.replans: collections.OrderedDict[str, list[dict[str, Any]]] = collections.OrderedDict()
        self.revision = 0

    def apply(self, msg: Message) -> list[Event]:
        """The events the page gets for one bus message (often one, none for a dry run's intent)."""
        with self._lock:
            if isinstance(msg, RobotState):
                self.poses[msg.robot] = msg
                return [{"type": "robot_state", "data": message_json(msg)}]
            if isinstance(msg, BehaviorSequence):
                if msg.robot in self._awaiting:
                    self._awaiting.discard(msg.robot)
                    return [self._promote(msg)]
                self._latest[msg.robot] = msg
                return []
            if isinstance(msg, TaskEvent):
                return self._task_event(msg)
            if isinstance(msg, FleetEvent):
                return [{"type": "fleet_event", "data": message_json(msg)}]
            if isinstance(msg, MapChanged):
                self.revision = max(self.revision, msg.revision)
                return [{"type": "map_changed", "data": message_json(msg)}, *self._located(msg)]
        return []

    def _intent(self, msg: BehaviorSequence) -> dict[str, Any]:
        return {"robot": msg.robot, "status": msg.status.value, "revision": msg.revision,
                "behaviors": [list(b) for b in msg.behaviors], "places": plan_places(msg.behaviors),
                "duration": msg.duration, "reason": msg.reason}

    def _located(self, msg: MapChanged) -> list[Event]:
        """The map's word on where a robot is (a state put during a move names the place the robot
        left, the gateway's state after the action names where it arrived; the map may say so first)."""
        out: list[Event] = []
        for c in msg.changes:
            pose = self.poses.get(c.subject)
            if c.kind is ChangeKind.ROBOT_LOCATED and c.place and pose is not None and pose.place != c.place:
                self.poses[c.subject] = pose = dataclasses.replace(pose, place=c.place)
                out.append({"type": "robot_state", "data": message_json(pose)})
        return out

    def _promote(self, msg: BehaviorSequence) -> Event:
        self.intents[msg.robot] = msg
        return {"type": "plan", "data": {"robot": msg.robot, "plan": self._intent(msg)}}

    def _task_event(self, e: TaskEvent) -> list[Event]:
        # The planner puts an intent on every plan, the dispatcher's cost estimates too; the one a
        # robot executes is the newest before its task's `planned` event (the planner puts it before
        # it replies, the gateway tells after), or the first after when it came late.
        extra: Event | None = None
        if e.kind is TaskEventKind.PLANNED and e.status.value.startswith("solved"):
            latest = self._latest.pop(e.robot, None)
            if latest is not None:
                extra = self._promote(latest)
            else:
                self._awaiting.add(e.robot)
        elif e.final:
            self._awaiting.discard(e.robot)
            if self.intents.pop(e.robot, None) is not None:
                extra = {"type": "plan", "data": {"robot": e.robot, "plan": None}}
        if e.kind is TaskEventKind.BEHAVIOR_STARTED:
            self.behavior[e.robot] = {"task_id": e.task_id, "index": e.behavior_index, "behavior": list(e.behavior)}
        elif e.final:
            self.behavior.pop(e.robot, None)
        if e.kind in (TaskEventKind.REPLANNING, TaskEventKind.FAILURE) or (
                e.kind is TaskEventKind.PLANNED and e.round > 0):
            rec = self.replans.setdefault(e.task_id, [])
            self.replans.move_to_end(e.task_id)
            rec.append({"round": e.round, "kind": e.kind.value, "status": e.status.value, "reason": e.reason,
                        "subject": e.subject, "at": e.sim_time})
            del rec[:-50]
            while len(self.replans) > MAX_TASKS:
                self.replans.popitem(last=False)
        return [{"type": "task_event", "data": message_json(e)}, *([extra] if extra else [])]

    def robot(self, name: str) -> dict[str, Any]:
        """The live part of one robot: pose, behavior, plan (None where the bus has said nothing)."""
        with self._lock:
            pose = self.poses.get(name)
            intent = self.intents.get(name)
            return {"state": None if pose is None else message_json(pose),
                    "behavior": self.behavior.get(name),
                    "plan": None if intent is None else self._intent(intent)}

    def progress(self, robot: str, task_id: str) -> dict[str, int] | None:
        """Which behavior of how many the robot is executing for this task (None when unknown)."""
        with self._lock:
            b = self.behavior.get(robot)
            plan = self.intents.get(robot)
            if b is None or b["task_id"] != task_id or b["index"] is None or plan is None:
                return None
            return {"behavior": int(b["index"]) + 1, "of": len(plan.behaviors)}

    def task_replans(self, task_id: str) -> list[dict[str, Any]]:
        with self._lock:
            return list(self.replans.get(task_id, ()))


class Hub:
    """Fan-out of events to subscribers (callables that must not block: they enqueue)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._subs: dict[int, Callable[[Event | None], None]] = {}
        self._ids = itertools.count(1)
        self.published = 0

    def subscribe(self, deliver: Callable[[Event | None], None]) -> int:
        with self._lock:
            sid = next(self._ids)
            self._subs[sid] = deliver
            return sid

    def unsubscribe(self, sid: int) -> None:
        with self._lock:
            self._subs.pop(sid, None)

    @property
    def subscribers(self) -> int:
        with self._lock:
            return len(self._subs)

    def publish(self, event: Event) -> None:
        with self._lock:
            subs = list(self._subs.values())
            self.published += 1
        for deliver in subs:
            deliver(event)

    def close(self) -> None:
        """Tell every subscriber the stream ends (None), so that open pages' streams finish."""
        with self._lock:
            subs = list(self._subs.values())
            self._subs.clear()
        for deliver in subs:
            deliver(None)
