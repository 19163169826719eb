"""What a task costs a robot: its optimal plan duration from where the robot will be.

The planner is injected (`Planner`: PlanRequest -> PlanReply, or a `CheckedPlanner` whose replies
say whether what they were planned on still holds), so this module does no I/O. A `Costs` lives
for one allocation and asks each (robot, start, task) once. A task's end place is where the next
task of the same robot starts: the goal of a guidance or delivery, home after a `return_home`,
else the last place the plan moves to.

A `Prefetch` carries the plans of one submission across its rounds: a round that lacks plans
lists them (`wanted`) instead of asking for them, so that they can be made concurrently and
outside the dispatcher's lock; the next round takes those that still hold.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass, field
from typing import Any

from schemas.fleet import Candidate, Obstacle, SubmitRequest
from schemas.messages import PlanReply, PlanRequest, PlanStatus, TaskKind

from .obstacles import PlaceKinds, classify

__all__ = ["Planner", "CheckedPlanner", "Planned", "Prefetch", "Leg", "NoLeg", "Costs", "plan_request", "end_place",
           "pickup_place", "MOVES"]

Planner = Callable[[PlanRequest], PlanReply]


def _always() -> bool:
    return True


@dataclass(frozen=True)
class Planned:
    """A plan and whether what it was planned on still holds (`holds()`, asked under the
    dispatcher's lock before it is used: the reservations it was weighed with, say)."""

    reply: PlanReply
    holds: Callable[[], bool] = _always


CheckedPlanner = Callable[[PlanRequest], Planned]


@dataclass
class Prefetch:
    """The plans of one submission, made between its rounds (concurrently, outside the lock).

    A round in `collecting` mode takes the plans it finds here that still hold and lists the
    ones it lacks in `wanted` (at most `width`, in the order the placement would ask for them)
    instead of asking for them; a round that lists none has placed the task."""

    width: int = 8
    collecting: bool = True
    arrived: float | None = None  # the dispatcher's time of the first round: the task's submission time
    legs: dict[PlanRequest, Planned] = field(default_factory=dict)
    wanted: list[PlanRequest] = field(default_factory=list)
    located: dict[str, str | None] = field(default_factory=dict)  # stuff -> where the map had it
    bounds: dict[tuple[str, str, str, str], float] = field(default_factory=dict)  # (robot, place, home, pickup)
    bounds_of: object = None  # the geometries the bounds were computed on
    rounds: int = 0
    planned: int = 0  # plans made for it between rounds
    stale: int = 0  # plans found no longer holding when a round took them

    def take(self, req: PlanRequest) -> Planned | None:
        got = self.legs.get(req)
        if got is not None and not got.holds():
            del self.legs[req]
            self.stale += 1
            return None
        return got

    def want(self, req: PlanRequest) -> None:
        if len(self.wanted) < self.width and req not in self.wanted:
            self.wanted.append(req)

    def add(self, reqs: list[PlanRequest], got: list[Planned]) -> None:
        self.legs.update(zip(reqs, got, strict=True))
        self.planned += len(reqs)
#: behaviors that move the robot: (r, from, to, ...)
MOVES = frozenset({"goto_place", "goto_place_through_doorway", "goto_place_through_doorways",
                   "move_floor_using_elevator"})
# a partial plan (some places skipped) does not do the task: another robot may do all of it
_SOLVED = (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING)


@dataclass(frozen=True)
class Leg:
    duration: float
    end: str
    pickup: str = ""  # a delivery's: where the plan gets the stuff ("" unknown)


@dataclass(frozen=True)
class NoLeg:
    obstacle: Obstacle
    subject: str
    reason: str
    also: tuple[Obstacle, ...] = ()

    def candidate(self, robot: str, start: str) -> Candidate:
        return Candidate(robot=robot, feasible=False, from_place=start, obstacle=self.obstacle, subject=self.subject,
                         reason=self.reason, also=self.also)


def plan_request(task: SubmitRequest, robot: str, start: str | None, home: str | None,
                 request_id: str = "") -> PlanRequest:
    return PlanRequest(robot=robot, task=task.task, goal=task.goal, stuff=task.stuff, pickup=task.pickup,
                       places=task.places, region=task.region, return_home=task.return_home, start=start,
                       home=home if task.return_home else None, assigned_at=task.assigned_at, request_id=request_id)


def end_place(task: SubmitRequest, start: str, home: str | None, reply: PlanReply) -> str:
    if task.return_home:
        return home or start
    if task.task in (TaskKind.GUIDANCE, TaskKind.DELIVERY) and task.goal:
        return task.goal
    for b in reversed(reply.behaviors):
        if b and b[0] in MOVES and len(b) >= 4:
            return b[3]
    return start


def pickup_place(start: str, reply: PlanReply) -> str:
    """Where the plan's robot is when it gets the stuff ("" when that is the unnamed start)."""
    at = start
    for b in reply.behaviors:
        if b and b[0] in MOVES and len(b) >= 4:
            at = b[3]
        elif b and b[0] == "get_stuff":
            return at
    return ""


class Costs:
    """Memoised legs of one allocation: (robot, start place, task key) -> Leg or NoLeg.

    `tasks` maps a key (an index of the batch, or a task id) to the task. A start of "" means
    "where the map says the robot is" (the planner uses its isLocatedAt)."""

    def __init__(self, planner: Planner, tasks: Mapping[Any, SubmitRequest], *,
                 places: PlaceKinds,
                 homes: Mapping[str, str], prefetch: Prefetch | None = None,
                 checked: CheckedPlanner | None = None) -> None:
        self.planner = planner
        self.checked = checked  # asked instead of `planner` when given
        self.tasks: dict[Hashable, SubmitRequest] = dict(tasks)
        self.places = places
        self.homes = homes
        self.prefetch = prefetch
        self.plans = 0
        self._memo: dict[tuple[str, str, Hashable], Leg | NoLeg] = {}

    def leg(self, robot: str, start: str, j: Hashable) -> Leg | NoLeg:
        key = (robot, start, j)
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        task = self.tasks[j]
        home = self.homes.get(robot) or None
        req = plan_request(task, robot, start or None, home)
        pre = self.prefetch
        got = pre.take(req) if pre is not None else None
        if got is None:
            if pre is not None and pre.collecting:
                pre.want(req)
                self._memo[key] = PENDING
                return PENDING
            got = self.checked(req) if self.checked is not None else Planned(self.planner(req))
            self.plans += 1
        reply = got.reply
        out: Leg | NoLeg
        if reply.status in _SOLVED:
            out = Leg(duration=reply.duration, end=end_place(task, start, home, reply),
                      pickup=pickup_place(start, reply) if task.task is TaskKind.DELIVERY else "")
        else:
            f = classify(reply, self.places)
            out = NoLeg(obstacle=f.obstacle, subject=f.subject, reason=reply.reason or reply.status.value, also=f.also)
        self._memo[key] = out
        return out

    @property
    def full(self) -> bool:
        """A collecting round has listed all the plans it may ask for: going on is wasted work."""
        return self.prefetch is not None and self.prefetch.collecting and len(self.prefetch.wanted) >= \
            self.prefetch.width

    @property
    def pending(self) -> bool:
        """Some leg of this round is not planned yet (it is in the prefetch's `wanted`)."""
        return self.prefetch is not None and bool(self.prefetch.wanted)

    def duration(self, robot: str, start: str, j: Hashable) -> tuple[float, str] | None:
        """The allocator's view: (duration, end place), or None when the robot cannot."""
        leg = self.leg(robot, start, j)
        return (leg.duration, leg.end) if isinstance(leg, Leg) else None


#: a leg a collecting round has not got yet (never shown: such a round places nothing)
PENDING = NoLeg(obstacle=Obstacle.ROUTE, subject="", reason="not planned yet")
