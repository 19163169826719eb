"""Messages of the fleet dispatcher: tasks submitted without a robot, allocations, task states.

A client submits a `SubmitRequest` (a task as in `tosm.PlanRequest`, but the robot is optional)
to `<ns>/fleet/submit`; the dispatcher asks the planner what the task costs each robot from where
that robot will be when its queue ahead is done, gives it to the robot that finishes it soonest,
and answers with a `SubmitReply` naming the robot and why (every robot considered, each with its
cost or its obstacle). `<ns>/fleet/allocate` answers the same question for a batch without
changing anything. Every change of a task's state is put on `<ns>/fleet/events/<task_id>`.
Times are seconds on the dispatcher's clock (the site's simulated seconds when it runs a
simulated fleet), never wall-clock dates.
"""

from __future__ import annotations

import enum

from .base import Message, message, record
from .keys import KeyInfo, KeyKind, register_key_rows
from .messages import TaskKind

__all__ = [
    "SubmitStatus", "Obstacle", "Candidate", "SubmitRequest", "SubmitReply", "AllocateRequest", "Objective",
    "AllocationMethod", "Slot", "RobotOrder", "Unassignable", "AllocateReply", "FleetTaskState", "StateChange",
    "FleetTask", "StoredFleetTask", "TasksRequest", "TaskList", "FleetEvent", "FleetCancelRequest", "FleetCancelReply",
    "fleet_key_rows", "fleet_key", "fleet_events_key",
]


class SubmitStatus(enum.StrEnum):
    ASSIGNED = "assigned"  # a robot was chosen; estimates say when it starts and ends
    QUEUED = "queued"  # accepted, but no robot that can do it is on the bus now; assigned when one is
    REFUSED = "refused"  # no robot of the site can do it: `candidates` say why, robot by robot


class Obstacle(enum.StrEnum):
    """What stops one robot from doing one task (the planner's reason, sorted into kinds)."""

    AREA = "area"  # a place of the task is outside the robot's working area
    DOOR = "door"  # a closed door, or a doorway the robot may not pass
    ELEVATOR = "elevator"  # an elevator the robot cannot open or use
    WIDTH = "width"  # an entrance narrower than the robot's footprint
    STAIRS = "stairs"  # a stair on the way and a robot that cannot climb stairs
    HOURS = "hours"  # a place outside its hours at the task's time
    UNKNOWN_PLACE = "unknown_place"  # a place no robot of the site knows
    BLOCKED = "blocked"  # a place reported blocked
    ROUTE = "route"  # no route for another reason (a cut connection, ...)
    TASK = "task"  # the task itself is malformed for this robot (no goal, a doorway as goal, ...)
    ROBOT = "robot"  # the robot is unknown, off the bus, or has no velocity
    OTHER = "other"


@record
class Candidate:
    """One robot considered for one task: its estimates when it can, its obstacle when it cannot."""

    robot: str
    feasible: bool
    start: float | None = None  # when it could start (its queue ahead done)
    finish: float | None = None
    duration: float | None = None  # the planner's optimal duration from where it will be
    from_place: str = ""  # where it would start the task from
    obstacle: Obstacle | None = None
    subject: str = ""  # the place, door or elevator in the way, when the reason names one
    reason: str = ""
    also: tuple[Obstacle, ...] = ()  # further obstacles the reason names (other ways, each cut too)
    planned: bool = True  # False: not asked, as it cannot finish before the chosen robot (`reason` says)


@message("tosm.SubmitRequest")
class SubmitRequest(Message):
    """A task for the fleet. As `tosm.PlanRequest`; `robot` empty lets the dispatcher choose.

    `priority`: higher first (a robot's queue is ordered by it, first come first served within one
    level). `id`: the client's idempotency key (the same id twice is one task). `deadline`: the
    latest finish (s, dispatcher clock) the client wants; a task that cannot meet it is still
    assigned, and the reply says by how much it will be late."""

    task: TaskKind
    robot: str = ""
    goal: str | None = None
    stuff: str | None = None
    pickup: str | None = None
    places: tuple[str, ...] = ()
    region: str | None = None
    return_home: bool = False
    assigned_at: float | None = None
    priority: int = 0
    id: str = ""
    deadline: float | None = None


@message("tosm.SubmitReply")
class SubmitReply(Message):
    """Where a submitted task went and why: every robot considered, with its cost or its obstacle."""

    task_id: str
    status: SubmitStatus
    robot: str = ""
    estimate_start: float | None = None
    estimate_finish: float | None = None
    reason: str = ""
    candidates: tuple[Candidate, ...] = ()
    duplicate: bool = False  # the client id was seen before: this is that task's reply


@message("tosm.AllocateRequest")
class AllocateRequest(Message):
    """A dry run: how would these tasks be shared out now? Nothing changes.

    `robots` limits the robots considered (default: every live robot); `idle` plans as if every
    robot were free now at its current place (default: after the tasks it already has)."""

    tasks: tuple[SubmitRequest, ...]
    robots: tuple[str, ...] = ()
    idle: bool = False


class Objective(enum.StrEnum):
    # lexicographic: fewest missed deadlines, then the smallest makespan (the last finish), then the
    # smallest total (the sum of the finish times); a robot runs higher priorities first
    DEADLINES_MAKESPAN_TOTAL = "deadlines_makespan_total"


