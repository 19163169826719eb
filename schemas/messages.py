"""Every message type of the tosmnav bus.

Frozen, keyword-only dataclasses; enums for every mode field; tuples, never lists, so values are
hashable and immutable. Names of individuals are TOSM local names (`corridor11`), never full IRIs.
"""

from __future__ import annotations

import enum

from .base import Message, message, record
from .errors import ErrorCode

__all__ = [
    "DoorState", "SensorKind",
    "ErrorReply", "TaskKind", "PlanStatus", "PlanRequest", "PlanReply", "ObstacleKind", "PlanObstacle", "ActionStep",
    "BehaviorPlan",
    "PlaceInfo", "ObjectInfo", "OnDemandDatabase", "OnDemandRequest", "OnDemandDelta", "ChangeKind", "MapChange",
    "MapUpdate", "UpdateAck", "MapChanged", "KnowledgeRevision", "BehaviorSequence", "QueryTap", "ReplyTap",
    "ServiceInfo",
]


@message("tosm.ErrorReply")
class ErrorReply(Message):
    """The payload of every `reply_err`: a code a program can switch on, a message a person can act on."""

    code: ErrorCode
    message: str
    key: str = ""


class DoorState(enum.StrEnum):
    OPEN = "open"
    CLOSED = "closed"
    AJAR = "ajar"
    UNKNOWN = "unknown"


class SensorKind(enum.StrEnum):
    """The sensor a robot checks a door with (its material decides: glass needs ultrasonic)."""

    ULTRASONIC = "ultrasonic"
    DEPTH = "depth"


# --------------------------------------------------------------------------------------- planning


class TaskKind(enum.StrEnum):
    GUIDANCE = "guidance"
    DELIVERY = "delivery"
    SURVEILLANCE = "surveillance"
    PATROL = "patrol"


class PlanStatus(enum.StrEnum):
    SOLVED_OPTIMAL = "solved_optimal"
    SOLVED_SATISFICING = "solved_satisficing"  # a plan with a known lower bound (patrols)
    # a surveillance or patrol of the places that can be reached; PlanReply.skipped names the rest
    SOLVED_PARTIAL = "solved_partial"
    UNSOLVABLE = "unsolvable"  # proven: no plan exists; `reason` says which places cut the robot off
    REFUSED = "refused"  # the request asks for something the robot may not do
    ERROR = "error"


@message("tosm.PlanRequest")
class PlanRequest(Message):
    """A task for one robot. Which place fields matter depends on `task`:

    guidance: goal. delivery: stuff, goal, optional pickup (where the stuff is; default: with the
    robot). surveillance: places (in order), return_home. patrol: region (or places), return_home.
    `start` overrides the robot's isLocatedAt; `assigned_at` (hours of the day) plans as if the task
    were assigned then (Rules 2-3) without writing it into the map.
    """

    robot: str
    task: TaskKind
    goal: str | None = None
    stuff: str | None = None
    pickup: str | None = None
    places: tuple[str, ...] = ()
    region: str | None = None
    return_home: bool = False
    start: str | None = None
    home: str | None = None  # where return_home returns to (default: the start); a re-plan keeps it
    carrying: bool = False  # delivery: the robot already holds the stuff (a re-plan after get_stuff)
    assigned_at: float | None = None
    backend: str = "tosm"
    blocked: tuple[str, ...] = ()  # extra places to avoid (a re-plan's knowledge)
    blocked_why: tuple[tuple[str, str], ...] = ()  # (place of `blocked`, what was met there), for reasons
    cut: tuple[tuple[str, str], ...] = ()  # isConnectedTo pairs removed for this request
    request_id: str = ""
    # plan on a map revision at least this new (an update's UpdateAck.revision); without it the plan
    # is made on a revision no older than the newest the knowledge service had acknowledged when the
    # request reached the planner. PlanReply.revision says which revision was used.
    min_revision: int | None = None
    # (shared place, expected wait in s) for places taken one robot at a time (elevator cars, narrow
    # doorways, single-robot places), as the reservation service predicts; the plan minimises
    # duration + waits (a busy car is avoided when another one is free). Each >= 0, a place once.
    waits: tuple[tuple[str, float], ...] = ()


@record
class ActionStep:
    """One action of a behavior, with the navigation parameters of its place."""

    name: str
    args: tuple[str, ...] = ()
    sensor: SensorKind | None = None
    max_speed: float | None = None
    inflation: float | None = None


@record
class BehaviorPlan:
    behavior: tuple[str, ...]
    start: float
    duration: float
    actions: tuple[ActionStep, ...] = ()


