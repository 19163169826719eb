"""Turn a `PlanRequest` into a checked task specification, or a refusal with a reason.

`start` overrides the robot's isLocatedAt. Delivery picks the stuff up where the map has it (the
leaf place the object is inside of, in the robot's on-demand database); `pickup` overrides that (the
stuff is known to be elsewhere), `carrying` says the robot holds it already. Stuff the database
does not know is refused. Surveillance inspects `places` in the given order (a place
listed twice is refused). Patrol checks every planning node inside `region` (isInsideOf ancestry
over `PlaceInfo.inside`; the region itself if it is a node) or the listed `places`; places of
the region the robot may not use are skipped and named in the note.
"""

from __future__ import annotations

import bisect
import difflib
from collections.abc import Callable
from dataclasses import dataclass

from schemas.messages import (
    ObjectInfo,
    ObstacleKind,
    OnDemandDatabase,
    PlanObstacle,
    PlanRequest,
    PlanStatus,
    TaskKind,
)
from services.domain.taxonomy import is_a

from .model import PlanningModel, build_model

__all__ = ["TaskSpec", "Refusal", "resolve_task", "inside_region", "region_nodes", "Lookup", "unknown_name"]

# What a name is in the whole map ("place", "robot", "object"), or None: tells a place outside the
# robot's area (its on-demand database) from a name that is not in the map at all.
Lookup = Callable[[str], "str | None"]


@dataclass(frozen=True)
class TaskSpec:
    kind: TaskKind
    robot: str
    start: str
    goal: str | None = None
    stuff: str | None = None
    pickup: str | None = None
    places: tuple[str, ...] = ()  # surveillance: in order; patrol: sorted
    return_home: bool = False
    home: str | None = None  # where return_home goes; None: the start
    note: str = ""

    @property
    def home_place(self) -> str:
        return self.home or self.start


@dataclass(frozen=True)
class Refusal:
    status: PlanStatus
    reason: str
    obstacles: tuple[PlanObstacle, ...] = ()  # the same as values (`PlanReply.obstacles`)


def _task(reason: str, *names: str) -> Refusal:
    """A request that does not fit the task (no goal, a place listed twice, ...)."""
    return Refusal(PlanStatus.REFUSED, reason, (PlanObstacle(kind=ObstacleKind.TASK, places=names),))


def unknown_kind(name: str, lookup: Lookup | None) -> PlanObstacle:
    """The obstacle of a name that is not a place of the robot's database."""
    kind = lookup(name) if lookup is not None else None
    if kind == "place":
        return PlanObstacle(kind=ObstacleKind.AREA, places=(name,))
    if kind is not None:
        return PlanObstacle(kind=ObstacleKind.TASK, places=(name,))
    return PlanObstacle(kind=ObstacleKind.UNKNOWN_PLACE, places=(name,))


def inside_region(model: PlanningModel, region: str) -> list[str]:
    """Every leaf place whose isInsideOf ancestry reaches `region` (or `region` itself), sorted."""
    memo: dict[str, bool] = {}

    def under(n: str, depth: int = 0) -> bool:
        if n == region:
            return True
        if n in memo or depth > 64:
            return memo.get(n, False)
        info = model.places.get(n)
        memo[n] = bool(info) and any(under(p, depth + 1) for p in info.inside)  # type: ignore[union-attr]
        return memo[n]

    return sorted(n for n, p in model.places.items() if p.is_leaf and under(n))


def unknown_name(model: PlanningModel, name: str, role: str, lookup: Lookup | None) -> str:
    """Why `name` is not in the robot's database: a place outside its area, something that is not a
    place, or not in the map at all (with the closest names the robot knows)."""
    r = model.robot
    kind = lookup(name) if lookup is not None else None
    if kind == "place":
        return f"{role} {name} is a place outside {r}'s working area"
    if kind is not None:
        return f"{role} {name} is {'an' if kind[0] in 'aeiou' else 'a'} {kind}, not a place"
    near = difflib.get_close_matches(name.strip().lower(), list(model.places), n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(near)}?" if near else ""
    known = "not in the map" if lookup is not None else f"not a place in {r}'s on-demand database"
    return f"{role} {name[:80]!r} is {known}{hint}"


def _check_place(model: PlanningModel, name: str, role: str, lookup: Lookup | None = None) -> Refusal | None:
    r = model.robot
    info = model.places.get(name)
    if info is None:
        return Refusal(PlanStatus.REFUSED, unknown_name(model, name, role, lookup), (unknown_kind(name, lookup),))
    if not info.is_leaf:
        return _task(f"{role} {name} is not a leaf place; name a place inside it", name)
    for cls in ("Doorway", "Elevator"):
        if is_a(info.classes, cls):
            return _task(f"{role} {name} is a {cls.lower()}; {r} cannot stop there", name)
    if name in model.blocked:
        return Refusal(PlanStatus.UNSOLVABLE, f"{role} {name} is blocked",
                       model.obstacles.get(name, (PlanObstacle(kind=ObstacleKind.BLOCKED, places=(name,)),)))
    if name in model.restricted:
        return Refusal(PlanStatus.REFUSED, f"{r} cannot work at {role} {name}: {model.restricted[name]}",
                       tuple(model.obstacles.get(name, ())))
    return None


def _object_named(db: OnDemandDatabase, name: str) -> ObjectInfo | None:
    """The object called `name`: found by bisection, since the knowledge service sends objects
    sorted by name (a campus map has thousands), else by a scan (a database made another way)."""
    objs = db.objects
    i = bisect.bisect_left(objs, name, key=lambda o: o.name)
    if i < len(objs) and objs[i].name == name:
        return objs[i]
    return next((o for o in objs if o.name == name), None)


