"""Re-planning after a failure reported by the behavior or action planner (paper, section 5.3.1).

`apply_failure` turns (request, current place, failure, behaviors done) into the next request:
start = current place; for `blocked`, the isConnectedTo pair between the current place and the
blocked one is cut when they are directly connected (as the paper does for road3), otherwise the
place is marked blocked; for `door_closed` the doorway holding the door is marked blocked; for
`elevator_unavailable` the elevator is. Work already done is dropped from the task (a stuff
already picked up travels with the robot; inspected or checked places are not visited again).
`replan_until_done` repeats plan -> execute -> apply_failure until a plan runs through, no
plan exists, or `max_rounds` is reached.

Continuing a region patrol needs the region's planning nodes for the next request, which only
the planner's model knows: the caller passes that as `region_nodes` (the planner's
`services.planner.tasks.region_nodes`; the gateway gets it from the process that wires it up).
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from schemas.errors import ErrorCode, TosmError
from schemas.messages import OnDemandDatabase, PlanReply, PlanRequest, TaskKind

from .taxonomy import is_a

__all__ = ["FailureKind", "Failure", "apply_failure", "Execution", "ReplanResult", "replan_until_done",
           "RegionNodes", "NotADoor"]

# (database, request, region) -> the region's leaf places the robot can plan with, sorted
RegionNodes = Callable[[OnDemandDatabase, PlanRequest, str], Sequence[str]]


class NotADoor(TosmError, ValueError):
    """A door_closed failure whose subject is neither a door in a doorway nor a doorway."""

    code = ErrorCode.BAD_REQUEST


def _pair(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


class FailureKind(enum.StrEnum):
    BLOCKED = "blocked"
    DOOR_CLOSED = "door_closed"
    ELEVATOR_UNAVAILABLE = "elevator_unavailable"


@dataclass(frozen=True)
class Failure:
    kind: FailureKind
    subject: str  # the blocked place, the closed door (or its doorway), the elevator


def _doorway_of(db: OnDemandDatabase, door: str) -> str:
    for o in db.objects:
        if o.name == door and o.inside is not None:
            return o.inside
    if any(p.name == door and is_a(p.classes, "Doorway") for p in db.places):
        return door
    raise NotADoor(f"door {door} is neither a door inside a doorway nor a doorway of {db.robot}'s map")


def apply_failure(db: OnDemandDatabase, request: PlanRequest, current: str, failure: Failure,
                  done: Sequence[Sequence[str]] = (), *, region_nodes: RegionNodes) -> PlanRequest:
    """The request to plan next, from where the robot is, without what failed."""
    blocked, cut = list(request.blocked), [_pair(*c) for c in request.cut]
    why = dict(request.blocked_why)
    if failure.kind is FailureKind.BLOCKED:
        pair = _pair(current, failure.subject)
        # seen blocked from here: the way from here is cut; seen so from a second side too, the place is
        if pair in {_pair(a, b) for a, b in db.connections} and not any(failure.subject in c for c in cut):
            cut.append(pair)
        else:
            blocked.append(failure.subject)
            why[failure.subject] = f"{failure.subject} was found blocked on the way"
    elif failure.kind is FailureKind.DOOR_CLOSED:
        doorway = _doorway_of(db, failure.subject)
        blocked.append(doorway)
        door = f"{failure.subject} in {doorway}" if failure.subject != doorway else doorway
        why[doorway] = f"the door {door} was found closed"
    else:
        blocked.append(failure.subject)
        why[failure.subject] = f"{failure.subject} did not answer the robot's calls (its radio link is lost)"
    base = dataclasses.replace(request, start=current, blocked=tuple(sorted(set(blocked))),
                               blocked_why=tuple(sorted(why.items())),
                               cut=tuple(sorted(set(cut))), home=request.home or request.start or db.located_at)
    names = {b[0] for b in done}
    if request.task is TaskKind.DELIVERY and "get_stuff" in names:
        return dataclasses.replace(base, pickup=None, carrying=True)  # the stuff is with the robot
    if request.task is TaskKind.SURVEILLANCE:
        seen = {b[2] for b in done if b[0] == "inspect_place"}
        return _rest(base, tuple(p for p in request.places if p not in seen))
    if request.task is TaskKind.PATROL:
        seen = {b[2] for b in done if b[0] == "check"}
        seen |= set(base.blocked)  # a patrol checks what it can enter: a place found blocked is checked so
        todo = request.places
        if not todo and request.region is not None and seen:  # continue a region patrol by name
            todo = tuple(region_nodes(db, base, request.region))
        if request.places or seen:
            return _rest(base, tuple(p for p in todo if p not in seen))
    return base


def _rest(base: PlanRequest, places: tuple[str, ...]) -> PlanRequest:
    """A surveillance or patrol with the places still to visit; with none left and `return_home`,
    what is left is the way home: a guidance there (a patrol or surveillance of no places is
    refused, and a robot failing on its way home would have failed the whole task)."""
    if not places and base.return_home and base.home:
        return dataclasses.replace(base, task=TaskKind.GUIDANCE, goal=base.home, places=(), region=None,
                                   return_home=False)
    return dataclasses.replace(base, places=places)


@dataclass(frozen=True)
class Execution:
    """What executing a plan did: the behaviors done, and the failure that stopped it (if any)."""

    done: tuple[tuple[str, ...], ...]
    current: str
    failure: Failure | None = None


@dataclass(frozen=True)
class ReplanResult:
    replies: tuple[PlanReply, ...]
    requests: tuple[PlanRequest, ...]
    completed: bool  # the last plan ran through
    reason: str = ""


def replan_until_done(plan: Callable[[PlanRequest], PlanReply], db: Callable[[], OnDemandDatabase],
                      request: PlanRequest, execute: Callable[[PlanReply], Execution], *,
                      region_nodes: RegionNodes, max_rounds: int = 10) -> ReplanResult:
    replies: list[PlanReply] = []
    requests = [request]
    done: list[tuple[str, ...]] = []
    for _ in range(max_rounds):
        reply = plan(requests[-1])
        replies.append(reply)
        if not reply.status.value.startswith("solved"):
            return ReplanResult(tuple(replies), tuple(requests), False, reply.reason)
        run = execute(reply)
        done += run.done
        if run.failure is None:
            return ReplanResult(tuple(replies), tuple(requests), True)
        requests.append(apply_failure(db(), requests[-1], run.current, run.failure, done,
                                      region_nodes=region_nodes))
    return ReplanResult(tuple(replies), tuple(requests), False, f"gave up after {max_rounds} re-plans")
