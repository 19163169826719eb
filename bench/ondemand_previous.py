"""The on-demand builder as it was before its fast path (services/knowledge/ondemand.py at the
commit that added this file), kept verbatim: the baseline bench_knowledge times in the same run,
and the reference tests/knowledge/test_ondemand_fast.py compares the fast path's rows with. Every
record is read fact by fact through `FactIndex`'s readers, and the objects are found by a walk
over every object of the map. Not used by the service.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from schemas import DoorState, ErrorCode, ObjectInfo, OnDemandDatabase, PlaceInfo, SensorKind, TosmError
from services.domain.geometry import parse_wkt_polygon
from services.knowledge import vocab as v
from services.knowledge.facts import FactIndex
from services.knowledge.terms import Triple, lit

__all__ = ["build_ondemand", "UnknownRobot", "robot_scope", "InfoCache"]


class UnknownRobot(TosmError):
    code = ErrorCode.UNKNOWN_ROBOT


_SENSING = {"glass": "ultrasonic", "wood": "depth", "steel": "depth"}
_SENSOR_KINDS = {k.value: k for k in SensorKind}  # a dict lookup: Enum(value) is slow on big maps
_DOOR_STATES = {d.value: d for d in DoorState}


def _most_specific(facts: FactIndex, classes: set[str], memo: dict[frozenset[str], tuple[str, ...]] | None = None,
                   ) -> tuple[str, ...]:
    """The classes none of the others is a subclass of (local names, sorted); `memo` keeps the answer
    per set of classes (the T-box does not change under an update)."""
    if memo is not None:
        key = frozenset(classes)
        hit = memo.get(key)
        if hit is None:
            hit = memo[key] = _most_specific(facts, classes)
        return hit
    supers: set[str] = set()
    for c in classes:
        stack = list(facts.iris(c, v.RDFS_SUBCLASSOF))
        while stack:
            s = stack.pop()
            if s not in supers:
                supers.add(s)
                stack.extend(facts.iris(s, v.RDFS_SUBCLASSOF))
    out = sorted(v.local(c) for c in classes if c not in supers and c.startswith(v.NS))
    return tuple(out)


def _float(facts: FactIndex, s: str, p: str) -> float | None:
    val = facts.value(s, p)
    return float(val) if isinstance(val, int | float) and not isinstance(val, bool) else None


def robot_scope(facts: FactIndex, robot: str) -> tuple[set[str], set[str], set[str]]:
    """(working leaf places, all places of the database, objects of the database) of a robot.

    The same definition as Table 5's counts (sitegen/counts.py): the area is the places the robot
    is asserted to work at and every place inside them; the database's places are the area plus
    the place on the far side of each of its doorways; its objects are those inside the area.
    """
    r = v.iri(robot)
    leaves = {p for p in facts.iris(r, v.CAN_WORKING_AT) if facts.value(p, v.IS_LEAF_PLACE) is True}
    asserted = {p for p in facts.asserted_objects(r, v.CAN_WORKING_AT) if isinstance(p, str)}
    area = set(asserted)
    for a in asserted:
        area |= facts.subjects(v.IS_INSIDE_OF, a) & facts.instances(v.PLACE)
    places = set(area)
    for dw in leaves:
        if facts.has_type(dw, v.DOORWAY):
            places |= {q for q in facts.iris(dw, v.IS_CONNECTED_TO) if facts.has_type(q, v.PLACE)}
    objects = {o for o in facts.instances(v.OBJECT) if facts.iris(o, v.IS_INSIDE_OF) & area}
    return leaves, places, objects


class InfoCache:
    """Per-individual PlaceInfo/ObjectInfo records, edge and connection lists, reused across robots
    and revisions; the core drops the entries of every subject an update touches. Each robot's
    scope (`robot_scope`) and its database as last built (`_View`) are kept too, until an update changes
    what a scope is made of (`drop_scopes`: types, containment, working area, connections)."""

    def __init__(self) -> None:
        self.places: dict[str, PlaceInfo] = {}
        self.objects: dict[str, ObjectInfo] = {}
        self.edges: dict[str, tuple[str, ...]] = {}
        self.links: dict[str, tuple[tuple[str, tuple[str, str]], ...]] = {}  # place -> (neighbour, name pair)
        self.specific: dict[frozenset[str], tuple[str, ...]] = {}  # _most_specific per set of classes
        # robot -> (leaves, places, objects, places by name, objects by name)
        self.scopes: dict[str, tuple[set[str], set[str], set[str], list[str], list[str]]] = {}
        self.views: dict[str, _View] = {}  # robot -> its database as last built (see `_View`)

    def invalidate(self, subjects: set[str]) -> None:
        for s in subjects:
            self.places.pop(s, None)
            self.objects.pop(s, None)
            self.edges.pop(s, None)
            self.links.pop(s, None)
        for view in self.views.values():
            view.dirty |= subjects

    def drop_scopes(self) -> None:
        self.scopes.clear()
        self.views.clear()

    def clear(self) -> None:
        self.specific.clear()  # a SPARQL Update may change the T-box
        self.places.clear()
        self.objects.clear()
        self.edges.clear()
        self.links.clear()
        self.drop_scopes()


#: Predicates whose facts make up a robot's scope: a change to one of them drops the kept scopes.
SCOPE_PREDICATES: frozenset[str] = frozenset({v.RDF_TYPE, v.IS_INSIDE_OF, v.CAN_WORKING_AT, v.IS_LEAF_PLACE,
                                              v.IS_CONNECTED_TO})


def _place_info(facts: FactIndex, p: str, memo: dict[frozenset[str], tuple[str, ...]] | None = None) -> PlaceInfo:
    boundary: tuple[tuple[float, float], ...] = ()
    b = facts.value(p, v.BOUNDARY)
    if isinstance(b, str):
        try:
            boundary = parse_wkt_polygon(b)
        except ValueError:
            boundary = ()
    floor = facts.value(p, v.FLOOR_LEVEL)
    opened = facts.value(p, v.CAN_BE_OPENED_BY_ROBOT)
    return PlaceInfo(
        name=v.local(p),
        classes=_most_specific(facts, facts.types(p), memo),
        is_leaf=lit(True) in facts.objects(p, v.IS_LEAF_PLACE),
        inside=tuple(sorted(v.local(x) for x in facts.asserted_objects(p, v.IS_INSIDE_OF) if isinstance(x, str))),
        x=_float(facts, p, v.POSITION_X), y=_float(facts, p, v.POSITION_Y), z=_float(facts, p, v.POSITION_Z),
        floor=floor if isinstance(floor, int) and not isinstance(floor, bool) else None,
        boundary=boundary,
        entrance_size=_float(facts, p, v.ENTRANCE_SIZE),
        available_start=_float(facts, p, v.AVAILABLE_START_TIME),
        available_end=_float(facts, p, v.AVAILABLE_END_TIME),
        can_be_opened_by_robot=opened if isinstance(opened, bool) else None,
        blocked=facts.value(p, v.IS_BLOCKED) is True,
        single_robot=facts.value(p, v.SINGLE_ROBOT) is True,
    )


def _object_info(facts: FactIndex, o: str, memo: dict[frozenset[str], tuple[str, ...]] | None = None) -> ObjectInfo:
    material = facts.value(o, v.MATERIAL)
    sensing = facts.value(o, v.SENSING)
    state = facts.value(o, v.DOOR_STATE)
    inside = sorted(x for x in facts.asserted_objects(o, v.IS_INSIDE_OF) if isinstance(x, str))
    return ObjectInfo(
        name=v.local(o), classes=_most_specific(facts, facts.types(o), memo),
        inside=v.local(inside[0]) if inside else None,
        x=_float(facts, o, v.POSITION_X), y=_float(facts, o, v.POSITION_Y), z=_float(facts, o, v.POSITION_Z),
        material=material if isinstance(material, str) else None,
        sensing=_sensing(sensing, material),
        state=_door_state(state),
    )


def _sensing(sensing: object, material: object) -> SensorKind | None:
    """The stated sensing modality, else the one the material implies (a value outside the
    contract's counts as not stated)."""
    stated = _SENSOR_KINDS.get(sensing) if isinstance(sensing, str) else None
    if stated is not None:
        return stated
    implied = _SENSING.get(material) if isinstance(material, str) else None
    return _SENSOR_KINDS[implied] if implied is not None else None


def _door_state(state: object) -> DoorState | None:
    """A door's state; one outside the contract (a hand-written map) is a state nobody knows."""
    if not isinstance(state, str):
        return None
    return _DOOR_STATES.get(state, DoorState.UNKNOWN)


def _edges(facts: FactIndex, s: str) -> tuple[str, ...]:
    """IRI objects of a subject's object-property facts (with repetition per property), for counting."""
    return facts.iri_objects(s, v.RDF_TYPE)


@dataclasses.dataclass
class _View:
    """One robot's database as last built, kept with its scope: the next build re-reads only the
    members an update touched since (`dirty`), so its cost follows the change, not the map."""

    places: list[PlaceInfo]
    place_at: dict[str, int]
    objects: list[ObjectInfo]
    object_at: dict[str, int]
    connections: tuple[tuple[str, str], ...]
    can_working_at: tuple[str, ...]
    asserted_work: tuple[str, ...]
    rel: dict[str, int]  # member -> its relationships inside the scope
    rel_total: int
    dirty: set[str] = dataclasses.field(default_factory=set)


def _view(facts: FactIndex, r: str, scope: tuple[set[str], set[str], set[str], list[str], list[str]],
          cache: InfoCache) -> _View:
    leaves, places, objects, places_by_name, objects_by_name = scope
    place_infos = []
    for p in places_by_name:  # by name, as schemas.ondemand.patch orders them
        info = cache.places.get(p)
        if info is None:
            info = cache.places[p] = _place_info(facts, p, cache.specific)
        place_infos.append(info)
    object_infos = []
    for o in objects_by_name:
        oinfo = cache.objects.get(o)
        if oinfo is None:
            oinfo = cache.objects[o] = _object_info(facts, o, cache.specific)
        object_infos.append(oinfo)
    connections = set()
    for p in places:
        links = cache.links.get(p)
        if links is None:
            here = v.local(p)
            links = cache.links[p] = tuple((q, (here, v.local(q)) if here <= v.local(q) else (v.local(q), here))
                                           for q in facts.iris(p, v.IS_CONNECTED_TO) if q != p)
        for q, pair in links:
            if q in places:
                connections.add(pair)
    members = places | objects | {r}
    rel = {s: _relationships(facts, s, members, cache) for s in members}
    return _View(places=place_infos, place_at={p: i for i, p in enumerate(places_by_name)},
                 objects=object_infos, object_at={o: i for i, o in enumerate(objects_by_name)},
                 connections=tuple(sorted(connections)),
                 can_working_at=tuple(sorted(v.local(x) for x in leaves)),
                 asserted_work=tuple(sorted(v.local(x) for x in facts.asserted_objects(r, v.CAN_WORKING_AT)
                                            if isinstance(x, str))),
                 rel=rel, rel_total=sum(rel.values()))


def _relationships(facts: FactIndex, s: str, members: set[str], cache: InfoCache) -> int:
    edges = cache.edges.get(s)
    if edges is None:
        edges = cache.edges[s] = _edges(facts, s)
    return sum(1 for o in edges if o in members)


def _refresh(facts: FactIndex, view: _View, members: set[str], cache: InfoCache) -> None:
    """Re-read the touched members of a kept view (its scope is unchanged: `drop_scopes` would
    have dropped it otherwise)."""
    for s in view.dirty:
        i = view.place_at.get(s)
        if i is not None:
            info = cache.places.get(s)
            if info is None:
                info = cache.places[s] = _place_info(facts, s, cache.specific)
            view.places[i] = info
        j = view.object_at.get(s)
        if j is not None:
            oinfo = cache.objects.get(s)
            if oinfo is None:
                oinfo = cache.objects[s] = _object_info(facts, s, cache.specific)
            view.objects[j] = oinfo
        old = view.rel.get(s)
        if old is not None:
            n = view.rel[s] = _relationships(facts, s, members, cache)
            view.rel_total += n - old
    view.dirty.clear()


def build_ondemand(facts: FactIndex, robot: str, revision: int, cache: InfoCache | None = None,
                   why: Callable[[Triple], str | None] | None = None) -> OnDemandDatabase:
    """The robot's on-demand database; `why` names what derived an inferred fact (the reasoner's
    rule label), for `can_not_go_through_why` (None: not known, every entry "asserted")."""
    cache = cache if cache is not None else InfoCache()
    r = v.iri(robot)
    if not facts.has_type(r, v.ROBOT):
        known = sorted(v.local(x) for x in facts.instances(v.ROBOT))
        raise UnknownRobot(f"unknown robot {robot!r}; the map has: {', '.join(known) or 'no robots'}")
    scope = cache.scopes.get(robot)
    if scope is None:
        lv, pl, ob = robot_scope(facts, robot)
        scope = cache.scopes[robot] = (lv, pl, ob, sorted(pl, key=v.local), sorted(ob, key=v.local))
    leaves, places, objects = scope[0], scope[1], scope[2]
    view = cache.views.get(robot)
    if view is None:
        view = cache.views[robot] = _view(facts, r, scope, cache)
    elif view.dirty:
        _refresh(facts, view, places | objects | {r}, cache)
    cngt = sorted(v.local(x) for x in facts.iris(r, v.CAN_NOT_GO_THROUGH) if x in leaves)
    cnrip = sorted(v.local(x) for x in facts.iris(r, v.CAN_NOT_ROTATE_IN_PLACE))
    located = sorted(v.local(x) for x in facts.iris(r, v.IS_LOCATED_AT))
    velocity = _float(facts, r, v.VELOCITY)
    manip = facts.value(r, v.HAS_MANIPULATOR)
    return OnDemandDatabase(
        robot=robot,
        robot_classes=_most_specific(facts, facts.types(r)),
        revision=revision,
        velocity=velocity if velocity is not None else 0.0,  # none in the map: the planner refuses the robot
        footprint=_float(facts, r, v.FOOTPRINT_SIZE),
        has_manipulator=manip is True,
        can_climb_stairs=facts.value(r, v.CAN_CLIMB_STAIRS) is True,
        assigned_at=_float(facts, r, v.ASSIGNED_TASK_AT),
        located_at=located[0] if located else None,
        can_working_at_asserted=view.asserted_work,
        can_working_at=view.can_working_at,
        can_not_go_through=tuple(cngt),
        can_not_go_through_why=tuple((p, (why((r, v.CAN_NOT_GO_THROUGH, v.iri(p))) if why else None) or "asserted")
                                     for p in cngt),
        can_not_rotate_in_place=tuple(cnrip),
        places=tuple(view.places),
        objects=tuple(view.objects),
        connections=view.connections,
        relationships=view.rel_total,
    )