def _stuff_place(model: PlanningModel, db: OnDemandDatabase, stuff: str) -> str | Refusal:
    """Where the map has the stuff: the leaf place it is inside of, checked as a pickup place."""
    obj = _object_named(db, stuff)
    if obj is None:
        near = difflib.get_close_matches(stuff.strip().lower(), [o.name for o in db.objects], n=3, cutoff=0.6)
        hint = f"; did you mean {' or '.join(near)}?" if near else ""
        return Refusal(PlanStatus.REFUSED, f"stuff {stuff} is not an object in {db.robot}'s on-demand database (the "
                                           f"map's objects where it may work){hint}",
                       (PlanObstacle(kind=ObstacleKind.STUFF, objects=(stuff,)),))
    if obj.inside is None:
        return Refusal(PlanStatus.REFUSED, f"the map does not say which place stuff {stuff} is in; give `pickup`",
                       (PlanObstacle(kind=ObstacleKind.TASK, objects=(stuff,)),))
    bad = _check_place(model, obj.inside, f"the place of {stuff},")
    return bad if bad is not None else obj.inside


def resolve_task(model: PlanningModel, db: OnDemandDatabase, req: PlanRequest,
                 lookup: Lookup | None = None) -> TaskSpec | Refusal:
    for name in {*req.blocked, *(n for c in req.cut for n in c)}:
        if name not in model.places and (lookup is None or lookup(name) != "place"):
            return Refusal(PlanStatus.REFUSED, unknown_name(model, name, "blocked/cut entry", lookup),
                           (unknown_kind(name, lookup),))
    start = req.start or db.located_at
    if start is None:
        return _task(f"where {req.robot} is is unknown: give `start`")
    home = req.home if req.home and req.home != start else None
    if home is not None and (bad_home := _check_place(model, home, "home", lookup)):
        return bad_home
    bad = _check_place(model, start, "start", lookup)
    if bad:
        return bad
    kind = req.task
    if kind is TaskKind.GUIDANCE or kind is TaskKind.DELIVERY:
        if req.goal is None:
            return _task(f"a {kind.value} task needs a goal")
        if kind is TaskKind.DELIVERY and not req.stuff:
            return _task("a delivery task needs the stuff to deliver")
        pickup = req.pickup if kind is TaskKind.DELIVERY else None
        for place, role in ((req.goal, "goal"), (pickup, "pickup")):
            if place is not None and (bad := _check_place(model, place, role, lookup)):
                return bad
        if kind is TaskKind.GUIDANCE:
            return TaskSpec(kind=kind, robot=req.robot, start=start, goal=req.goal)
        assert req.stuff is not None
        known = _stuff_place(model, db, req.stuff)
        if isinstance(known, Refusal) and not any(o.name == req.stuff for o in db.objects):
            return known  # unknown stuff: refused whatever `pickup` says
        if req.carrying:  # the robot holds the stuff already: only the drop is left
            return TaskSpec(kind=kind, robot=req.robot, start=start, goal=req.goal, stuff=req.stuff, pickup=None)
        where = known if pickup is None else pickup
        if isinstance(where, Refusal):
            return where
        return TaskSpec(kind=kind, robot=req.robot, start=start, goal=req.goal, stuff=req.stuff, pickup=where)
    if kind is TaskKind.SURVEILLANCE:
        if not req.places:
            return _task("a surveillance task needs places to inspect")
        twice = sorted({p for p in req.places if req.places.count(p) > 1})
        if twice:
            return _task(f"places listed twice: {', '.join(twice)}; list each once", *twice)
        for p in req.places:
            if bad := _check_place(model, p, "place", lookup):
                return bad
        return TaskSpec(kind=kind, robot=req.robot, start=start, places=tuple(req.places),
                        return_home=req.return_home, home=home)
    # patrol
    note = ""
    if req.places:
        for p in req.places:
            if bad := _check_place(model, p, "place", lookup):
                return bad
        todo = sorted(set(req.places))
    elif req.region is not None:
        if req.region not in model.places:
            return Refusal(PlanStatus.REFUSED, unknown_name(model, req.region, "region", lookup),
                           (unknown_kind(req.region, lookup),))
        leaves = inside_region(model, req.region)
        todo = [n for n in leaves if model.is_node(n)]
        skipped = [n for n in leaves if n in model.restricted and not any(
            is_a(model.places[n].classes, c) for c in ("Doorway", "Elevator"))]
        if skipped:
            note = f"skipped {len(skipped)} places of {req.region} {req.robot} cannot use: " + ", ".join(skipped[:8]) \
                + (", ..." if len(skipped) > 8 else "")
        if not todo:
            return _task(f"no place inside {req.region} that {req.robot} can check", req.region)
    else:
        return _task("a patrol task needs a region or places")
    return TaskSpec(kind=kind, robot=req.robot, start=start, places=tuple(todo), return_home=req.return_home,
                    home=home, note=note)


def region_nodes(db: OnDemandDatabase, request: PlanRequest, region: str) -> tuple[str, ...]:
    """The leaf places of `region` the robot can plan with under `request` (blocked places and the
    robot's restrictions left out): what a region patrol continues with after a re-plan."""
    model = build_model(db, request)
    return tuple(n for n in inside_region(model, region) if model.is_node(n))