class ObstacleKind(enum.StrEnum):
    """What keeps a robot from a plan, as a kind a program acts on (`PlanObstacle`)."""

    AREA = "area"  # a place outside the robot's working area (places: it)
    DOOR = "door"  # a closed door (places: the doorway, objects: the door), or a doorway it may not pass
    ELEVATOR = "elevator"  # an elevator it cannot open, may not use, or that did not answer
    WIDTH = "width"  # an entrance narrower than the robot's footprint
    STAIRS = "stairs"  # a stair and a robot that cannot climb stairs
    HOURS = "hours"  # a place outside its hours at the task's time
    UNKNOWN_PLACE = "unknown_place"  # a name that is not a place the planner knows (outside the area, or not in the map)
    STUFF = "stuff"  # the stuff to deliver is not where the robot may work (objects: it)
    BLOCKED = "blocked"  # a place reported or found blocked
    CUT = "cut"  # a connection removed for the request (places: its two ends)
    NO_POSITION = "no_position"  # a place without a position on the map
    NO_WAY = "no_way"  # no connection leads there at all (places: from, to)
    TASK = "task"  # the task itself does not fit (no goal, a doorway as goal, a place listed twice, ...)
    ROBOT = "robot"  # the robot: unknown, or without a velocity


@record
class PlanObstacle:
    """One obstacle behind a refusal or a missing route, with the places and objects it names; the
    reply's `reason` says the same for a person."""

    kind: ObstacleKind
    places: tuple[str, ...] = ()
    objects: tuple[str, ...] = ()


@message("tosm.PlanReply", volatile=("timings_ms",))
class PlanReply(Message):
    """A plan and its duration, or a status with a reason a person reads and `obstacles` a program reads."""

    status: PlanStatus
    robot: str
    task: TaskKind
    behaviors: tuple[tuple[str, ...], ...] = ()
    duration: float = 0.0
    lower_bound: float | None = None
    timings_ms: dict[str, float] | None = None
    reason: str = ""
    backend: str = "tosm"
    revision: int = 0  # knowledge revision the plan was made from
    plan: tuple[BehaviorPlan, ...] = ()
    pddl_valid: bool = False
    request_id: str = ""
    skipped: tuple[tuple[str, str], ...] = ()  # (place, why) of places a partial plan leaves out
    # why there is no plan of the whole task (REFUSED, UNSOLVABLE; SOLVED_PARTIAL: why its first
    # skipped place cannot be reached), in the order `reason` names them; the first one decides
    obstacles: tuple[PlanObstacle, ...] = ()
    # the expected waits (PlanRequest.waits) the plan incurs, in s; `duration` is the time moving
    # and acting without them. The plan minimises duration + wait, and `lower_bound` bounds that sum.
    wait: float = 0.0


@message("tosm.BehaviorSequence")
class BehaviorSequence(Message):
    """A robot's current intent, published by the planner on every plan and re-plan."""

    robot: str
    revision: int
    status: PlanStatus
    behaviors: tuple[tuple[str, ...], ...] = ()
    duration: float = 0.0
    reason: str = ""
    task: TaskKind | None = None


# ------------------------------------------------------------------------------- on-demand database


@record
class PlaceInfo:
    name: str
    classes: tuple[str, ...]  # most specific asserted classes, local names
    is_leaf: bool
    inside: tuple[str, ...] = ()  # direct (asserted) parents
    x: float | None = None
    y: float | None = None
    z: float | None = None
    floor: int | None = None
    boundary: tuple[tuple[float, float], ...] = ()
    entrance_size: float | None = None
    available_start: float | None = None
    available_end: float | None = None
    can_be_opened_by_robot: bool | None = None
    blocked: bool = False
    single_robot: bool = False  # tosm:singleRobot: one robot at a time (reserved before entering)


@record
class ObjectInfo:
    name: str
    classes: tuple[str, ...]
    inside: str | None = None  # the leaf place it is inside of
    x: float | None = None
    y: float | None = None
    z: float | None = None
    material: str | None = None
    sensing: SensorKind | None = None  # implied by material
    state: DoorState | None = None  # doors


@message("tosm.OnDemandRequest")
class OnDemandRequest(Message):
    robot: str
    assigned_at: float | None = None
    # the revision of this robot's database the asker holds: the reply may then be an OnDemandDelta
    # from it (when the service still has that revision), else it is the whole OnDemandDatabase
    since: int | None = None
    min_revision: int | None = None  # refuse (STALE) to answer from an older map


