"""Sort a planner's refusal into the obstacle a fleet operator acts on (area, door, elevator, ...).

The planner answers REFUSED or UNSOLVABLE with a reason a person can read ("no route from
corridor11 to room123 for kirobot1: doorway110's door hingeddoor110 is closed"). The dispatcher
needs the kind of obstacle per robot, to say why each robot cannot take a task. The planner's
phrases are matched here, in one table; the first restriction the reason names decides. A place
the reason names is looked up in the site's place kinds (`PlaceKinds`) to tell a doorway from an
elevator and a place outside a robot's area from one that does not exist.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

from schemas.fleet import Obstacle
from schemas.messages import PlanReply, PlanStatus

__all__ = ["PlaceKinds", "Finding", "classify"]

#: place name -> its classes (local names, e.g. ("Doorway",), ("FreightElevator",)), for the whole site
PlaceKinds = Mapping[str, tuple[str, ...]]


@dataclass(frozen=True)
class Finding:
    obstacle: Obstacle
    subject: str = ""
    also: tuple[Obstacle, ...] = ()  # the kinds of the further restrictions the reason lists


_NAME = r"([A-Za-z0-9_.\-]+)"
# (pattern, obstacle); `None` means: decide from the named place's kind
_PHRASES: tuple[tuple[re.Pattern[str], Obstacle | None], ...] = (
    (re.compile(rf"'?{_NAME}'? is not a place in \S+ on-demand database"), None),
    (re.compile(rf"'?{_NAME}'? is not in the map"), Obstacle.UNKNOWN_PLACE),
    (re.compile(rf"stuff {_NAME} is not an object in \S+ on-demand database"), Obstacle.AREA),
    (re.compile(rf"{_NAME} is a place outside \S+ working area"), Obstacle.AREA),
    (re.compile(rf"{_NAME} is outside \S+ working area"), Obstacle.AREA),
    (re.compile(rf"{_NAME} is narrower"), Obstacle.WIDTH),
    (re.compile(rf"{_NAME} is outside its hours"), Obstacle.HOURS),
    (re.compile(rf"{_NAME} cannot be opened by the robot"), Obstacle.ELEVATOR),
    (re.compile(rf"door {_NAME} is closed"), Obstacle.DOOR),
    (re.compile(rf"the door {_NAME} in \S+ was found closed"), Obstacle.DOOR),
    (re.compile(rf"{_NAME} did not answer the robot's calls"), Obstacle.ELEVATOR),
    (re.compile(rf"{_NAME} was found blocked"), Obstacle.BLOCKED),
    (re.compile(rf"cannot go through {_NAME}"), None),
    (re.compile(rf"{_NAME} is blocked"), Obstacle.BLOCKED),
    (re.compile(rf"the way between {_NAME} and"), Obstacle.ROUTE),
)
_ROBOT = re.compile(r"no positive velocity|is not a robot name|unknown robot|no robot|not a robot", re.I)


def _is(kinds: tuple[str, ...], suffix: str) -> bool:
    return any(k.endswith(suffix) for k in kinds)


def _by_place(name: str, places: PlaceKinds, unknown_is_area: bool) -> Obstacle:
    kinds = places.get(name)
    if kinds is None:
        return Obstacle.UNKNOWN_PLACE if not unknown_is_area else Obstacle.ROUTE
    if _is(kinds, "Elevator"):
        return Obstacle.ELEVATOR
    if _is(kinds, "Doorway") or _is(kinds, "Door"):
        return Obstacle.DOOR
    return Obstacle.AREA


def _phrases(reason: str) -> list[str]:
    """The restrictions a reason lists: the part after the first ': ', split at '; '."""
    head, sep, tail = reason.partition(": ")
    return [*tail.split("; "), head] if sep else [reason]


def _one(phrase: str, places: PlaceKinds) -> Finding | None:
    for pattern, obstacle in _PHRASES:
        m = pattern.search(phrase)
        if m is None:
            continue
        name = m.group(1)
        if obstacle is None:
            # "not a place in X's database": outside the area if the site has it, else unknown;
            # "cannot go through X": the kind of X
            obstacle = _by_place(name, places, unknown_is_area="go through" in pattern.pattern)
        return Finding(obstacle, name)
    return None


def classify(reply: PlanReply, places: PlaceKinds) -> Finding:
    """The obstacle behind a plan reply that is not a plan of the whole task (REFUSED, UNSOLVABLE,
    ERROR, or SOLVED_PARTIAL: then what keeps the robot from its first skipped place)."""
    reason = reply.skipped[0][1] if reply.status is PlanStatus.SOLVED_PARTIAL and reply.skipped else reply.reason
    if reply.status is PlanStatus.ERROR:
        return Finding(Obstacle.OTHER)
    if _ROBOT.search(reason):
        return Finding(Obstacle.ROBOT, reply.robot)
    found = [f for f in (_one(p, places) for p in _phrases(reason)) if f is not None]
    if found:
        rest = tuple(dict.fromkeys(f.obstacle for f in found[1:] if f.obstacle is not found[0].obstacle))
        return Finding(found[0].obstacle, found[0].subject, rest)
    if reason.startswith("no route"):
        return Finding(Obstacle.ROUTE)
    if reply.status is PlanStatus.REFUSED:
        return Finding(Obstacle.TASK)
    return Finding(Obstacle.OTHER)
