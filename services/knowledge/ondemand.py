"""The per-robot on-demand database (the paper's section 5.2, Table 5). Pure: reads a FactIndex.

Which individuals belong to a robot's database is the definition behind Table 5's counts (see
`robot_scope` and services/knowledge/data/README.md).
"""

from __future__ import annotations

import bisect
import dataclasses
import itertools
import operator
from collections.abc import Callable
from collections.abc import Set as AbstractSet
from typing import TypeVar

from schemas import ErrorCode, ObjectInfo, OnDemandDatabase, PlaceInfo, TosmError

from . import vocab as v
from .facts import FactIndex
from .ondemand_records import (
    Specific,
    most_specific,
    object_info,
    object_infos,
    place_info,
    place_infos,
    relationships,
)
from .terms import Triple

__all__ = ["build_ondemand", "UnknownRobot", "robot_scope", "InfoCache", "objects_only"]


_FIRST, _SECOND = operator.itemgetter(0), operator.itemgetter(1)


class UnknownRobot(TosmError):
    code = ErrorCode.UNKNOWN_ROBOT


def _float(facts: FactIndex, s: str, p: str) -> float | None:
    val = facts.value(s, p)
    return float(val) if isinstance(val, int | float) and not isinstance(val, bool) else None


def _by_name(xs: set[str]) -> list[str]:
    """`sorted(xs, key=v.local)`: when the first and last IRIs in plain order are both in the TOSM
    namespace, every one between them is, and plain order is local-name order (a C comparison
    per pair instead of a Python key per member)."""
    out = sorted(xs)
    if out and not (out[0].startswith(v.NS) and out[-1].startswith(v.NS)):
        out.sort(key=v.local)
    return out


def _local_names(xs: set[str]) -> tuple[str, ...]:
    """`tuple(sorted(v.local(x) for x in xs))`, by `_by_name`'s plain-order argument."""
    out = sorted(xs)
    if out and out[0].startswith(v.NS) and out[-1].startswith(v.NS):
        n = len(v.NS)
        return tuple([x[n:] for x in out])
    return tuple(sorted(v.local(x) for x in out))


def robot_scope(facts: FactIndex, robot: str, leaf_places: AbstractSet[str] | None = None,
                ) -> tuple[set[str], set[str], set[str]]:
    """(working leaf places, all places of the database, objects of the database) of a robot.

    The same definition as Table 5's counts (sitegen/counts.py): the area is the places the robot
    is asserted to work at and every place inside them; the database's places are the area plus
    the place on the far side of each of its doorways; its objects are those inside the area
    (found from the area's members, not by a walk over every object of the map). `leaf_places`:
    the map's leaf places, if known (`InfoCache.leaf_places`).
    """
    return _scope(facts, v.iri(robot), leaf_places)[:3]


def _scope(facts: FactIndex, r: str, leaf_places: AbstractSet[str] | None,
           ) -> tuple[set[str], set[str], set[str], set[str], set[str]]:
    """`robot_scope`, the places the robot is asserted to work at and its area (those and every
    place inside them: what an object must be inside of to be in the database)."""
    working = facts.iris(r, v.CAN_WORKING_AT)
    leaves = (working & leaf_places if leaf_places is not None
              else facts.where_true(working, v.IS_LEAF_PLACE))
    asserted = {p for p in facts.asserted_objects(r, v.CAN_WORKING_AT) if isinstance(p, str)}
    all_places = facts.instances(v.PLACE)
    # the unions first, one intersection after (a campus robot works at 4,620 places)
    inside = facts.subjects_of_any(v.IS_INSIDE_OF, asserted)
    area = asserted | (inside & all_places)
    doorways = leaves & facts.instances(v.DOORWAY)
    places = area | (all_places & facts.objects_of_any(doorways, v.IS_CONNECTED_TO))
    if not facts.has_type(v.IS_INSIDE_OF, v.OWL_TRANSITIVE):
        inside = facts.subjects_of_any(v.IS_INSIDE_OF, area)
    # else what is inside a place of the area is inside an asserted place: the closure says so, and
    # the union over the 11k places of a campus robot's area is not made again (10 ms)
    objects = inside & facts.instances(v.OBJECT)
    return leaves, places, objects, asserted, area


_IN_NS = operator.methodcaller("startswith", v.NS)
R = TypeVar("R")


