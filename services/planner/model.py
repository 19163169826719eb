"""What one robot may use of its on-demand database: the planning model.

Semantics (fixed here, used by the PDDL writer, the engine and the diagnosis):

- Only leaf places (`PlaceInfo.is_leaf`) take part. A leaf place is *usable* by the robot when
  it is in the robot's working area (`can_working_at`, or inside an asserted `canWorkingAt`
  place by Rule 1), not `canNotGoThrough`, not blocked (`PlaceInfo.blocked` or
  `PlanRequest.blocked`), has a position (elevators excepted: their duration is fixed), and,
  for a doorway, holds no door whose state is "closed" unless it is an AutomaticDoor.
  Rules 2-5 (hours, entrance size, elevators the robot cannot open) are re-checked (restrict.py) with
  the request's time, so that the reason can name them; they agree with the reasoner's.
- Usable places are planning nodes (`leafplace`), `doorway`s or `elevator`s by class ancestry
  (`taxonomy.is_a`; PassengerElevator is an Elevator).
- A connection is usable when both ends are usable and the pair is not in `PlanRequest.cut`.
- Distances are 2-D Euclidean between centroids (x, y), rounded to 0.1 mm so that the PDDL text
  carries exactly the numbers the engine adds up.
"""

from __future__ import annotations

import itertools
import math
import operator
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from schemas.messages import ObjectInfo, OnDemandDatabase, PlaceInfo, PlanObstacle, PlanRequest
from schemas.ondemand import changed_records
from services.domain.taxonomy import is_a

from .restrict import classify_place, explain_blocks

__all__ = ["PlanningModel", "build_model", "derive_model", "pair", "distance"]


