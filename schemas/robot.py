"""Messages of the robot gateway: robot state, tasks, their progress events, and world changes.

A task is a `PlanRequest` sent to one robot's task key (its `request_id` names the task; the
gateway picks one when it is empty); the gateway plans it, executes it on the
robot's driver, keeps the map current and re-plans after failures, and puts a `TaskEvent` for
every step. The last event of a task has `final=True` and carries the `TaskResult`.
Times are simulated (or robot) seconds since the gateway started, never wall-clock time.
"""

from __future__ import annotations

import enum

from .base import Message, message, record
from .keys import KeyInfo, KeyKind, register_key_rows
from .messages import MapChange

__all__ = [
    "ActionStatus", "FailureReason", "ActionResult", "RobotState", "TaskReply", "CancelRequest",
    "TaskEventKind", "TaskOutcome", "TaskResult", "TaskEvent", "WorldEventKind", "WorldEvent", "WorldAck",
    "EventStatus", "robot_key_rows",
]


class ActionStatus(enum.StrEnum):
    SUCCESS = "success"
    FAILED = "failed"


class FailureReason(enum.StrEnum):
    BLOCKED = "blocked"  # subject: the place the robot could not enter
    DOOR_CLOSED = "door_closed"  # subject: the door
    ELEVATOR_UNREACHABLE = "elevator_unreachable"  # subject: the elevator
    TIMEOUT = "timeout"  # subject: the action's target
    CANCELLED = "cancelled"
    OCCUPIED = "occupied"  # subject: the single-robot place (car, narrow doorway) another robot is in


@record
class ActionResult:
    """What one driver command did. `observations` are map changes the robot's sensing saw."""

    action: str
    args: tuple[str, ...] = ()
    status: ActionStatus = ActionStatus.SUCCESS
    reason: FailureReason | None = None
    subject: str = ""
    message: str = ""
    started: float = 0.0
    ended: float = 0.0
    place: str = ""  # the robot's leaf place when the action ended
    observations: tuple[MapChange, ...] = ()


@message("tosm.RobotState")
class RobotState(Message):
    robot: str
    x: float
    y: float
    z: float
    yaw: float  # radians, counter-clockwise from +x
    place: str  # current leaf place
    floor: int | None = None
    sim_time: float = 0.0
    driver: str = "sim"


@message("tosm.TaskReply")
class TaskReply(Message):
    robot: str
    task_id: str
    accepted: bool
    reason: str = ""


@message("tosm.CancelRequest")
class CancelRequest(Message):
    robot: str
    task_id: str = ""  # "" cancels whatever the robot is doing


class TaskEventKind(enum.StrEnum):
    ACCEPTED = "accepted"
    PLANNED = "planned"  # a plan (or a re-plan) came back: status, behaviors, reason
    BEHAVIOR_STARTED = "behavior_started"
    ACTION_STARTED = "action_started"
    ACTION_DONE = "action_done"
    BEHAVIOR_DONE = "behavior_done"
    MAP_UPDATED = "map_updated"
    FAILURE = "failure"  # an action failed: reason, subject
    REPLANNING = "replanning"
    WAITING = "waiting"  # for a shared place (subject: the places; reason: who holds them, since when, how many ahead)
    RESERVED = "reserved"  # the shared places of the next stretch are the robot's (status: granted, or unreserved
    # when no reservation service is on the bus and the robot goes on alone)
    RELEASED = "released"  # given back after leaving them
    FINISHED = "finished"


class TaskOutcome(enum.StrEnum):
    SUCCEEDED = "succeeded"
    NO_PLAN = "no_plan"  # the planner proved there is no plan (reason says what cuts the robot off) or refused
    CANCELLED = "cancelled"
    FAILED = "failed"  # the robot could not go on (stuck, driver error): reason says why


@record
class TaskResult:
    robot: str
    task_id: str
    outcome: TaskOutcome
    reason: str = ""
    place: str = ""  # where the robot ended
    behaviors_done: tuple[tuple[str, ...], ...] = ()
    plans: int = 0  # plans requested, the first included
    replans: int = 0
    planned_duration: float = 0.0  # the first plan's duration, seconds
    sim_duration: float = 0.0  # simulated seconds from start to end
    lost_time: float = 0.0  # simulated seconds spent on behaviors that failed, and backing out of them
    failures: tuple[tuple[str, str], ...] = ()  # (reason, subject) of each failure, in order