@dataclasses.dataclass(frozen=True)
class _Names:
    """IRIs in `_by_name`'s order, and whether that is plain order (all of them in the TOSM
    namespace, as in every generated site): a member's position is then found by bisection."""

    names: list[str]
    plain: bool

    @classmethod
    def of(cls, xs: set[str]) -> _Names:
        out = _by_name(xs)
        return cls(out, all(map(_IN_NS, out)))

    def position(self, s: str) -> int | None:
        """Where `s` is, or None when it is not one of them."""
        names = self.names
        if self.plain:
            i = bisect.bisect_left(names, s)
            return i if i < len(names) and names[i] == s else None
        key = v.local(s)  # ordered by local name, IRIs of one local name in plain order
        i = bisect.bisect_left(names, key, key=v.local)
        while i < len(names) and v.local(names[i]) == key:
            if names[i] == s:
                return i
            i += 1
        return None

    def changed(self, now: set[str], gone: set[str], new: set[str], records: list[R] | None,
                record_of: Callable[[str], R]) -> tuple[_Names, list[R] | None]:
        """`_Names.of(now)`, where `now` is these names less `gone` and with `new`, with `records`
        (one per name, in order) changed alike: in plain order each name is put in or taken out in
        its place (the 16k objects of a campus robot are not sorted again for one), else all sorted."""
        if not (self.plain and all(map(_IN_NS, new))):
            fresh = _Names.of(now)
            return fresh, None if records is None else list(map(record_of, fresh.names))
        out = self.names[:]
        for n in gone:
            i = bisect.bisect_left(out, n)
            if i < len(out) and out[i] == n:
                del out[i]
                if records is not None:
                    del records[i]
        for n in sorted(new):
            i = bisect.bisect_left(out, n)
            out.insert(i, n)
            if records is not None:
                records.insert(i, record_of(n))
        return _Names(out, True), records


# (working leaves, places, objects, places by name, objects by name, asserted working places'
# names, area)
Scope = tuple[set[str], set[str], set[str], _Names, _Names, tuple[str, ...], set[str]]


