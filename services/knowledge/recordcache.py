"""The on-demand records of every place and object, written beside the facts file at a clean stop,
with each one's IRI objects and each place's links (the rest of what a first database makes).

A robot's database is made of per-individual records (PlaceInfo, ObjectInfo) that every robot
working there shares; making them is most of a first database's cost (28k records, about a second
at the 100x site). They are derived from the facts alone, so the file is written for one facts
file (its token, `factcache.py`) and read only while the store still holds that token and the
map has not changed since the start: a commit removes the token, and the core reads the file
before its first database only at the revision it started at. The format names the records'
fields, so a contract change makes old files unused, never misread.
"""

from __future__ import annotations

import dataclasses
import marshal
import os
from typing import Any, BinaryIO

from schemas import DoorState, ObjectInfo, PlaceInfo, SensorKind

from .facts import FactIndex
from .ondemand import InfoCache, links_of
from .ondemand_records import make_record, object_info, place_info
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
    new_place, new_object = make_record(PlaceInfo), make_record(ObjectInfo)
    for p, row in data["places"]:
        if p not in infos.places:
            infos.places[p] = new_place(**dict(zip(_PLACE_FIELDS, row, strict=True)))
    for o, row in data["objects"]:
        if o not in infos.objects:
            fields = dict(zip(_OBJECT_FIELDS, row, strict=True))
            fields["sensing"] = _SENSORS[fields["sensing"]] if fields["sensing"] is not None else None
            fields["state"] = _DOORS[fields["state"]] if fields["state"] is not None else None
            infos.objects[o] = new_object(**fields)
    for k, e in data["edges"]:
        infos.edges.setdefault(k, e)
    for k, links in data["links"]:
        infos.links.setdefault(k, links)
    return len(data["places"]) + len(data["objects"])