class AllocationMethod(enum.StrEnum):
    EXACT = "exact"  # branch and bound over assignments and orders: proven optimal for the objective
    REGRET = "regret"  # regret-based insertion (large batches): no optimality proof


@record
class Slot:
    task: str  # the task's client id, or `#<index>` in the batch when it has none
    start: float
    finish: float
    duration: float
    from_place: str = ""
    to_place: str = ""
    late: float = 0.0  # seconds past its deadline (0: on time or no deadline)


@record
class RobotOrder:
    robot: str
    slots: tuple[Slot, ...] = ()
    available: float = 0.0  # when the robot is free of the work it already has


@record
class Unassignable:
    task: str
    reason: str
    candidates: tuple[Candidate, ...] = ()


@message("tosm.AllocateReply")
class AllocateReply(Message):
    """An assignment of every assignable task to a robot, an order per robot, and its objective value."""

    orders: tuple[RobotOrder, ...]
    makespan: float
    total: float
    objective: Objective = Objective.DEADLINES_MAKESPAN_TOTAL
    method: AllocationMethod = AllocationMethod.EXACT
    missed_deadlines: int = 0
    unassignable: tuple[Unassignable, ...] = ()
    now: float = 0.0
    plans: int = 0  # plans asked from the planner (each robot, start and task once)


class FleetTaskState(enum.StrEnum):
    QUEUED = "queued"  # in the pool: no robot yet
    ASSIGNED = "assigned"  # in a robot's queue
    EXECUTING = "executing"  # the robot is doing it
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


@record
class StateChange:
    state: FleetTaskState
    at: float
    robot: str = ""
    reason: str = ""


@record
class FleetTask:
    """One task of the dispatcher's table with the history of its states."""

    task_id: str
    request: SubmitRequest
    state: FleetTaskState
    robot: str = ""
    submitted_at: float = 0.0
    updated_at: float = 0.0
    estimate_start: float | None = None
    estimate_finish: float | None = None
    reason: str = ""
    attempts: int = 0  # robots it was started on
    history: tuple[StateChange, ...] = ()


@message("tosm.StoredFleetTask")
class StoredFleetTask(Message):
    """One task as the dispatcher keeps it in its durable store (not sent on the bus): the listed
    task and what the dispatcher needs besides to go on after a restart."""

    number: int  # its place in the order of submission (the n of its id `<prefix>-<n>`)
    task: FleetTask
    reply: SubmitReply | None = None  # the first submit's reply (a repeated client id gets it again)
    excluded: tuple[str, ...] = ()  # robots that failed or refused it
    from_place: str = ""
    end_place: str = ""
    seq: int = 0  # of its last event
    cancelling: bool = False


@message("tosm.TasksRequest")
class TasksRequest(Message):
    """Which tasks to list: by id, by state, by robot (each empty: all)."""

    task_ids: tuple[str, ...] = ()
    states: tuple[FleetTaskState, ...] = ()
    robot: str = ""


@message("tosm.TaskList")
class TaskList(Message):
    """The dispatcher's tasks, oldest first, and the live robots it knows."""

    tasks: tuple[FleetTask, ...]
    now: float = 0.0
    robots: tuple[str, ...] = ()


@message("tosm.FleetEvent")
class FleetEvent(Message):
    """A task changed state (or its robot or estimates changed); `final` on its last event."""

    task_id: str
    seq: int
    state: FleetTaskState
    at: float
    robot: str = ""
    previous_robot: str = ""  # set when the task moved from one robot to another
    reason: str = ""
    estimate_start: float | None = None
    estimate_finish: float | None = None
    final: bool = False


@message("tosm.FleetCancelRequest")
class FleetCancelRequest(Message):
    task_id: str
    reason: str = ""


@message("tosm.FleetCancelReply")
class FleetCancelReply(Message):
    task_id: str
    cancelled: bool
    state: FleetTaskState | None = None
    reason: str = ""


def fleet_key(ns: str, leaf: str) -> str:
    """`<ns>/fleet/<leaf>`: submit, allocate, tasks, cancel, or `events/<task_id>`."""
    return f"{ns}/fleet/{leaf}"


def fleet_events_key(ns: str, task_id: str) -> str:
    return fleet_key(ns, f"events/{task_id}")


def fleet_key_rows(ns: str) -> tuple[KeyInfo, ...]:
    mp = "application/msgpack"
    d = "dispatcher"
    return (
        KeyInfo(key=f"{ns}/fleet/submit", kind=KeyKind.QUERYABLE, payload="tosm.SubmitRequest -> tosm.SubmitReply",
                encoding=mp, declared_by=d),
        KeyInfo(key=f"{ns}/fleet/allocate", kind=KeyKind.QUERYABLE, payload="tosm.AllocateRequest -> tosm.AllocateReply",
                encoding=mp, declared_by=d),
        KeyInfo(key=f"{ns}/fleet/tasks", kind=KeyKind.QUERYABLE, payload="(empty or tosm.TasksRequest) -> tosm.TaskList",
                encoding=mp, declared_by=d),
        KeyInfo(key=f"{ns}/fleet/cancel", kind=KeyKind.QUERYABLE,
                payload="tosm.FleetCancelRequest -> tosm.FleetCancelReply", encoding=mp, declared_by=d),
        KeyInfo(key=f"{ns}/fleet/events/<task_id>", kind=KeyKind.PUT, payload="tosm.FleetEvent", encoding=mp,
                declared_by=d),
    )


register_key_rows(60, fleet_key_rows)