class InfoCache:
    """Per-individual PlaceInfo/ObjectInfo records and connection lists, reused across robots
    and revisions; the core drops the entries of every subject an update touches. Each robot's
    scope (`robot_scope`) and its database as last built (`_View`) are kept too, until an update changes
    what a scope is made of (`drop_scopes`: types, containment, working area, connections). An update
    that changes only objects' types or containment (an object added, moved to another place or
    removed: what perception sends most) keeps them: each scope checks those objects again at its
    robot's next build (`objects_moved`), so that build costs what the change touched, not the map."""

    def __init__(self) -> None:
        self.places: dict[str, PlaceInfo] = {}
        self.objects: dict[str, ObjectInfo] = {}
        self.edges: dict[str, tuple[str, ...]] = {}  # subject -> its IRI objects (`FactIndex.iri_objects`)
        self.links: dict[str, tuple[tuple[str, tuple[str, str]], ...]] = {}  # place -> (neighbour, name pair)
        self.specific: Specific = {}  # most_specific per set of classes
        # robot -> (leaves, places, objects, places by name, objects by name, asserted work by name)
        self.scopes: dict[str, Scope] = {}
        self.views: dict[str, _View] = {}  # robot -> its database as last built (see `_View`)
        self.recheck: dict[str, set[str]] = {}  # robot -> objects its kept scope must check again
        self._leaves: set[str] | None = None  # the map's leaf places, kept across robots
        self._leaves_dirty: set[str] = set()  # subjects touched since: read again at the next use
        self._site_names: dict[str, _Names] = {}  # class -> its instances' names (`names_of`)
        self._pairs: tuple[tuple[str, str], ...] = ()  # the most connections a database had, sorted

    def shared(self) -> InfoCache:
        """A cache holding this one's per-individual records and leaf places, and no robot's scope
        or database: what a robot never asked before finds in a service that built others'."""
        out = InfoCache()
        out.places, out.objects, out.edges = dict(self.places), dict(self.objects), dict(self.edges)
        out.links, out.specific = dict(self.links), dict(self.specific)
        out._site_names, out._pairs = dict(self._site_names), self._pairs
        if self._leaves is not None:
            out._leaves, out._leaves_dirty = set(self._leaves), set(self._leaves_dirty)
        return out

    def leaf_places(self, facts: FactIndex) -> set[str]:
        """The subjects whose isLeafPlace is true: one map-wide read, then per touched subject,
        so a robot's working leaves are a set intersection."""
        if self._leaves is None:
            self._leaves = facts.where_true(facts.subjects_with(v.IS_LEAF_PLACE), v.IS_LEAF_PLACE)
            self._leaves_dirty.clear()
        elif self._leaves_dirty:
            self._leaves -= self._leaves_dirty
            self._leaves |= facts.where_true(self._leaves_dirty, v.IS_LEAF_PLACE)
            self._leaves_dirty.clear()
        return self._leaves

    def names_of(self, facts: FactIndex, cls: str, xs: set[str]) -> _Names:
        """`_Names.of(xs)` for instances `xs` of `cls`: the names of all the map's instances, sorted
        once and kept, less those not in `xs` (a new robot of a campus sorts none of its 27k members).
        Exact whatever was kept: when the kept names miss one of `xs`, `xs` is sorted."""
        site = self._site_names.get(cls)
        if site is None:
            site = self._site_names[cls] = _Names.of(set(facts.instances(cls)))
        if not site.plain or 8 * len(xs) < len(site.names):
            return _Names.of(xs)  # a few of many: sorting them is quicker
        names = list(filter(xs.__contains__, site.names))
        if len(names) != len(xs):  # one of them is not among the kept names
            return _Names.of(xs)
        return _Names(names, True)

    def sorted_pairs(self, pairs: set[tuple[str, str]]) -> tuple[tuple[str, str], ...]:
        """`tuple(sorted(pairs))`: the most connections a database built before had, sorted then
        and kept, less those not in `pairs` (a campus robot's 11k pairs are not sorted again). Exact
        whatever was kept: when the kept pairs miss one of `pairs`, `pairs` is sorted."""
        kept = self._pairs
        if pairs and 8 * len(pairs) >= len(kept):
            out = tuple(filter(pairs.__contains__, kept))
            if len(out) == len(pairs):
                return out
        out = tuple(sorted(pairs))
        if len(out) > len(kept):
            self._pairs = out
        return out

    def invalidate(self, subjects: set[str]) -> None:
        for s in subjects:
            self.places.pop(s, None)
            self.objects.pop(s, None)
            self.links.pop(s, None)
            self.edges.pop(s, None)
        for view in self.views.values():
            view.dirty |= subjects
        if self._leaves is not None:
            self._leaves_dirty |= subjects

    def objects_moved(self, objects: set[str], pointing: set[str]) -> None:
        """An update changed only the types or containment of `objects`: every kept scope checks
        whether each is in it at its robot's next build. `pointing`: the subjects with an edge to
        one of them, whose relationships inside a scope change with the objects' membership."""
        for view in self.views.values():
            view.dirty |= pointing
        self._site_names.pop(v.OBJECT, None)
        for robot in list(self.scopes):
            pending = self.recheck.setdefault(robot, set())
            pending |= objects
            if len(pending) > RECHECK_LIMIT:  # a robot not asked for a long while: built anew when it is
                del self.scopes[robot], self.recheck[robot]
                self.views.pop(robot, None)

    def drop_scopes(self) -> None:
        self._site_names.clear()
        self._pairs = ()
        self.scopes.clear()
        self.views.clear()
        self.recheck.clear()

    def clear(self) -> None:
        self.specific.clear()  # a SPARQL Update may change the T-box
        self._leaves = None
        self.places.clear()
        self.objects.clear()
        self.links.clear()
        self.edges.clear()
        self.drop_scopes()


#: Objects a kept scope checks again at most: past this many (perception's changes while its robot
#: was not asked) its scope is dropped and built anew at the next ask, which costs less then.
RECHECK_LIMIT = 4096

#: Predicates whose facts make up a robot's scope: a change to one of them drops the kept scopes.
SCOPE_PREDICATES: frozenset[str] = frozenset({v.RDF_TYPE, v.IS_INSIDE_OF, v.CAN_WORKING_AT, v.IS_LEAF_PLACE,
                                              v.IS_CONNECTED_TO})


_OBJECT_SCOPE_PREDICATES = frozenset({v.RDF_TYPE, v.IS_INSIDE_OF})
_NOT_OBJECTS = (v.PLACE, v.ROBOT)


