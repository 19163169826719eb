"""The on-demand records of every place and object, written beside the facts file at a clean stop,
with each one's IRI objects and each place's links (the rest of what a first database makes).

A robot's database is made of per-individual records (PlaceInfo, ObjectInfo) that every robot
working there shares; making them is most of a first database's cost (28k records, about a second
at the 100x site). They are derived from the facts alone, so the file is written for one facts
file (its token, `factcache.py`) and read only while the store still holds that token and the
map has not changed since the start: a commit removes the token, so the core reads the file
before its first database or its first commit, whichever comes first (the commit then drops the
records of what it touched, as it drops records made since the start). The format names the records'
fields, so a contract change makes old files unused, never misread.
"""

from __future__ import annotations

import dataclasses
import itertools
import marshal
import operator
import os
from typing import Any, BinaryIO

from schemas import DoorState, ObjectInfo, PlaceInfo, SensorKind
from schemas.tables import fills_dict, records_from_dicts

from .facts import FactIndex
from .ondemand import InfoCache, links_of
from .ondemand_records import object_info, place_info
from .store import TripleStore
from .vocab import OBJECT, PLACE, RDF_TYPE

__all__ = ["FILE", "write", "preload", "token_of"]

FILE = "records.marshal"  # inside the store's directory, beside factcache.FILE
_PLACE_FIELDS = tuple(f.name for f in dataclasses.fields(PlaceInfo))
_OBJECT_FIELDS = tuple(f.name for f in dataclasses.fields(ObjectInfo))
_FORMAT = (2, _PLACE_FIELDS, _OBJECT_FIELDS)  # 2: with each member's IRI objects and each place's links
_SENSORS = {k.value: k for k in SensorKind}
_DOORS = {d.value: d for d in DoorState}


def _place_row(p: PlaceInfo) -> tuple[Any, ...]:
    return tuple(getattr(p, f) for f in _PLACE_FIELDS)


def _object_row(o: ObjectInfo) -> tuple[Any, ...]:
    row = {f: getattr(o, f) for f in _OBJECT_FIELDS}
    row["sensing"] = o.sensing.value if o.sensing is not None else None
    row["state"] = o.state.value if o.state is not None else None
    return tuple(row[f] for f in _OBJECT_FIELDS)


def _pairs(pairs: Any) -> bool:
    """Whether `pairs` is a list of 2-tuples (each checked in C)."""
    return type(pairs) is list and set(map(type, pairs)) <= {tuple} and set(map(len, pairs)) <= {2}


def _rows(pairs: Any, fields: tuple[str, ...]) -> tuple[list[str], list[dict[str, Any]]] | None:
    """(IRIs, field dicts in the fields' order) of a file's (IRI, row) pairs, made in C; None when
    a row is not a tuple of one value per field (a file this code did not write)."""
    if not _pairs(pairs):
        return None
    iris, rows = list(map(operator.itemgetter(0), pairs)), list(map(operator.itemgetter(1), pairs))
    if not (set(map(type, rows)) <= {tuple} and set(map(len, rows)) <= {len(fields)}):
        return None
    return iris, list(map(dict, map(zip, itertools.repeat(fields), rows)))


def _head(f: BinaryIO) -> dict[str, Any] | None:
    """The file's header: its length in 8 bytes, then a marshalled dict (`marshal.load` on a file
    reads it piece by piece through Python calls: 0.42 s for the 4 MB of the 100x site's records,
    against a few tens of ms for `marshal.loads` on its bytes)."""
    size = int.from_bytes(f.read(8), "little")
    head = marshal.loads(f.read(size)) if 0 < size < 1 << 20 else None
    return head if isinstance(head, dict) and head.get("format") == _FORMAT else None


def token_of(store: TripleStore) -> str | None:
    """The facts token the records file was written for (its header only), or None."""
    if store.path is None:
        return None
    try:
        with open(store.path / FILE, "rb") as f:
            head = _head(f)
    except (OSError, EOFError, ValueError, TypeError):
        return None
    return head.get("token") if head is not None else None


def write(store: TripleStore, facts: FactIndex, infos: InfoCache) -> bool:
    """Write the records of every place and object of `facts` (those `infos` holds as they are, the
    others made now) for the store's current facts file, unless the file is already for it; False
    without a facts file."""
    token = store.facts_token()
    if store.path is None or token is None:
        return False
    if token_of(store) == token:
        return True
    places, objects, memo = infos.places, infos.objects, infos.specific
    all_places, all_objects = list(facts.instances(PLACE)), list(facts.instances(OBJECT))
    prow = [(p, _place_row(places.get(p) or place_info(facts, p, memo))) for p in all_places]
    orow = [(o, _object_row(objects.get(o) or object_info(facts, o, memo))) for o in all_objects]
    # what a first database makes beside the records (0.47 s of its 0.7 s at x100 were the edges)
    edges = [(s, infos.edges.get(s) or facts.iri_objects(s, RDF_TYPE)) for s in (*all_places, *all_objects)]
    links = [(p, infos.links.get(p) or links_of(facts, p)) for p in all_places]
    target = store.path / FILE
    tmp = target.with_suffix(".tmp")
    with open(tmp, "wb") as f:
        head = marshal.dumps({"format": _FORMAT, "token": token})
        f.write(len(head).to_bytes(8, "little"))
        f.write(head)
        f.write(marshal.dumps({"places": prow, "objects": orow, "edges": edges, "links": links}))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, target)
    return True


def preload(store: TripleStore, token: str | None, infos: InfoCache) -> int:
    """Put the records written for the facts file of `token` into `infos` (beside any it holds);
    nothing when the file is missing, for another token or format, or the store changed since.
    The number of records read."""
    if store.path is None or token is None or store.facts_token() != token:
        return 0
    try:
        with open(store.path / FILE, "rb") as f:
            head = _head(f)
            if head is None or head.get("token") != token:
                return 0
            data = marshal.loads(f.read())
    except (OSError, EOFError, ValueError, TypeError):
        return 0
    if type(data) is not dict:
        return 0
    try:
        places, objects = _rows(data["places"], _PLACE_FIELDS), _rows(data["objects"], _OBJECT_FIELDS)
        if places is None or objects is None:
            return 0
        for row in objects[1]:
            if row["sensing"] is not None:
                row["sensing"] = _SENSORS[row["sensing"]]
            if row["state"] is not None:
                row["state"] = _DOORS[row["state"]]
    except (TypeError, KeyError, IndexError):  # not a file this code wrote (a value its enums do not know)
        return 0
    for (iris, rows), cls, kept in ((places, PlaceInfo, infos.places), (objects, ObjectInfo, infos.objects)):
        made = records_from_dicts(cls, rows, len(rows)) if fills_dict(cls) else [cls(**d) for d in rows]
        if not kept:  # the usual: nothing made yet
            kept.update(zip(iris, made, strict=True))  # type: ignore[arg-type]
            continue
        for s, rec in zip(iris, made, strict=True):
            kept.setdefault(s, rec)
    kept_maps: tuple[tuple[str, dict[str, Any]], ...] = (("edges", infos.edges), ("links", infos.links))
    for name, kept_ in kept_maps:
        pairs: Any = data.get(name)
        if not _pairs(pairs):
            continue  # not a file this code wrote: made when needed
        if not kept_:
            kept_.update(pairs)  # in C
            continue
        for k, e in pairs:
            kept_.setdefault(k, e)
    return len(places[0]) + len(objects[0])
