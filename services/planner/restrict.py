"""Why a leaf place is not usable by a robot: each restriction as a phrase a person reads and a
`PlanObstacle` a program acts on, made together so that the two never disagree.

Rules 2-5 (hours, entrance size, elevators the robot cannot open) are re-checked here with the
request's time, so that the reason can name them; they agree with the reasoner's.
"""

from __future__ import annotations

from collections.abc import Mapping

from schemas.messages import ObjectInfo, ObstacleKind, OnDemandDatabase, PlaceInfo, PlanObstacle, PlanRequest
from services.domain.taxonomy import is_a

__all__ = ["Why", "restriction", "classify_place", "explain_blocks", "place_kind_obstacle"]

K = ObstacleKind
#: the restrictions of one place: (phrase, obstacle), in the order the reason lists them
Why = tuple[tuple[str, PlanObstacle], ...]


def _num(v: float) -> str:
    return repr(float(v))


def place_kind_obstacle(p: PlaceInfo | None, name: str) -> PlanObstacle:
    """A place the robot may not go through, as the kind of place it is."""
    classes = p.classes if p is not None else ()
    kind = K.ELEVATOR if is_a(classes, "Elevator") else K.DOOR if is_a(classes, "Doorway") else K.AREA
    return PlanObstacle(kind=kind, places=(name,))


def restriction(db: OnDemandDatabase, p: PlaceInfo, working: frozenset[str], blocked: frozenset[str],
                at: float | None, doors: tuple[ObjectInfo, ...]) -> Why:
    """Every restriction of a leaf place for the robot (empty: usable)."""
    r, n = db.robot, p.name
    if n not in working:
        return ((f"{n} is outside {r}'s working area", PlanObstacle(kind=K.AREA, places=(n,))),)
    if p.blocked or n in blocked:
        return ((f"{n} is blocked", PlanObstacle(kind=K.BLOCKED, places=(n,))),)
    if is_a(p.classes, "Stair") and not db.can_climb_stairs:
        return ((f"{n} is a stair and {r} cannot climb stairs (tosm:canClimbStairs)",
                 PlanObstacle(kind=K.STAIRS, places=(n,))),)
    why: list[tuple[str, PlanObstacle]] = []
    if at is not None and p.available_start is not None and at < p.available_start \
            or at is not None and p.available_end is not None and at > p.available_end:
        why.append((f"{n} is outside its hours {_num(p.available_start) if p.available_start is not None else '?'}"
                    f"–{_num(p.available_end) if p.available_end is not None else '?'} at {_num(at)}",
                    PlanObstacle(kind=K.HOURS, places=(n,))))
    if db.footprint is not None and p.entrance_size is not None and db.footprint > p.entrance_size:
        why.append((f"{n} is narrower ({_num(p.entrance_size)} m) than {r}'s footprint ({_num(db.footprint)} m)",
                    PlanObstacle(kind=K.WIDTH, places=(n,))))
    if p.can_be_opened_by_robot is False and is_a(p.classes, "Elevator"):
        why.append((f"{n} cannot be opened by the robot", PlanObstacle(kind=K.ELEVATOR, places=(n,))))
    if not why and n in db.can_not_go_through:
        why.append((f"{r} cannot go through {n}", place_kind_obstacle(p, n)))
    rule = next((w for m, w in db.can_not_go_through_why if m == n and w != "asserted"), None)
    if why and rule is not None:
        why[-1] = (why[-1][0] + f" ({rule})", why[-1][1])
    for d in doors:
        if d.state == "closed" and not is_a(d.classes, "AutomaticDoor"):
            why.append((f"{n}'s door {d.name} is closed", PlanObstacle(kind=K.DOOR, places=(n,), objects=(d.name,))))
    if p.x is None or p.y is None:
        if not is_a(p.classes, "Elevator"):
            why.append((f"{n} has no position on the map", PlanObstacle(kind=K.NO_POSITION, places=(n,))))
    return tuple(why)


def classify_place(db: OnDemandDatabase, p: PlaceInfo, working: frozenset[str], blocked: frozenset[str],
                   at: float | None, doors: tuple[ObjectInfo, ...]) -> tuple[str | None, Why]:
    """(kind, ()) for a usable leaf place, (None, why) for an unusable one."""
    why = restriction(db, p, working, blocked, at, doors)
    if why:
        return None, why
    if is_a(p.classes, "Doorway"):
        return "doorway", ()
    if is_a(p.classes, "Elevator"):
        return "elevator", ()
    return "leafplace", ()


def explain_blocks(restricted: dict[str, str], obstacles: dict[str, tuple[PlanObstacle, ...]],
                   places: Mapping[str, PlaceInfo], doors: Mapping[str, tuple[ObjectInfo, ...]],
                   request: PlanRequest) -> None:
    """A place the request avoids says why, when the request says (`PlanRequest.blocked_why`: what
    the robot met there, e.g. an elevator that did not answer), instead of a bare "is blocked".
    Its kind: an elevator is an elevator obstacle; a doorway whose why names one of its doors, a
    door obstacle with that door; anything else stays blocked."""
    for name, why in request.blocked_why:
        if restricted.get(name) != f"{name} is blocked":
            continue
        restricted[name] = why
        p = places.get(name)
        named = tuple(d.name for d in doors.get(name, ()) if d.name in why.split())
        if p is not None and is_a(p.classes, "Elevator"):
            obstacles[name] = (PlanObstacle(kind=K.ELEVATOR, places=(name,)),)
        elif named:
            obstacles[name] = (PlanObstacle(kind=K.DOOR, places=(name,), objects=named),)