def pair(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


#: A stair is climbed at 1/STAIR_SLOWDOWN of the robot's velocity: its cost is the 3-D length times this.
STAIR_SLOWDOWN = 2.0


def distance(a: PlaceInfo, b: PlaceInfo) -> float:
    """Planar distance between two places' positions; to or from a stair, the 3-D length (the
    floors' heights included) times STAIR_SLOWDOWN, so that a stair between floors is not free."""
    dx, dy = float(a.x or 0.0) - float(b.x or 0.0), float(a.y or 0.0) - float(b.y or 0.0)
    if is_a(a.classes, "Stair") or is_a(b.classes, "Stair"):
        dz = float(a.z or 0.0) - float(b.z or 0.0)
        return round(math.sqrt(dx * dx + dy * dy + dz * dz) * STAIR_SLOWDOWN, 4)
    return round(math.hypot(dx, dy), 4)


@dataclass(frozen=True)
class PlanningModel:
    robot: str
    velocity: float
    at_time: float | None
    places: Mapping[str, PlaceInfo]  # every place of the database, by name
    kind: Mapping[str, str]  # usable place -> "leafplace" | "doorway" | "elevator"
    restricted: Mapping[str, str]  # unusable leaf place -> why, as a phrase
    blocked: frozenset[str]  # leaf places unusable because they are blocked (a passing condition)
    neighbours: Mapping[str, tuple[str, ...]]  # usable place -> usable neighbours (sorted)
    links: Mapping[str, tuple[str, ...]]  # every leaf place -> every connected leaf place
    cut: frozenset[tuple[str, str]]
    doors: Mapping[str, tuple[ObjectInfo, ...]]  # doorway -> doors inside it (sorted by name)
    has_manipulator: bool
    working: frozenset[str] = frozenset()  # leaf places in the robot's working area (Rule 1)
    # unusable leaf place -> its restrictions as obstacles (the same as `restricted` says)
    obstacles: Mapping[str, tuple[PlanObstacle, ...]] = field(default_factory=dict)

    def usable(self, place: str) -> bool:
        return place in self.kind

    def is_node(self, place: str) -> bool:
        return self.kind.get(place) == "leafplace"

    def distance(self, a: str, b: str) -> float:
        return distance(self.places[a], self.places[b])


def _ancestry(places: Mapping[str, PlaceInfo]) -> dict[str, frozenset[str]]:
    memo: dict[str, frozenset[str]] = {}

    def up(name: str, seen: frozenset[str]) -> frozenset[str]:
        if name in memo:
            return memo[name]
        info = places.get(name)
        out: set[str] = set()
        for parent in info.inside if info else ():
            if parent not in seen:
                out.add(parent)
                out |= up(parent, seen | {parent})
        memo[name] = frozenset(out)
        return memo[name]

    for n in places:
        up(n, frozenset({n}))
    return memo


def _door_map(db: OnDemandDatabase) -> dict[str, tuple[ObjectInfo, ...]]:
    doors: dict[str, list[ObjectInfo]] = {}
    for o in db.objects:
        if o.inside is not None and is_a(o.classes, "Door"):
            doors.setdefault(o.inside, []).append(o)
    return {k: tuple(sorted(v, key=lambda o: o.name)) for k, v in doors.items()}


def _usable_neighbours(u: str, links: Mapping[str, Iterable[str]], kind: Mapping[str, str],
                       cut: frozenset[tuple[str, str]]) -> tuple[str, ...]:
    return tuple(sorted(w for w in links.get(u, ()) if w in kind and pair(u, w) not in cut))


def _is_blocked(n: str, p: PlaceInfo, restricted: Mapping[str, str], working: frozenset[str],
                blocked: frozenset[str]) -> bool:
    return n in restricted and n in working and (p.blocked or n in blocked)


def build_model(db: OnDemandDatabase, request: PlanRequest) -> PlanningModel:
    places = {p.name: p for p in db.places}
    at = request.assigned_at if request.assigned_at is not None else db.assigned_at
    asserted = frozenset(db.can_working_at_asserted)
    anc = _ancestry(places)
    working = frozenset(db.can_working_at) | frozenset(
        n for n, p in places.items() if p.is_leaf and (n in asserted or anc[n] & asserted))
    blocked = frozenset(request.blocked)
    door_map = _door_map(db)
    kind: dict[str, str] = {}
    restricted: dict[str, str] = {}
    obstacles: dict[str, tuple[PlanObstacle, ...]] = {}
    for name in sorted(places):
        p = places[name]
        if not p.is_leaf:
            continue
        k, why = classify_place(db, p, working, blocked, at, door_map.get(name, ()))
        if why:
            restricted[name] = "; ".join(w for w, _o in why)
            obstacles[name] = tuple(o for _w, o in why)
        elif k is not None:
            kind[name] = k
    explain_blocks(restricted, obstacles, places, door_map, request)
    cut = frozenset(pair(a, b) for a, b in request.cut)
    links: dict[str, set[str]] = {n: set() for n, p in places.items() if p.is_leaf}
    for a, b in db.connections:
        if a == b or a not in links or b not in links:
            continue
        links[a].add(b)
        links[b].add(a)
    return PlanningModel(
        robot=db.robot, velocity=round(float(db.velocity), 6), at_time=at, places=places, kind=kind,
        restricted=restricted,
        blocked=frozenset(n for n, p in places.items() if _is_blocked(n, p, restricted, working, blocked)),
        neighbours={k: _usable_neighbours(k, links, kind, cut) for k in kind},
        links={k: tuple(sorted(v)) for k, v in links.items()}, cut=cut, doors=door_map,
        has_manipulator=db.has_manipulator, working=working, obstacles=obstacles)


def derive_model(old: PlanningModel, old_db: OnDemandDatabase, db: OnDemandDatabase,
                 request: PlanRequest) -> tuple[PlanningModel, frozenset[str]] | None:
    """`build_model(db, request)` from the model of `old_db` when the two databases differ only in
    some places' states (blocked, hours, doors, positions) and connections: the places whose kind,
    neighbours or geometry may differ are redone, the rest is kept. Returns the model and those
    places (what the PDDL problem and the behavior graph must redo), or None when the change
    reaches the working area, the taxonomy or the robot (then build the model anew)."""
    # what build_model reads of the robot (not where it is: the task's start comes from the request)
    robot_fields = ("robot", "robot_classes", "velocity", "footprint", "has_manipulator", "can_climb_stairs", "assigned_at",
                    "can_working_at_asserted", "can_working_at", "can_not_go_through", "can_not_go_through_why", "can_not_rotate_in_place")
    if any(getattr(old_db, f) != getattr(db, f) for f in robot_fields):
        return None
    if len(old_db.places) != len(db.places):
        return None
    places = dict(old.places)
    touched: set[str] = set()
    for i in _differing(old_db.places, db.places):
        q, p = old_db.places[i], db.places[i]
        if p.name != q.name:
            return None  # another order or other places: build anew
        if p != q:
            if p.inside != q.inside or p.is_leaf != q.is_leaf or p.classes != q.classes:
                return None  # ancestry or taxonomy: the working area may change
            touched.add(p.name)
            places[p.name] = p
    door_map = _derive_doors(old, old_db, db)
    if door_map is None:
        return None
    for name in set(door_map) | set(old.doors):
        if door_map.get(name) is not old.doors.get(name) and door_map.get(name) != old.doors.get(name):
            touched.add(name)
    links = dict(old.links)
    changed_links: set[str] = set()
    if old_db.connections is not db.connections and old_db.connections != db.connections:
        c_old, c_new = set(old_db.connections), set(db.connections)
        for a, b in c_old ^ c_new:
            changed_links |= {a, b}
    if changed_links:
        fresh: dict[str, set[str]] = {n: set() for n in changed_links if n in links}
        for a, b in c_new:
            if a == b or a not in links or b not in links:
                continue
            if a in fresh:
                fresh[a].add(b)
            if b in fresh:
                fresh[b].add(a)
        for n, v in fresh.items():
            links[n] = tuple(sorted(v))
        touched |= changed_links & set(links)
    blocked = frozenset(request.blocked)
    at = old.at_time
    kind, restricted, obstacles = dict(old.kind), dict(old.restricted), dict(old.obstacles)
    new_kind = False  # a place that gains a kind goes to the end of `kind`: sort it again then
    for name in touched:
        p = places[name]
        had = name in kind
        restricted.pop(name, None)
        obstacles.pop(name, None)
        k, why = classify_place(db, p, old.working, blocked, at, door_map.get(name, ())) if p.is_leaf else (None, ())
        if why:
            restricted[name] = "; ".join(w for w, _o in why)
            obstacles[name] = tuple(o for _w, o in why)
        if k is not None and not why:
            kind[name] = k  # in place when it had one: the order stays
            new_kind |= not had
        else:
            kind.pop(name, None)
    explain_blocks(restricted, obstacles, places, door_map, request)
    # neighbour lists change for touched places and for the places next to them
    redo = set(touched)
    for name in touched:
        redo.update(links.get(name, ()))
        redo.update(old.links.get(name, ()))
    neighbours = dict(old.neighbours)
    new_neighbours = False
    for name in redo:
        if name in kind:
            new_neighbours |= name not in neighbours
            neighbours[name] = _usable_neighbours(name, links, kind, old.cut)
        else:
            neighbours.pop(name, None)
    still = {n for n in old.blocked if n not in touched}
    now = {n for n in touched if _is_blocked(n, places[n], restricted, old.working, blocked)}
    model = PlanningModel(
        robot=old.robot, velocity=old.velocity, at_time=at, places=places, kind=_ordered(kind) if new_kind else kind,
        restricted=_ordered(restricted), obstacles=_ordered(obstacles), blocked=frozenset(still | now),
        neighbours=_ordered(neighbours) if new_neighbours else neighbours, links=links, cut=old.cut, doors=door_map,
        has_manipulator=old.has_manipulator, working=old.working)
    return model, frozenset(redo)


def _derive_doors(old: PlanningModel, old_db: OnDemandDatabase, db: OnDemandDatabase,
                  ) -> dict[str, tuple[ObjectInfo, ...]] | None:
    """`_door_map(db)` from the old model's: only the doorways of objects that changed, came or went
    are redone (perception's boxes and doors; None when the objects are not in the same order)."""
    redo: set[str] = set()
    if len(old_db.objects) != len(db.objects):
        came, went = changed_records(old_db.objects, db.objects)
        redo = {x for o in (*came, *went) if (x := o.inside) is not None}
    for i in _differing(old_db.objects, db.objects) if len(old_db.objects) == len(db.objects) else ():
        a, b = old_db.objects[i], db.objects[i]
        if a.name != b.name:
            return None
        if a != b:
            redo |= {x for x in (a.inside, b.inside) if x is not None}
    if not redo:
        return dict(old.doors)
    fresh: dict[str, list[ObjectInfo]] = {}
    for o in db.objects:
        if o.inside in redo and is_a(o.classes, "Door"):
            fresh.setdefault(o.inside, []).append(o)
    doors = dict(old.doors)
    for name in redo:
        if name in fresh:
            doors[name] = tuple(sorted(fresh[name], key=lambda o: o.name))
        else:
            doors.pop(name, None)
    return doors


def _differing(old: tuple[Any, ...], new: tuple[Any, ...]) -> list[int]:
    """The positions where two equally long tuples hold different objects (by identity, at C
    speed: a database patched from a delta shares every record that did not change)."""
    if old is new:
        return []
    return list(itertools.compress(itertools.count(), map(operator.is_not, old, new)))


def _ordered(d: Mapping[str, Any]) -> dict[str, Any]:
    """`d` in sorted key order, as `build_model` makes it (dict equality ignores order, iteration not)."""
    return {k: d[k] for k in sorted(d)}


