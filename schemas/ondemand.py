"""On-demand databases sent as changes: `diff(old, new)` on the knowledge side, `patch(old, delta)`
on the asker's. Pure. `patch(old, diff(old, new)) == new` whenever `old` and `new` are databases
of one robot built by the knowledge service (places and objects sorted by name, connections sorted).
"""

from __future__ import annotations

import dataclasses

from .errors import ErrorCode, TosmError
from .messages import OnDemandDatabase, OnDemandDelta

__all__ = ["diff", "patch"]


def diff(old: OnDemandDatabase, new: OnDemandDatabase) -> OnDemandDelta:
    """The change from `old` to `new` (records that are the same object or equal are not sent)."""
    if old.robot != new.robot:
        raise TosmError(f"cannot diff the databases of {old.robot!r} and {new.robot!r}", ErrorCode.BAD_REQUEST)
    before_p = {p.name: p for p in old.places}
    before_o = {o.name: o for o in old.objects}
    now_p = {p.name for p in new.places}
    now_o = {o.name for o in new.objects}
    places = tuple(p for p in new.places if (q := before_p.get(p.name)) is not p and q != p)
    objects = tuple(o for o in new.objects if (q := before_o.get(o.name)) is not o and q != o)
    c_old, c_new = set(old.connections), set(new.connections)
    return OnDemandDelta(
        robot=new.robot, base_revision=old.revision, revision=new.revision,
        head=dataclasses.replace(new, places=(), objects=(), connections=()),
        places=places, removed_places=tuple(sorted(before_p.keys() - now_p)),
        objects=objects, removed_objects=tuple(sorted(before_o.keys() - now_o)),
        connections_added=tuple(sorted(c_new - c_old)), connections_removed=tuple(sorted(c_old - c_new)))


def patch(old: OnDemandDatabase, delta: OnDemandDelta) -> OnDemandDatabase:
    """`old` changed by `delta`; a delta from another robot or another base revision is refused."""
    if delta.robot != old.robot or delta.base_revision != old.revision:
        raise TosmError(f"a delta of {delta.robot!r} from revision {delta.base_revision} does not apply to the "
                        f"database of {old.robot!r} at revision {old.revision}", ErrorCode.BAD_REQUEST)
    places = {p.name: p for p in old.places}
    for name in delta.removed_places:
        places.pop(name, None)
    places.update((p.name, p) for p in delta.places)
    objects = {o.name: o for o in old.objects}
    for name in delta.removed_objects:
        objects.pop(name, None)
    objects.update((o.name, o) for o in delta.objects)
    conns = (set(old.connections) - set(delta.connections_removed)) | set(delta.connections_added)
    return dataclasses.replace(delta.head, places=tuple(places[k] for k in sorted(places)),
                               objects=tuple(objects[k] for k in sorted(objects)), connections=tuple(sorted(conns)))