@message("tosm.OnDemandDatabase", version=2, tables=("places", "objects"))
class OnDemandDatabase(Message):
    """What one robot needs to plan (the paper's section 5.2, Table 5)."""

    robot: str
    robot_classes: tuple[str, ...]
    revision: int
    velocity: float
    footprint: float | None = None
    has_manipulator: bool = False
    can_climb_stairs: bool = False  # tosm:canClimbStairs: may use Stair places
    assigned_at: float | None = None
    located_at: str | None = None
    can_working_at_asserted: tuple[str, ...] = ()
    can_working_at: tuple[str, ...] = ()  # inferred leaf places (Rule 1)
    can_not_go_through: tuple[str, ...] = ()
    # (place, what made it so: a rule's label such as "Rule 4", or "asserted") for each of the above
    can_not_go_through_why: tuple[tuple[str, str], ...] = ()
    can_not_rotate_in_place: tuple[str, ...] = ()
    places: tuple[PlaceInfo, ...] = ()
    objects: tuple[ObjectInfo, ...] = ()
    connections: tuple[tuple[str, str], ...] = ()  # isConnectedTo, each unordered pair once, sorted
    relationships: int = 0  # total relationship assertions (Table 5's "Total")


@message("tosm.OnDemandDelta", version=2, tables=("places", "objects"))
class OnDemandDelta(Message):
    """A robot's on-demand database as the change from the revision the asker holds
    (`schemas.ondemand.patch(old, delta)` gives the database; `diff(old, new)` makes the delta)."""

    robot: str
    base_revision: int
    revision: int
    head: OnDemandDatabase  # the new database without its places, objects and connections
    places: tuple[PlaceInfo, ...] = ()  # added or changed, whole records
    removed_places: tuple[str, ...] = ()
    objects: tuple[ObjectInfo, ...] = ()
    removed_objects: tuple[str, ...] = ()
    connections_added: tuple[tuple[str, str], ...] = ()
    connections_removed: tuple[tuple[str, str], ...] = ()
    # the head's fields sent empty because they equal the base's (`schemas.ondemand.KEPT`): a
    # campus robot's working places are ten thousand names that a door change leaves as they were
    kept: tuple[str, ...] = ()


# ------------------------------------------------------------------------------- map maintenance


class ChangeKind(enum.StrEnum):
    OBJECT_ADDED = "object_added"  # subject, object_class, place (optional: derived from position), x, y, z
    OBJECT_MOVED = "object_moved"  # subject, x, y, z (place re-derived or given)
    OBJECT_REIDENTIFIED = "object_reidentified"  # subject -> new_name
    OBJECT_REMOVED = "object_removed"  # subject
    DOOR_STATE = "door_state"  # subject (door), state, confidence
    PLACE_BLOCKED = "place_blocked"  # subject (leaf place)
    PLACE_CLEARED = "place_cleared"
    ROBOT_LOCATED = "robot_located"  # subject (robot), place
    TASK_ASSIGNED = "task_assigned"  # subject (robot), value (hours of the day)
    CONNECTION_REMOVED = "connection_removed"  # subject, place
    CONNECTION_ADDED = "connection_added"  # subject, place


@record
class MapChange:
    kind: ChangeKind
    subject: str
    place: str | None = None
    object_class: str | None = None
    x: float | None = None
    y: float | None = None
    z: float | None = None
    state: DoorState | None = None
    confidence: float | None = None
    value: float | None = None
    new_name: str | None = None


@message("tosm.MapUpdate")
class MapUpdate(Message):
    """A batch of changes applied atomically: all or none."""

    changes: tuple[MapChange, ...]
    source: str = ""
    request_id: str = ""


@message("tosm.UpdateAck")
class UpdateAck(Message):
    revision: int
    applied: int
    inferred_added: int = 0
    inferred_removed: int = 0
    request_id: str = ""


@message("tosm.MapChanged")
class MapChanged(Message):
    """Announced after every applied update, so that planners know their data is stale."""

    revision: int
    changes: tuple[MapChange, ...] = ()
    source: str = ""


@message("tosm.KnowledgeRevision", volatile=("epoch",))
class KnowledgeRevision(Message):
    """The knowledge service's current map revision (`<ns>/knowledge/revision`): one small reply that
    tells an asker whether the databases it holds are current, for all its robots at once. `epoch`
    names the service's process: a restarted service may reach the same revision with other content."""

    revision: int
    epoch: str = ""


# ---------------------------------------------------------------------------------- bus plumbing


@message("tosm.QueryTap")
class QueryTap(Message):
    """A query as a queryable received it (subscribers cannot see queries, so adapters tap them)."""

    qid: str
    key: str
    parameters: str = ""
    payload: bytes = b""
    encoding: str = ""
    service: str = ""


@message("tosm.ReplyTap")
class ReplyTap(Message):
    """A reply as the queryable sent it; `seq` orders the replies of a serialising service (knowledge)
    in the order its core handled them, which is the order replay must follow."""

    qid: str
    key: str
    ok: bool
    payload: bytes = b""
    encoding: str = ""
    service: str = ""
    seq: int = 0


@message("tosm.ServiceInfo")
class ServiceInfo(Message):
    service: str
    instance: str
    site: str = ""
    version: str = ""
    revision: int = 0
