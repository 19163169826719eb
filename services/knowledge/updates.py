"""Typed map updates -> asserted triples to add and remove. Pure: validates against a FactIndex.

Every change is checked before anything is applied; one bad change rejects the whole batch.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

from schemas import ChangeKind, ErrorCode, MapChange, TosmError
from schemas.keys import valid_chunk
from services.domain.geometry import contains, parse_wkt_polygon

from . import vocab as v
from .facts import FactIndex
from .terms import Lit, Triple, lit

__all__ = ["UpdateError", "plan_changes", "ChangeSet", "DOOR_STATES"]

DOOR_STATES = ("open", "closed", "ajar", "unknown")


class UpdateError(TosmError):
    code = ErrorCode.BAD_REQUEST


@dataclasses.dataclass
class ChangeSet:
    add: list[Triple] = dataclasses.field(default_factory=list)
    remove: list[Triple] = dataclasses.field(default_factory=list)


def _ind(facts: FactIndex, name: str, cls: str, what: str) -> str:
    if not isinstance(name, str) or not valid_chunk(name):
        raise UpdateError(f"{what} {name!r} is not a valid individual name", ErrorCode.BAD_REQUEST)
    full = v.iri(name)
    if not facts.has_type(full, cls):
        if not facts.exists(full):
            raise UpdateError(f"unknown {what} {name!r}: no such individual in the map", ErrorCode.UNKNOWN_INDIVIDUAL)
        raise UpdateError(f"{name!r} is not a {v.local(cls)}", ErrorCode.BAD_REQUEST)
    return full


def _leaf(facts: FactIndex, name: str) -> str:
    full = _ind(facts, name, v.PLACE, "place")
    if facts.value(full, v.IS_LEAF_PLACE) is not True:
        raise UpdateError(f"{name!r} is not a leaf place", ErrorCode.BAD_REQUEST)
    return full


def _replace(facts: FactIndex, cs: ChangeSet, s: str, p: str, o: str | Lit) -> None:
    for old in facts.asserted_objects(s, p):
        cs.remove.append((s, p, old))
    cs.add.append((s, p, o))


def _coords(ch: MapChange) -> tuple[float, float, float]:
    if ch.x is None or ch.y is None:
        raise UpdateError(f"{ch.kind.value} of {ch.subject!r} needs x and y", ErrorCode.BAD_REQUEST)
    for val in (ch.x, ch.y, ch.z or 0.0):
        if abs(val) > 1e6:
            raise UpdateError(f"coordinate {val} of {ch.subject!r} is outside the site", ErrorCode.BAD_REQUEST)
    return ch.x, ch.y, ch.z or 0.0


def place_at(facts: FactIndex, x: float, y: float, z: float) -> str | None:
    """The leaf place whose boundary holds (x, y), nearest in height to z."""
    best: tuple[float, str] | None = None
    for place in facts.subjects(v.IS_LEAF_PLACE, lit(True)):
        b = facts.value(place, v.BOUNDARY)
        if not isinstance(b, str):
            continue
        try:
            poly = parse_wkt_polygon(b)
        except ValueError:
            continue
        if contains(poly, x, y):
            pz = facts.value(place, v.POSITION_Z)
            dz = abs(float(pz) - z) if isinstance(pz, int | float) else 0.0
            if best is None or (dz, place) < best:
                best = (dz, place)
    return best[1] if best is not None and best[0] < 2.5 else None


def _placed(facts: FactIndex, ch: MapChange) -> str:
    if ch.place is not None:
        return _leaf(facts, ch.place)
    x, y, z = _coords(ch)
    found = place_at(facts, x, y, z)
    if found is None:
        raise UpdateError(f"position ({x}, {y}, {z}) of {ch.subject!r} is inside no leaf place", ErrorCode.BAD_REQUEST)
    return found


def plan_changes(facts: FactIndex, changes: Iterable[MapChange]) -> ChangeSet:  # noqa: C901
    cs = ChangeSet()
    seen_new: set[str] = set()
    for ch in changes:
        k = ch.kind
        if k is ChangeKind.OBJECT_ADDED:
            if not valid_chunk(ch.subject):
                raise UpdateError(f"object name {ch.subject!r} is not a valid individual name")
            s = v.iri(ch.subject)
            if facts.exists(s) or s in seen_new:
                raise UpdateError(f"object {ch.subject!r} already exists; use object_moved", ErrorCode.INCONSISTENT)
            if not ch.object_class or not valid_chunk(ch.object_class):
                raise UpdateError(f"object_added {ch.subject!r} needs an object_class")
            cls = v.iri(ch.object_class)
            if not _is_subclass(facts, cls, v.OBJECT):
                raise UpdateError(f"{ch.object_class!r} is not a class of Object in the ontology",
                                  ErrorCode.UNKNOWN_INDIVIDUAL)
            x, y, z = _coords(ch)
            place = _placed(facts, ch)
            seen_new.add(s)
            cs.add += [(s, v.RDF_TYPE, cls), (s, v.IS_INSIDE_OF, place), (s, v.POSITION_X, lit(float(x))),
                       (s, v.POSITION_Y, lit(float(y))), (s, v.POSITION_Z, lit(float(z))),
                       (s, v.HAS_NAME, lit(ch.subject))]
        elif k is ChangeKind.OBJECT_MOVED:
            s = _ind(facts, ch.subject, v.OBJECT, "object")
            x, y, z = _coords(ch)
            place = _placed(facts, ch)
            _replace(facts, cs, s, v.POSITION_X, lit(float(x)))
            _replace(facts, cs, s, v.POSITION_Y, lit(float(y)))
            _replace(facts, cs, s, v.POSITION_Z, lit(float(z)))
            _replace(facts, cs, s, v.IS_INSIDE_OF, place)
        elif k is ChangeKind.OBJECT_REIDENTIFIED:
            s = _ind(facts, ch.subject, v.OBJECT, "object")
            if not ch.new_name or not valid_chunk(ch.new_name):
                raise UpdateError("object_reidentified needs a valid new_name")
            new = v.iri(ch.new_name)
            if facts.exists(new) or new in seen_new:
                raise UpdateError(f"{ch.new_name!r} already exists", ErrorCode.INCONSISTENT)
            seen_new.add(new)
            for p, objs in list(facts.predicates(s).items()):
                for o in list(objs):
                    if facts.is_asserted((s, p, o)):
                        cs.remove.append((s, p, o))
                        cs.add.append((new, p, lit(ch.new_name) if p == v.HAS_NAME else o))
        elif k is ChangeKind.OBJECT_REMOVED:
            s = _ind(facts, ch.subject, v.OBJECT, "object")
            for p, objs in list(facts.predicates(s).items()):
                cs.remove += [(s, p, o) for o in objs if facts.is_asserted((s, p, o))]
        elif k is ChangeKind.DOOR_STATE:
            s = _ind(facts, ch.subject, v.DOOR, "door")
            if ch.state not in DOOR_STATES:
                raise UpdateError(f"door state {ch.state!r} is not one of {', '.join(DOOR_STATES)}")
            if ch.confidence is not None and not 0.0 <= ch.confidence <= 1.0:
                raise UpdateError(f"confidence {ch.confidence} is outside [0, 1]")
            _replace(facts, cs, s, v.DOOR_STATE, lit(ch.state))
        elif k in (ChangeKind.PLACE_BLOCKED, ChangeKind.PLACE_CLEARED):
            s = _leaf(facts, ch.subject)
            if k is ChangeKind.PLACE_BLOCKED:
                _replace(facts, cs, s, v.IS_BLOCKED, lit(True))
            else:
                cs.remove += [(s, v.IS_BLOCKED, o) for o in facts.asserted_objects(s, v.IS_BLOCKED)]
        elif k is ChangeKind.ROBOT_LOCATED:
            s = _ind(facts, ch.subject, v.ROBOT, "robot")
            if ch.place is None:
                raise UpdateError("robot_located needs a place")
            _replace(facts, cs, s, v.IS_LOCATED_AT, _leaf(facts, ch.place))
        elif k is ChangeKind.TASK_ASSIGNED:
            s = _ind(facts, ch.subject, v.ROBOT, "robot")
            if ch.value is None or not 0.0 <= ch.value <= 24.0:
                raise UpdateError(f"task_assigned needs a value in hours of the day [0, 24], got {ch.value!r}")
            _replace(facts, cs, s, v.ASSIGNED_TASK_AT, lit(float(ch.value)))
        elif k in (ChangeKind.CONNECTION_REMOVED, ChangeKind.CONNECTION_ADDED):
            a = _ind(facts, ch.subject, v.PLACE, "place")
            if ch.place is None:
                raise UpdateError(f"{k.value} needs a place")
            b = _ind(facts, ch.place, v.PLACE, "place")
            if k is ChangeKind.CONNECTION_ADDED:
                cs.add.append((a, v.IS_CONNECTED_TO, b))
            else:
                pairs = [(a, v.IS_CONNECTED_TO, b), (b, v.IS_CONNECTED_TO, a)]
                present = [t for t in pairs if facts.is_asserted(t)]
                if not present:
                    raise UpdateError(f"{ch.subject} and {ch.place} are not connected by an assertion",
                                      ErrorCode.NOT_FOUND)
                cs.remove += present
        else:  # pragma: no cover - enum is exhaustive
            raise UpdateError(f"unsupported change kind {k!r}")
    return cs


def _is_subclass(facts: FactIndex, cls: str, root: str) -> bool:
    seen: set[str] = set()
    stack = [cls]
    while stack:
        c = stack.pop()
        if c == root:
            return True
        if c in seen:
            continue
        seen.add(c)
        stack.extend(facts.iris(c, v.RDFS_SUBCLASSOF))
    return False