def objects_only(facts: FactIndex, scoped: list[Triple], removed: tuple[Triple, ...]) -> set[str] | None:
    """The objects whose types or containment the `scoped` facts (an update's, under
    SCOPE_PREDICATES) are about, when that is all they are about, with `facts` after the update
    and `removed` its removed facts; None when one is about a place, a robot or anything else
    (the kept scopes are then dropped). An object here is an individual of the class Object, before
    or after the update, and of neither Place nor Robot before or after it."""
    subjects = {t[0] for t in scoped}
    if any(t[1] not in _OBJECT_SCOPE_PREDICATES for t in scoped):
        return None
    was: dict[str, set[str]] = {}  # subject -> which of Object, Place and Robot it was and is no more
    for t in removed:
        if t[1] == v.RDF_TYPE and t[0] in subjects and t[2] in (v.OBJECT, *_NOT_OBJECTS):
            was.setdefault(t[0], set()).add(t[2])
    for s in subjects:
        before = was.get(s, set())
        if any(c in before or facts.has_type(s, c) for c in _NOT_OBJECTS):
            return None
        if v.OBJECT not in before and not facts.has_type(s, v.OBJECT):
            return None
    return subjects


def links_of(facts: FactIndex, p: str) -> tuple[tuple[str, tuple[str, str]], ...]:
    """A place's neighbours, each with the connection's unordered name pair."""
    here = v.local(p)
    out = []
    for q in facts.iris(p, v.IS_CONNECTED_TO):
        if q != p:
            there = v.local(q)
            out.append((q, (here, there) if here <= there else (there, here)))
    return tuple(out)


def links_of_all(facts: FactIndex, places: list[str]) -> list[tuple[tuple[str, tuple[str, str]], ...]]:
    """`links_of` of each place (a database from nothing has 11k), the same links in an order of
    their own: each place's isConnectedTo read from its row, its name made once."""
    ns, n = v.NS, len(v.NS)
    out: list[tuple[tuple[str, tuple[str, str]], ...]] = []
    add = out.append
    for p, row in zip(places, facts.rows(places), strict=True):
        x = row.get(v.IS_CONNECTED_TO)
        if x is None:
            add(())
            continue
        here = p[n:] if p.startswith(ns) else p
        found = []
        for q in (x if x.__class__ is set else (x,)):
            if q.__class__ is str and q != p:
                there = q[n:] if q.startswith(ns) else q
                found.append((q, (here, there) if here <= there else (there, here)))
        add(tuple(found))
    return out


@dataclasses.dataclass
class _View:
    """One robot's database as last built, kept with its scope: the next build re-reads only the
    members an update touched since (`dirty`), so its cost follows the change, not the map."""

    places: list[PlaceInfo]
    place_names: _Names  # the places' names, in the records' order
    objects: list[ObjectInfo]
    object_names: _Names
    connections: tuple[tuple[str, str], ...]
    can_working_at: tuple[str, ...]
    asserted_work: tuple[str, ...]
    rel: dict[str, int]  # member -> its relationships inside the scope
    rel_total: int
    dirty: set[str] = dataclasses.field(default_factory=set)


def _view(facts: FactIndex, r: str, scope: Scope, cache: InfoCache) -> _View:
    leaves, places, objects, places_by_name, objects_by_name, asserted_work, _area = scope
    known_places, known_objects, known_links, known_edges = cache.places, cache.objects, cache.links, cache.edges
    members = places | objects
    members.add(r)
    # what no other robot's database made, made a column at a time (a campus database from nothing:
    # 28k records)
    new_places, new_objects = list(places - known_places.keys()), list(objects - known_objects.keys())
    unlinked, new_members = list(places - known_links.keys()), list(members - known_edges.keys())
    known_places.update(zip(new_places, place_infos(facts, new_places, cache.specific), strict=True))
    known_objects.update(zip(new_objects, object_infos(facts, new_objects, cache.specific), strict=True))
    known_links.update(zip(unlinked, links_of_all(facts, unlinked), strict=True))
    known_edges.update(zip(new_members, facts.iri_objects_of(new_members, v.RDF_TYPE), strict=True))
    place_records = list(map(known_places.__getitem__, places_by_name.names))  # by name, as schemas.ondemand.patch orders them
    object_records = list(map(known_objects.__getitem__, objects_by_name.names))
    # every loop over the 27k members of a campus robot's database below runs in C
    links = list(itertools.chain.from_iterable(map(known_links.__getitem__, places)))
    connections = set(itertools.compress(map(_SECOND, links), map(places.__contains__, map(_FIRST, links))))
    rel = _inside_counts(members, known_edges)
    return _View(places=place_records, place_names=places_by_name, objects=object_records, object_names=objects_by_name,
                 connections=cache.sorted_pairs(connections),
                 can_working_at=_working_names(leaves, places, places_by_name), asserted_work=asserted_work,
                 rel=rel, rel_total=sum(rel.values()))