class EventStatus(enum.StrEnum):
    """A TaskEvent's `status`, by its kind: planned -> the plan's PlanStatus; action_done and
    behavior_done -> the ActionStatus; failure -> the failure's kind (what the re-plan avoids);
    map_updated -> applied or refused; finished -> the TaskOutcome; reserved -> granted or unreserved;
    waiting -> timed_out when the wait ended by its timeout. NONE where a kind has none."""

    NONE = ""
    SOLVED_OPTIMAL = "solved_optimal"
    SOLVED_SATISFICING = "solved_satisficing"
    SOLVED_PARTIAL = "solved_partial"
    UNSOLVABLE = "unsolvable"
    REFUSED = "refused"  # a plan refused, or a map update refused
    ERROR = "error"
    SUCCESS = "success"
    FAILED = "failed"  # an action or behavior failed, or the task did
    BLOCKED = "blocked"
    DOOR_CLOSED = "door_closed"
    ELEVATOR_UNAVAILABLE = "elevator_unavailable"
    APPLIED = "applied"
    SUCCEEDED = "succeeded"
    NO_PLAN = "no_plan"
    CANCELLED = "cancelled"
    GRANTED = "granted"  # reserved: a reservation granted
    TIMED_OUT = "timed_out"  # waiting / replanning: a reservation that waited past its timeout
    UNRESERVED = "unreserved"  # reserved: no reservation service answered; the robot went on without one


@message("tosm.TaskEvent")
class TaskEvent(Message):
    """One step of a robot's task as the gateway runs it; `final` marks the last (with the result)."""

    robot: str
    task_id: str
    seq: int
    kind: TaskEventKind
    sim_time: float = 0.0
    round: int = 0  # 0 for the first plan, n for the n-th re-plan
    behavior_index: int | None = None
    behavior: tuple[str, ...] = ()
    action: str = ""
    args: tuple[str, ...] = ()
    status: EventStatus = EventStatus.NONE
    reason: str = ""
    subject: str = ""
    revision: int | None = None  # knowledge revision after a map update
    final: bool = False
    result: TaskResult | None = None


class WorldEventKind(enum.StrEnum):
    PLACE_BLOCKED = "place_blocked"  # subject: leaf place (road3's boxes)
    PLACE_CLEARED = "place_cleared"
    DOOR_OPENED = "door_opened"  # subject: door (hinged doors; automatic doors follow their hours)
    DOOR_CLOSED = "door_closed"
    ELEVATOR_COMM_LOST = "elevator_comm_lost"  # subject: elevator; wireless calls fail
    ELEVATOR_COMM_RESTORED = "elevator_comm_restored"
    ROBOT_PLACED = "robot_placed"  # subject: robot, place: where the simulator puts it (idle robots only)


@message("tosm.WorldEvent")
class WorldEvent(Message):
    """A change of the simulated world. `at` (simulated seconds) schedules it; None applies it now."""

    kind: WorldEventKind
    subject: str
    at: float | None = None
    place: str = ""
    source: str = ""


@message("tosm.WorldAck")
class WorldAck(Message):
    applied: bool
    reason: str = ""
    events: int = 0  # events the world holds after this one


def robot_key_rows(ns: str) -> tuple[KeyInfo, ...]:
    mp = "application/msgpack"
    gw = "robot_gateway"
    return (
        KeyInfo(key=f"{ns}/robot/<robot>/state", kind=KeyKind.PUT_AND_LATEST, payload="tosm.RobotState (a query: the latest)",
                encoding=mp, declared_by=gw),
        KeyInfo(key=f"{ns}/robot/<robot>/task", kind=KeyKind.QUERYABLE, payload="tosm.PlanRequest -> tosm.TaskReply",
                encoding=mp, declared_by=gw),
        KeyInfo(key=f"{ns}/robot/<robot>/cancel", kind=KeyKind.QUERYABLE, payload="tosm.CancelRequest -> tosm.TaskReply",
                encoding=mp, declared_by=gw),
        KeyInfo(key=f"{ns}/robot/<robot>/events", kind=KeyKind.PUT, payload="tosm.TaskEvent", encoding=mp, declared_by=gw),
        KeyInfo(key=f"{ns}/world/events", kind=KeyKind.PUT_OR_QUERYABLE, payload="tosm.WorldEvent (-> tosm.WorldAck)",
                encoding=mp, declared_by="robot_gateway (sim driver)"),
    )


register_key_rows(50, robot_key_rows)
