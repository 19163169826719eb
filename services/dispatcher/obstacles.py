"""Sort a planner's refusal into the obstacle a fleet operator acts on (area, door, elevator, ...).

The planner answers REFUSED or UNSOLVABLE with a reason a person reads and the same obstacles as
values (`PlanReply.obstacles`, kinds of `schemas.ObstacleKind` with the places and objects they
name); the first one decides. Two refinements need the whole site, which the planner of one robot
does not see: a name that is not a place of the robot's database is outside its area when the site
has the place (`PlaceKinds`), and unknown otherwise; stuff out of the robot's reach is an area
obstacle named by the stuff.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from schemas.fleet import Obstacle
from schemas.messages import ObstacleKind, PlanObstacle, PlanReply, PlanStatus

__all__ = ["PlaceKinds", "Finding", "classify", "KINDS"]

#: place name -> its classes (local names, e.g. ("Doorway",), ("FreightElevator",)), for the whole site
PlaceKinds = Mapping[str, tuple[str, ...]]

K = ObstacleKind
#: the planner's kind -> the fleet's (a cut connection, no way at all and a place without a position
#: are all "no route" to an operator)
KINDS: Mapping[ObstacleKind, Obstacle] = {
    K.AREA: Obstacle.AREA, K.DOOR: Obstacle.DOOR, K.ELEVATOR: Obstacle.ELEVATOR, K.WIDTH: Obstacle.WIDTH,
    K.STAIRS: Obstacle.STAIRS, K.HOURS: Obstacle.HOURS, K.UNKNOWN_PLACE: Obstacle.UNKNOWN_PLACE,
    K.STUFF: Obstacle.AREA, K.BLOCKED: Obstacle.BLOCKED, K.CUT: Obstacle.ROUTE, K.NO_POSITION: Obstacle.ROUTE,
    K.NO_WAY: Obstacle.ROUTE, K.TASK: Obstacle.TASK, K.ROBOT: Obstacle.ROBOT,
}


@dataclass(frozen=True)
class Finding:
    obstacle: Obstacle
    subject: str = ""
    also: tuple[Obstacle, ...] = ()  # the kinds of the further obstacles the reply lists


def _one(o: PlanObstacle, places: PlaceKinds, robot: str) -> Finding:
    kind = KINDS.get(o.kind, Obstacle.OTHER)
    subject = o.objects[0] if o.objects else o.places[0] if o.places else ""
    if o.kind is K.UNKNOWN_PLACE and subject in places:
        kind = Obstacle.AREA  # the site has it: outside the robot's area
    if o.kind is K.ROBOT:
        subject = subject or robot
    return Finding(kind, subject)


def classify(reply: PlanReply, places: PlaceKinds) -> Finding:
    """The obstacle behind a plan reply that is not a plan of the whole task (REFUSED, UNSOLVABLE,
    ERROR, or SOLVED_PARTIAL: then what keeps the robot from its first skipped place)."""
    if reply.status is PlanStatus.ERROR:
        return Finding(Obstacle.OTHER)
    found = [_one(o, places, reply.robot) for o in reply.obstacles]
    if found:
        rest = tuple(dict.fromkeys(f.obstacle for f in found[1:] if f.obstacle is not found[0].obstacle))
        return Finding(found[0].obstacle, found[0].subject, rest)
    if reply.status is PlanStatus.REFUSED:
        return Finding(Obstacle.TASK)
    if reply.status in (PlanStatus.UNSOLVABLE, PlanStatus.SOLVED_PARTIAL):
        return Finding(Obstacle.ROUTE)
    return Finding(Obstacle.OTHER)