def _working_names(leaves: set[str], places: set[str], places_by_name: _Names) -> tuple[str, ...]:
    """`_local_names(leaves)`: the working leaves are places of the database (inside the area), so
    in plain order they are the places' names, in order, that are working leaves (no sort)."""
    if not (places_by_name.plain and leaves <= places):
        return _local_names(leaves)
    n = len(v.NS)
    return tuple([x[n:] for x in filter(leaves.__contains__, places_by_name.names)])


def _inside_counts(members: set[str], edges: dict[str, tuple[str, ...]]) -> dict[str, int]:
    """Each member's relationships inside `members` (`relationships` of its edges): all of a
    member's edges end inside but for the few members on the scope's rim (20 of the 27k of a campus
    robot's), so a C subset test gives most counts as the edges' number."""
    inside, ends_inside = members.issuperset, members.__contains__
    return {s: len(e) if inside(e) else sum(map(ends_inside, e)) for s in members for e in (edges[s],)}


def _relationships(facts: FactIndex, s: str, members: set[str], cache: InfoCache) -> int:
    targets = cache.edges.get(s)
    if targets is None:
        targets = cache.edges[s] = facts.iri_objects(s, v.RDF_TYPE)
    return relationships(targets, members)


def _refresh(facts: FactIndex, view: _View, members: set[str], cache: InfoCache) -> None:
    """Re-read the touched members of a kept view (its scope is unchanged: `drop_scopes` would
    have dropped it otherwise)."""
    for s in view.dirty:
        i = view.place_names.position(s)
        if i is not None:
            info = cache.places.get(s)
            if info is None:
                info = cache.places[s] = place_info(facts, s, cache.specific)
            view.places[i] = info
        j = view.object_names.position(s)
        if j is not None:
            oinfo = cache.objects.get(s)
            if oinfo is None:
                oinfo = cache.objects[s] = object_info(facts, s, cache.specific)
            view.objects[j] = oinfo
        old = view.rel.get(s)
        if old is not None:
            n = view.rel[s] = _relationships(facts, s, members, cache)
            view.rel_total += n - old
    view.dirty.clear()


def _recheck_objects(facts: FactIndex, r: str, scope: Scope, objects: set[str], view: _View | None,
                     cache: InfoCache) -> Scope:
    """The scope with each of `objects` in it or not as `_scope` would find it now (an object of the
    map inside a place of the area), and its robot's kept database view with their records and
    relationships; the rest of the scope is what it was (the update changed only objects)."""
    leaves, places, in_scope, places_by_name, objects_by_name, asserted_work, area = scope
    now = {o for o in objects if facts.has_type(o, v.OBJECT) and not area.isdisjoint(facts.iris(o, v.IS_INSIDE_OF))}
    gone, new = (objects - now) & in_scope, now - in_scope
    if not gone and not new:
        return scope
    in_scope = in_scope - gone
    in_scope |= new
    known = cache.objects

    def record(o: str) -> ObjectInfo:
        info = known.get(o)
        if info is None:
            info = known[o] = object_info(facts, o, cache.specific)
        return info

    objects_by_name, records = objects_by_name.changed(in_scope, gone, new, None if view is None else view.objects,
                                                       record)
    if view is not None:
        assert records is not None
        view.objects, view.object_names = records, objects_by_name
        for o in gone:
            view.rel_total -= view.rel.pop(o, 0)
        edges = cache.edges
        for o in new:  # its own edges; the subjects with an edge to it are marked dirty
            targets = edges.get(o)
            if targets is None:
                targets = edges[o] = facts.iri_objects(o, v.RDF_TYPE)
            view.rel[o] = n = sum(1 for t in targets if t in places or t in in_scope or t == r)
            view.rel_total += n
    return leaves, places, in_scope, places_by_name, objects_by_name, asserted_work, area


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
    recheck = cache.recheck.pop(robot, None)
    if scope is None:
        lv, pl, ob, work, area = _scope(facts, r, cache.leaf_places(facts))
        scope = cache.scopes[robot] = (lv, pl, ob, cache.names_of(facts, v.PLACE, pl), cache.names_of(facts, v.OBJECT, ob),
                                       _local_names(work), area)
    elif recheck:
        scope = cache.scopes[robot] = _recheck_objects(facts, r, scope, recheck, cache.views.get(robot), cache)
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
        robot_classes=most_specific(facts, facts.types(r), {}),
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
