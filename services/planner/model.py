"""What one robot may use of its on-demand database: the planning model.

Semantics (fixed here, used by the PDDL writer, the engine and the diagnosis):

- Only leaf places (`PlaceInfo.is_leaf`) take part. A leaf place is *usable* by the robot when
  it is in the robot's working area (`can_working_at`, or inside an asserted `canWorkingAt`
  place by Rule 1), not `canNotGoThrough`, not blocked (`PlaceInfo.blocked` or
  `PlanRequest.blocked`), has a position (elevators excepted: their duration is fixed), and,
  for a doorway, holds no door whose state is "closed" unless it is an AutomaticDoor.
  Rules 2-5 (hours, entrance size, elevators the robot cannot open) are re-checked here with
  the request's time, so that the reason can name them; they agree with the reasoner's.
- Usable places are planning nodes (`leafplace`), `doorway`s or `elevator`s by class ancestry
  (`taxonomy.is_a`; PassengerElevator is an Elevator).
- A connection is usable when both ends are usable and the pair is not in `PlanRequest.cut`.
- Distances are 2-D Euclidean between centroids (x, y), rounded to 0.1 mm so that the PDDL text
  carries exactly the numbers the engine adds up.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from schemas.messages import ObjectInfo, OnDemandDatabase, PlaceInfo, PlanRequest
from services.domain.taxonomy import is_a

__all__ = ["PlanningModel", "build_model", "derive_model", "explain_no_route", "pair", "distance"]


def pair(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


def distance(a: PlaceInfo, b: PlaceInfo) -> float:
    return round(math.hypot(float(a.x or 0.0) - float(b.x or 0.0), float(a.y or 0.0) - float(b.y or 0.0)), 4)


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

    def usable(self, place: str) -> bool:
        return place in self.kind

    def is_node(self, place: str) -> bool:
        return self.kind.get(place) == "leafplace"

    def distance(self, a: str, b: str) -> float:
        return distance(self.places[a], self.places[b])


def _num(v: float) -> str:
    return repr(float(v))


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


def _restriction(db: OnDemandDatabase, p: PlaceInfo, working: frozenset[str], blocked: frozenset[str],
                 at: float | None, doors: tuple[ObjectInfo, ...]) -> str | None:
    r = db.robot
    if p.name not in working:
        return f"{p.name} is outside {r}'s working area"
    if p.blocked or p.name in blocked:
        return f"{p.name} is blocked"
    why: list[str] = []
    if at is not None and p.available_start is not None and at < p.available_start \
            or at is not None and p.available_end is not None and at > p.available_end:
        why.append(f"{p.name} is outside its hours {_num(p.available_start) if p.available_start is not None else '?'}"
                   f"–{_num(p.available_end) if p.available_end is not None else '?'} at {_num(at)}")
    if db.footprint is not None and p.entrance_size is not None and db.footprint > p.entrance_size:
        why.append(f"{p.name} is narrower ({_num(p.entrance_size)} m) than {r}'s footprint ({_num(db.footprint)} m)")
    if p.can_be_opened_by_robot is False and is_a(p.classes, "Elevator"):
        why.append(f"{p.name} cannot be opened by the robot")
    if not why and p.name in db.can_not_go_through:
        why.append(f"{r} cannot go through {p.name}")
    for d in doors:
        if d.state == "closed" and not is_a(d.classes, "AutomaticDoor"):
            why.append(f"{p.name}'s door {d.name} is closed")
    if p.x is None or p.y is None:
        if not is_a(p.classes, "Elevator"):
            why.append(f"{p.name} has no position on the map")
    return "; ".join(why) if why else None


def _door_map(db: OnDemandDatabase) -> dict[str, tuple[ObjectInfo, ...]]:
    doors: dict[str, list[ObjectInfo]] = {}
    for o in db.objects:
        if o.inside is not None and is_a(o.classes, "Door"):
            doors.setdefault(o.inside, []).append(o)
    return {k: tuple(sorted(v, key=lambda o: o.name)) for k, v in doors.items()}


def _classify(db: OnDemandDatabase, p: PlaceInfo, working: frozenset[str], blocked: frozenset[str],
              at: float | None, doors: tuple[ObjectInfo, ...]) -> tuple[str | None, str | None]:
    """(kind, None) for a usable leaf place, (None, why) for an unusable one."""
    why = _restriction(db, p, working, blocked, at, doors)
    if why is not None:
        return None, why
    if is_a(p.classes, "Doorway"):
        return "doorway", None
    if is_a(p.classes, "Elevator"):
        return "elevator", None
    return "leafplace", None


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
    for name in sorted(places):
        p = places[name]
        if not p.is_leaf:
            continue
        k, why = _classify(db, p, working, blocked, at, door_map.get(name, ()))
        if why is not None:
            restricted[name] = why
        elif k is not None:
            kind[name] = k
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
        has_manipulator=db.has_manipulator, working=working)


def derive_model(old: PlanningModel, old_db: OnDemandDatabase, db: OnDemandDatabase,
                 request: PlanRequest) -> tuple[PlanningModel, frozenset[str]] | None:
    """`build_model(db, request)` from the model of `old_db` when the two databases differ only in
    some places' states (blocked, hours, doors, positions) and connections: the places whose kind,
    neighbours or geometry may differ are redone, the rest is kept. Returns the model and those
    places (what the PDDL problem and the behavior graph must redo), or None when the change
    reaches the working area, the taxonomy or the robot (then build the model anew)."""
    # what build_model reads of the robot (not where it is: the task's start comes from the request)
    robot_fields = ("robot", "robot_classes", "velocity", "footprint", "has_manipulator", "assigned_at",
                    "can_working_at_asserted", "can_working_at", "can_not_go_through", "can_not_rotate_in_place")
    if any(getattr(old_db, f) != getattr(db, f) for f in robot_fields):
        return None
    if len(old_db.places) != len(db.places):
        return None
    places = {p.name: p for p in db.places}
    touched: set[str] = set()
    for q in old_db.places:
        p = places.get(q.name)
        if p is None:
            return None
        if p is not q and p != q:
            if p.inside != q.inside or p.is_leaf != q.is_leaf or p.classes != q.classes:
                return None  # ancestry or taxonomy: the working area may change
            touched.add(p.name)
    door_map = _derive_doors(old, old_db, db)
    if door_map is None:
        return None
    for name in set(door_map) | set(old.doors):
        if door_map.get(name) is not old.doors.get(name) and door_map.get(name) != old.doors.get(name):
            touched.add(name)
    c_old, c_new = set(old_db.connections), set(db.connections)
    links = dict(old.links)
    changed_links: set[str] = set()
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
    kind, restricted = dict(old.kind), dict(old.restricted)
    for name in touched:
        p = places[name]
        kind.pop(name, None)
        restricted.pop(name, None)
        if not p.is_leaf:
            continue
        k, why = _classify(db, p, old.working, blocked, at, door_map.get(name, ()))
        if why is not None:
            restricted[name] = why
        elif k is not None:
            kind[name] = k
    # neighbour lists change for touched places and for the places next to them
    redo = set(touched)
    for name in touched:
        redo.update(links.get(name, ()))
        redo.update(old.links.get(name, ()))
    neighbours = dict(old.neighbours)
    for name in redo:
        if name in kind:
            neighbours[name] = _usable_neighbours(name, links, kind, old.cut)
        else:
            neighbours.pop(name, None)
    still = {n for n in old.blocked if n not in touched}
    now = {n for n in touched if _is_blocked(n, places[n], restricted, old.working, blocked)}
    model = PlanningModel(
        robot=old.robot, velocity=old.velocity, at_time=at, places=places, kind=_ordered(kind),
        restricted=_ordered(restricted), blocked=frozenset(still | now),
        neighbours=_ordered(neighbours), links=links, cut=old.cut, doors=door_map,
        has_manipulator=old.has_manipulator, working=old.working)
    return model, frozenset(redo)


def _derive_doors(old: PlanningModel, old_db: OnDemandDatabase, db: OnDemandDatabase,
                  ) -> dict[str, tuple[ObjectInfo, ...]] | None:
    """`_door_map(db)` from the old model's: only the doorways of objects that changed are redone
    (None when objects were added or removed: then the caller builds anew)."""
    if len(old_db.objects) != len(db.objects):
        return None
    redo: set[str] = set()
    for a, b in zip(old_db.objects, db.objects, strict=True):
        if a is b:
            continue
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


def _ordered(d: Mapping[str, Any]) -> dict[str, Any]:
    """`d` in sorted key order, as `build_model` makes it (dict equality ignores order, iteration not)."""
    return {k: d[k] for k in sorted(d)}


def _spread(model: PlanningModel, source: str) -> set[str]:
    """Places reachable from `source` over usable places and connections that are not cut."""
    seen = {source}
    todo = deque([source])
    while todo:
        u = todo.popleft()
        for w in model.links.get(u, ()):
            if w not in seen and model.usable(w) and pair(u, w) not in model.cut:
                seen.add(w)
                todo.append(w)
    return seen


def _borders(model: PlanningModel, side: Iterable[str]) -> dict[str, str]:
    """Restrictions touching a reachable set: key (place name or 'a|b' for a cut) -> phrase."""
    out: dict[str, str] = {}
    for u in side:
        for w in model.links.get(u, ()):
            if pair(u, w) in model.cut:
                a, b = pair(u, w)
                out[f"{a}|{b}"] = f"the connection {a}–{b} is cut"
            elif w in model.restricted:
                out[w] = model.restricted[w]
    return out


def explain_no_route(model: PlanningModel, source: str, target: str, limit: int = 6) -> str:
    """A reason a person can act on: which restricted places or cut connections separate them."""
    head = f"no route from {source} to {target} for {model.robot}"
    if target in model.restricted:
        return f"{head}: {model.restricted[target]}"
    near = _spread(model, source)
    far = _spread(model, target)
    b_near, b_far = _borders(model, near), _borders(model, far)
    both = sorted(k for k in b_near if k in b_far)
    keys = both or sorted(b_near)
    if not keys:
        return f"{head}: none of the {len(near)} places reachable from {source} connects towards {target}"
    phrases = [b_near[k] for k in keys[:limit]]
    more = f"; and {len(keys) - limit} more" if len(keys) > limit else ""
    return f"{head}: " + "; ".join(phrases) + more
