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
import itertools
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar, cast

from schemas import DoorState, ObjectInfo, PlaceInfo, SensorKind
from schemas.tables import fills_dict, records_from_dicts
from services.domain.geometry import parse_wkt_polygon

from . import vocab as v
from .facts import FactIndex, value_of
from .terms import NUMERIC_TYPES as _NUMERIC
from .terms import Lit, lit

__all__ = ["place_info", "object_info", "place_infos", "object_infos", "most_specific", "relationships", "Specific",
           "make_record", "PLACE_FIELDS", "OBJECT_FIELDS"]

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


def _columns(rows: list[Mapping[str, Any]], preds: tuple[str, ...]) -> dict[str, Sequence[Any]]:
    """Each row's stored form under each of `preds` (None: no fact), as one column per predicate:
    each row is read once for all of them (a campus database's 28k rows do not stay in the cache
    from one column's pass to the next), then the values are turned into columns in C."""
    values = [tuple(map(row.get, preds)) for row in rows]
    return dict(zip(preds, zip(*values, strict=True), strict=True))


def _nums(col: Sequence[Any]) -> list[float | None]:
    """`_num` of each stored form: one numeric literal, the common case, read without a call."""
    num = _NUMERIC
    out: list[float | None] = []
    add = out.append
    for x in col:
        if x is None:
            add(None)
        elif x.__class__ is Lit and x[1] in num:
            try:
                add(float(x[0]))
            except ValueError:
                add(None)
        else:
            add(_num(x))
    return out


def _values(col: Sequence[Any]) -> list[object | None]:
    """`value_of` of each stored form (None for no fact, without a call)."""
    return [None if x is None else value_of(x) for x in col]


def _inside(facts: FactIndex, subjects: Sequence[str], col: Sequence[Any]) -> list[list[str]]:
    """The asserted IRI objects of each subject's isInsideOf (`_asserted_iris`)."""
    is_asserted, p = facts.is_asserted, v.IS_INSIDE_OF
    out: list[list[str]] = []
    add = out.append
    for s, x in zip(subjects, col, strict=True):
        if x is None:
            add([])
        elif x.__class__ is set:
            add([o for o in x if o.__class__ is str and is_asserted((s, p, o))])
        else:
            add([x] if x.__class__ is str and is_asserted((s, p, x)) else [])
    return out


def _classes(facts: FactIndex, col: Sequence[Any], memo: Specific) -> list[tuple[str, ...]]:
    return [() if t is None else most_specific(facts, t, memo) for t in col]


def _boundary(b: object) -> tuple[tuple[float, float], ...]:
    if b.__class__ is not str:
        return ()
    try:
        return parse_wkt_polygon(b)
    except ValueError:
        return ()


PLACE_FIELDS = tuple(f.name for f in dataclasses.fields(PlaceInfo))  # a record's fields, in order
_PLACE_PREDICATES = (v.FLOOR_LEVEL, v.CAN_BE_OPENED_BY_ROBOT, v.RDF_TYPE, v.IS_LEAF_PLACE, v.IS_INSIDE_OF, v.POSITION_X,
                     v.POSITION_Y, v.POSITION_Z, v.BOUNDARY, v.ENTRANCE_SIZE, v.AVAILABLE_START_TIME,
                     v.AVAILABLE_END_TIME, v.IS_BLOCKED, v.SINGLE_ROBOT)
_OBJECT_PREDICATES = (v.MATERIAL, v.RDF_TYPE, v.IS_INSIDE_OF, v.POSITION_X, v.POSITION_Y, v.POSITION_Z, v.SENSING,
                      v.DOOR_STATE)
OBJECT_FIELDS = tuple(f.name for f in dataclasses.fields(ObjectInfo))


def place_infos(facts: FactIndex, subjects: Sequence[str], memo: Specific) -> list[PlaceInfo]:
    """`place_info` of each subject, a column at a time: the campus robot's 11,801 places of a
    database from nothing (each property read for all rows in C, each record's fields set whole)."""
    if not fills_dict(PlaceInfo) or not subjects:
        return [place_info(facts, p, memo) for p in subjects]
    col = _columns(facts.rows(subjects), _PLACE_PREDICATES).__getitem__
    floors = _values(col(v.FLOOR_LEVEL))
    opened = _values(col(v.CAN_BE_OPENED_BY_ROBOT))
    true = _TRUE
    columns = (
        [_local(p) for p in subjects],
        _classes(facts, col(v.RDF_TYPE), memo),
        [leaf is not None and (true in leaf if leaf.__class__ is set else leaf == true) for leaf in col(v.IS_LEAF_PLACE)],
        [tuple(sorted(map(_local, xs))) for xs in _inside(facts, subjects, col(v.IS_INSIDE_OF))],
        _nums(col(v.POSITION_X)), _nums(col(v.POSITION_Y)), _nums(col(v.POSITION_Z)),
        [f if f.__class__ is int else None for f in floors],
        list(map(_boundary, _values(col(v.BOUNDARY)))),
        _nums(col(v.ENTRANCE_SIZE)), _nums(col(v.AVAILABLE_START_TIME)), _nums(col(v.AVAILABLE_END_TIME)),
        [o if o.__class__ is bool else None for o in opened],
        [x is True for x in _values(col(v.IS_BLOCKED))],
        [x is True for x in _values(col(v.SINGLE_ROBOT))],
    )
    return _records(PlaceInfo, PLACE_FIELDS, columns, len(subjects))


def object_infos(facts: FactIndex, subjects: Sequence[str], memo: Specific) -> list[ObjectInfo]:
    """`object_info` of each subject, a column at a time (see `place_infos`)."""
    if not fills_dict(ObjectInfo) or not subjects:
        return [object_info(facts, o, memo) for o in subjects]
    col = _columns(facts.rows(subjects), _OBJECT_PREDICATES).__getitem__
    materials = _values(col(v.MATERIAL))
    columns = (
        [_local(o) for o in subjects],
        _classes(facts, col(v.RDF_TYPE), memo),
        [_local(min(xs)) if xs else None for xs in _inside(facts, subjects, col(v.IS_INSIDE_OF))],
        _nums(col(v.POSITION_X)), _nums(col(v.POSITION_Y)), _nums(col(v.POSITION_Z)),
        [m if isinstance(m, str) else None for m in materials],
        list(map(_sensing, _values(col(v.SENSING)), materials)),
        list(map(_door_state, _values(col(v.DOOR_STATE)))),
    )
    return _records(ObjectInfo, OBJECT_FIELDS, columns, len(subjects))


def _records(cls: type[R], fields: tuple[str, ...], columns: tuple[list[Any], ...], n: int) -> list[R]:
    """`n` records of `cls` whose fields, in `fields` order, are the `columns`."""
    assert len(columns) == len(fields)
    return records_from_dicts(cls, map(dict, map(zip, itertools.repeat(fields), zip(*columns, strict=True))), n)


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
