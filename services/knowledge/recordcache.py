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

import itertools
import marshal
import operator
import os
from collections.abc import Callable, Mapping
from typing import Any, BinaryIO, TypeVar

from schemas import DoorState, ObjectInfo, OnDemandDatabase, PlaceInfo, SensorKind
from schemas.codec import RowCache, row_packer
from schemas.tables import fills_dict, records_from_dicts

from .facts import FactIndex
from .ondemand import InfoCache, links_of_all
from .ondemand_records import OBJECT_FIELDS as _OBJECT_FIELDS
from .ondemand_records import PLACE_FIELDS as _PLACE_FIELDS
from .ondemand_records import object_infos, place_infos
from .store import TripleStore
from .vocab import OBJECT, PLACE, RDF_TYPE

__all__ = ["FILE", "write", "preload", "token_of"]

FILE = "records.marshal"  # inside the store's directory, beside factcache.FILE
T = TypeVar("T")
# 2: with each member's IRI objects and each place's links; 3: and each record's packed row
_FORMAT = (3, _PLACE_FIELDS, _OBJECT_FIELDS)
_PACK_PLACE = row_packer(OnDemandDatabase, "places")  # what encode packs for a record (a RowCache keeps)
_PACK_OBJECT = row_packer(OnDemandDatabase, "objects")
_CHECKED = 16  # packed rows packed again at a read: a file of another packer's rows is not used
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
    precs = _each(all_places, places, lambda new: place_infos(facts, new, memo))
    orecs = _each(all_objects, objects, lambda new: object_infos(facts, new, memo))
    prow = list(zip(all_places, map(_place_row, precs), strict=True))
    orow = list(zip(all_objects, map(_object_row, orecs), strict=True))
    # what a first database makes beside the records (0.47 s of its 0.7 s at x100 were the edges)
    subjects = [*all_places, *all_objects]
    edges = list(zip(subjects, _each(subjects, infos.edges, lambda new: facts.iri_objects_of(new, RDF_TYPE)),
                     strict=True))
    links = list(zip(all_places, _each(all_places, infos.links, lambda new: links_of_all(facts, new)), strict=True))
    target = store.path / FILE
    tmp = target.with_suffix(".tmp")
    with open(tmp, "wb") as f:
        head = marshal.dumps({"format": _FORMAT, "token": token})
        f.write(len(head).to_bytes(8, "little"))
        f.write(head)
        f.write(marshal.dumps({"places": prow, "objects": orow, "edges": edges, "links": links,
                               "place_rows": list(map(_PACK_PLACE, precs)),
                               "object_rows": list(map(_PACK_OBJECT, orecs))}))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, target)
    return True


def _each(subjects: list[str], kept: Mapping[str, T], make: Callable[[list[str]], list[T]]) -> list[T]:
    """`kept[s]` of each subject; those `kept` lacks are made by `make` in one batch (and not added
    to `kept`: the file is written, the service's caches stay as they were)."""
    unknown = [s for s in subjects if s not in kept]
    made = dict(zip(unknown, make(unknown), strict=True))
    return [kept[s] if s in kept else made[s] for s in subjects]


def preload(store: TripleStore, token: str | None, infos: InfoCache, rows: RowCache | None = None) -> int:
    """Put the records written for the facts file of `token` into `infos` (beside any it holds),
    and their packed rows into `rows` (a first database's encoding then packs none); nothing when
    the file is missing, for another token or format, or the store changed since. The number of
    records read."""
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
    tables = ((places, PlaceInfo, infos.places, "place_rows", _PACK_PLACE),
              (objects, ObjectInfo, infos.objects, "object_rows", _PACK_OBJECT))
    for (iris, dicts), cls, kept, packed_key, pack_row in tables:
        made = records_from_dicts(cls, dicts, len(dicts)) if fills_dict(cls) else [cls(**d) for d in dicts]
        if not kept:  # the usual: nothing made yet
            kept.update(zip(iris, made, strict=True))  # type: ignore[arg-type]
        else:
            for s, rec in zip(iris, made, strict=True):
                kept.setdefault(s, rec)
            made = [kept[s] for s in iris]  # those kept before are the ones sent
        packed = _packed_rows(data.get(packed_key), made, pack_row) if rows is not None else None
        if rows is not None and packed is not None:
            rows.prefill(made, packed)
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


def _packed_rows(packed: Any, records: list[Any], pack_row: Callable[[Any], bytes]) -> list[bytes] | None:
    """`packed` when it is one row of bytes per record, as `pack_row` packs them: some, spread over
    the file, are packed again and compared (a file of another packer, or of records made
    differently, is not used: its rows are then packed when first sent), else None."""
    n = len(records)
    if type(packed) is not list or len(packed) != n or set(map(type, packed)) - {bytes}:
        return None
    names = map(str.encode, map(operator.attrgetter("name"), records))
    if not all(map(bytes.__contains__, packed, names)):  # each row is its own record's (in C)
        return None
    step = max(1, n // _CHECKED)
    return packed if all(pack_row(records[i]) == packed[i] for i in range(0, n, step)) else None
