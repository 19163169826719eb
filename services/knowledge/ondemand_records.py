"""One individual's record in an on-demand database (PlaceInfo, ObjectInfo), read from the fact index.

A robot that works on the whole 100x campus has 11,801 places and 16,031 objects: each record is
read from its subject's row of the index (`FactIndex.row`, one lookup per subject, not one per
property) and made without the frozen dataclass's `__init__` (which sets each field with its own
`object.__setattr__`: 7.6 against 1.6 us a PlaceInfo on the machine we measured). The values are
those `FactIndex.value`, `types` and `asserted_objects` give; tests/knowledge/test_ondemand_fast.py
compares every row with the reader that uses them one property at a time.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, TypeVar, cast

from schemas import DoorState, ObjectInfo, PlaceInfo, SensorKind
from schemas.tables import fills_dict
from services.domain.geometry import parse_wkt_polygon

from . import vocab as v
from .facts import FactIndex, value_of
from .terms import NUMERIC_TYPES as _NUMERIC
from .terms import Lit, lit

__all__ = ["place_info", "object_info", "most_specific", "relationships", "Specific", "make_record"]

Specific = dict[frozenset[Any], tuple[str, ...]]  # classes (as stored) -> their most specific ones
R = TypeVar("R")

_SENSING = {"glass": "ultrasonic", "wood": "depth", "steel": "depth"}
_SENSOR_KINDS = {k.value: k for k in SensorKind}  # a dict lookup: Enum(value) is slow on big maps
_DOOR_STATES = {d.value: d for d in DoorState}
_TRUE = lit(True)
_NS = v.NS
_NS_LEN = len(v.NS)


def make_record(cls: type[R]) -> Callable[..., R]:
    """A maker of `cls` records from every field by keyword, filling the instance's `__dict__`
    (as the codec's decoder does); a record with invariants (`__post_init__`) or slots is made
    by its constructor."""
    if not fills_dict(cls):
        return cls
    names = frozenset(f.name for f in dataclasses.fields(cast(Any, cls)))  # a dataclass: fills_dict
    new = object.__new__

    def make(**fields: Any) -> R:
        obj = new(cls)
        obj.__dict__.update(fields)
        return obj

    make.fields = names  # type: ignore[attr-defined]  # what the equivalence test checks against
    return make


_new_place = make_record(PlaceInfo)
_new_object = make_record(ObjectInfo)


def most_specific(facts: FactIndex, stored: Any, memo: Specific) -> tuple[str, ...]:
    """The classes none of the others is a subclass of (local names, sorted), of a subject's
    rdf:type in its stored form (one IRI or a set); kept per set of classes (the T-box does not
    change under a typed update)."""
    key = frozenset(stored) if stored.__class__ is set else frozenset((stored,))
    hit = memo.get(key)
    if hit is not None:
        return hit
    classes = {c for c in key if c.__class__ is str}
    supers: set[str] = set()
    for c in classes:
        stack = list(facts.iris(c, v.RDFS_SUBCLASSOF))
        while stack:
            s = stack.pop()
            if s not in supers:
                supers.add(s)
                stack.extend(facts.iris(s, v.RDFS_SUBCLASSOF))
    hit = memo[key] = tuple(sorted(v.local(c) for c in classes if c not in supers and c.startswith(_NS)))
    return hit


def _num(x: Any) -> float | None:
    """`_float` of ondemand.py on a stored form: an int or float value as a float, else None
    (one literal of a numeric type, the common case, read here without `value_of`)."""
    if x is None:
        return None
    if x.__class__ is Lit and x[1] in _NUMERIC:
        try:
            return float(x[0])
        except ValueError:
            return None  # a lexical form that does not parse stays a string: not a number
    val = value_of(x)
    c = val.__class__
    return float(val) if c is float or c is int else None  # type: ignore[arg-type]


def _asserted_iris(facts: FactIndex, s: str, p: str, x: Any) -> list[str]:
    """The IRI objects of (s, p) in stored form `x` that are asserted."""
    if x is None:
        return []
    is_asserted = facts.is_asserted
    if x.__class__ is set:
        return [o for o in x if o.__class__ is str and is_asserted((s, p, o))]
    return [x] if x.__class__ is str and is_asserted((s, p, x)) else []


def _local(s: str) -> str:
    return s[_NS_LEN:] if s.startswith(_NS) else s


def place_info(facts: FactIndex, p: str, memo: Specific, row: Mapping[str, Any] | None = None) -> PlaceInfo:
    g = (facts.row(p) if row is None else row).get
    boundary: tuple[tuple[float, float], ...] = ()
    b = value_of(g(v.BOUNDARY))
    if b.__class__ is str:
        try:
            boundary = parse_wkt_polygon(b)
        except ValueError:
            boundary = ()
    floor = value_of(g(v.FLOOR_LEVEL))
    opened = value_of(g(v.CAN_BE_OPENED_BY_ROBOT))
    leaf = g(v.IS_LEAF_PLACE)
    types = g(v.RDF_TYPE)
    return _new_place(
        name=_local(p),
        classes=most_specific(facts, types, memo) if types is not None else (),
        is_leaf=leaf is not None and (_TRUE in leaf if leaf.__class__ is set else leaf == _TRUE),
        inside=tuple(sorted(_local(x) for x in _asserted_iris(facts, p, v.IS_INSIDE_OF, g(v.IS_INSIDE_OF)))),
        x=_num(g(v.POSITION_X)), y=_num(g(v.POSITION_Y)), z=_num(g(v.POSITION_Z)),
        floor=floor if floor.__class__ is int else None,
        boundary=boundary,
        entrance_size=_num(g(v.ENTRANCE_SIZE)),
        available_start=_num(g(v.AVAILABLE_START_TIME)),
        available_end=_num(g(v.AVAILABLE_END_TIME)),
        can_be_opened_by_robot=opened if opened.__class__ is bool else None,
        blocked=value_of(g(v.IS_BLOCKED)) is True,
        single_robot=value_of(g(v.SINGLE_ROBOT)) is True,
    )


def object_info(facts: FactIndex, o: str, memo: Specific, row: Mapping[str, Any] | None = None) -> ObjectInfo:
    g = (facts.row(o) if row is None else row).get
    material = value_of(g(v.MATERIAL))
    inside = _asserted_iris(facts, o, v.IS_INSIDE_OF, g(v.IS_INSIDE_OF))
    types = g(v.RDF_TYPE)
    return _new_object(
        name=_local(o), classes=most_specific(facts, types, memo) if types is not None else (),
        inside=_local(min(inside)) if inside else None,
        x=_num(g(v.POSITION_X)), y=_num(g(v.POSITION_Y)), z=_num(g(v.POSITION_Z)),
        material=material if isinstance(material, str) else None,
        sensing=_sensing(value_of(g(v.SENSING)), material),
        state=_door_state(value_of(g(v.DOOR_STATE))),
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


def relationships(targets: tuple[str, ...], members: set[str] | frozenset[str]) -> int:
    """How many of a subject's IRI objects (`FactIndex.iri_objects`) end at a member (Table 5's count)."""
    return sum(map(members.__contains__, targets))
