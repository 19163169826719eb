"""On-demand databases sent as changes: `diff(old, new)` on the knowledge side, `patch(old, delta)`
on the asker's. Pure. `patch(old, diff(old, new)) == new` whenever `old` and `new` are databases
of one robot built by the knowledge service (places and objects sorted by name, connections sorted).
"""

from __future__ import annotations

import bisect
import dataclasses
import itertools
import operator
import threading
from typing import Any, Protocol, TypeVar

from .errors import ErrorCode, TosmError
from .messages import OnDemandDatabase, OnDemandDelta

__all__ = ["diff", "patch", "KEPT", "changed_records", "records_named"]

#: the head's fields a delta may leave out when they equal the base's (`OnDemandDelta.kept`)
KEPT = ("robot_classes", "can_working_at_asserted", "can_working_at", "can_not_go_through", "can_not_go_through_why",
        "can_not_rotate_in_place")


class _Named(Protocol):
    @property
    def name(self) -> str: ...


R = TypeVar("R", bound=_Named)


def diff(old: OnDemandDatabase, new: OnDemandDatabase) -> OnDemandDelta:
    """The change from `old` to `new` (records that are the same object or equal are not sent)."""
    if old.robot != new.robot:
        raise TosmError(f"cannot diff the databases of {old.robot!r} and {new.robot!r}", ErrorCode.BAD_REQUEST)
    places, removed_p = _records(old.places, new.places)
    objects, removed_o = _records(old.objects, new.objects)
    if old.connections is new.connections or old.connections == new.connections:
        added_c: tuple[tuple[str, str], ...] = ()
        removed_c: tuple[tuple[str, str], ...] = ()
    else:
        c_old, c_new = set(old.connections), set(new.connections)
        added_c, removed_c = tuple(sorted(c_new - c_old)), tuple(sorted(c_old - c_new))
    kept = tuple(f for f in KEPT if (a := getattr(old, f)) is (b := getattr(new, f)) or a == b)
    empty: dict[str, Any] = dict.fromkeys(kept, ())
    return OnDemandDelta(
        robot=new.robot, base_revision=old.revision, revision=new.revision,
        head=dataclasses.replace(new, places=(), objects=(), connections=(), **empty),
        places=places, removed_places=removed_p, objects=objects, removed_objects=removed_o,
        connections_added=added_c, connections_removed=removed_c, kept=kept)


def _records(old: tuple[R, ...], new: tuple[R, ...]) -> tuple[tuple[R, ...], tuple[str, ...]]:
    """(records of `new` that are new or differ, names of `old` gone from `new`)."""
    if old is new:  # the asker holds the current database: nothing to compare
        return (), ()
    if len(old) == len(new):
        # the service keeps the records an update did not touch, so only the positions holding
        # another object need a look (found at C speed: a campus map has tens of thousands)
        moved = list(itertools.compress(itertools.count(), map(operator.is_not, old, new)))
        if all(old[i].name == new[i].name for i in moved):  # the same names in the same order (usual)
            return tuple(new[i] for i in moved if old[i] != new[i]), ()
    if (few := _apart(old, new)) is not None:
        return few
    # records added or removed: the records of one that are not those of the other are found by
    # identity at C speed, then compared by name (a name is one record of a database)
    old_ids, new_ids = set(map(id, old)), set(map(id, new))
    left = {r.name: r for r in itertools.compress(old, map(operator.not_, map(new_ids.__contains__, map(id, old))))}
    came = [r for r in itertools.compress(new, map(operator.not_, map(old_ids.__contains__, map(id, new))))]
    changed = tuple(r for r in came if (q := left.get(r.name)) is None or q != r)
    return changed, tuple(sorted(left.keys() - {r.name for r in came}))


def changed_records(old: tuple[R, ...], new: tuple[R, ...]) -> tuple[tuple[R, ...], tuple[R, ...]]:
    """(records of `new` that are new or differ, records of `old` gone from `new` or replaced by
    another): what changed between two record sequences of a robot's database, either side."""
    changed, removed = _records(old, new)
    return changed, records_named(old, {*removed, *(r.name for r in changed)})


def records_named(records: tuple[R, ...], names: set[str]) -> tuple[R, ...]:
    """The records of these names, in order: found by bisection when the records are sorted by
    name (a database's always are), else by a look at each."""
    if not names or not records:
        return ()
    if not _BY_NAME.holds(records, remember=False):  # a planner's old database, let go after this
        return tuple(r for r in records if r.name in names)
    out = []
    for n in sorted(names):
        i = bisect.bisect_left(records, n, key=_NAME)
        if i < len(records) and records[i].name == n:
            out.append(records[i])
    return tuple(out)


def _apart(old: tuple[R, ...], new: tuple[R, ...], limit: int = 32) -> tuple[tuple[R, ...], tuple[str, ...]] | None:
    """`_records` when `new` is `old` with a few records put in or taken out (an object added to
    a campus robot's 16k, another removed) and others changed in place: a merge by name that skips
    the runs of records kept (the same objects) at C speed and looks at each place where the two
    differ once. None after `limit` such places (then every record is compared by name). In a
    database's order (by name) the result is the comparison by name's; in another order it is
    still a change that makes `new` of `old` (a record met out of order is sent, or its name
    taken out and the record sent again)."""
    changed: list[R] = []
    removed: list[str] = []
    i = j = 0
    for _ in range(limit):
        # the next place where the two differ, from old[i] and new[j] on (C speed)
        k = next(itertools.compress(itertools.count(), map(operator.is_not, itertools.islice(old, i, None),
                                                           itertools.islice(new, j, None))),
                 min(len(old) - i, len(new) - j))
        i, j = i + k, j + k
        if i == len(old) or j == len(new):
            if len(old) - i + len(new) - j > limit:
                return None
            changed += new[j:]
            removed += (r.name for r in old[i:])
            break
        a, b = old[i], new[j]
        if a.name == b.name:  # edited in place
            if a != b:
                changed.append(b)
            i, j = i + 1, j + 1
        elif a.name < b.name:  # a taken out
            removed.append(a.name)
            i += 1
        else:  # b put in before a
            changed.append(b)
            j += 1
    else:
        return None
    came = {r.name for r in changed}
    return tuple(changed), tuple(sorted(n for n in removed if n not in came))


def patch(old: OnDemandDatabase, delta: OnDemandDelta) -> OnDemandDatabase:
    """`old` changed by `delta`; a delta from another robot or another base revision is refused."""
    if delta.robot != old.robot or delta.base_revision != old.revision:
        raise TosmError(f"a delta of {delta.robot!r} from revision {delta.base_revision} does not apply to the "
                        f"database of {old.robot!r} at revision {old.revision}", ErrorCode.BAD_REQUEST)
    if not set(delta.kept) <= set(KEPT):
        raise TosmError(f"a delta of {delta.robot!r} keeps {sorted(set(delta.kept) - set(KEPT))}, which are not "
                        f"fields a delta may leave out ({', '.join(KEPT)})", ErrorCode.BAD_REQUEST)
    if delta.connections_added or delta.connections_removed:
        conns = (set(old.connections) - set(delta.connections_removed)) | set(delta.connections_added)
        connections = tuple(sorted(conns))
    else:
        connections = old.connections
    return dataclasses.replace(delta.head, places=_apply(old.places, delta.places, delta.removed_places),
                               objects=_apply(old.objects, delta.objects, delta.removed_objects),
                               connections=connections, **{f: getattr(old, f) for f in delta.kept})


_NAME = operator.attrgetter("name")


class _SortedByName:
    """Record sequences known to be sorted by name, each checked once and then known by identity:
    a planner patching a campus robot's 27k records after each update (its databases the ones the
    last patch made) checks none of them again. The last `size` are held (a sequence held here is
    not freed, so its id names it alone); a patch's output takes its input's place, so what is
    held is mostly what the askers hold anyway (a planner's robots' current places and objects)."""

    def __init__(self, size: int = 256) -> None:
        self._held: dict[int, tuple[Any, ...]] = {}
        self._size = size
        self._lock = threading.Lock()

    def holds(self, records: tuple[Any, ...], *, remember: bool = True) -> bool:
        """Whether `records` are sorted by name, each name once; remembered when they are, unless
        not `remember` (a sequence its asker is about to let go: held here, it would stay alive)."""
        with self._lock:
            if self._held.get(id(records)) is records:
                return True
        names = map(_NAME, records)
        if not all(map(operator.lt, names, map(_NAME, itertools.islice(records, 1, None)))):
            return False
        if remember:
            self.add(records)
        return True

    def add(self, records: tuple[Any, ...], replacing: tuple[Any, ...] | None = None) -> None:
        """`records`, sorted by name (made so: `_apply`), remembered as such; `replacing`: the
        sequence they were made from, forgotten (a patch's input, which its asker lets go)."""
        with self._lock:
            if replacing is not None and self._held.get(id(replacing)) is replacing:
                del self._held[id(replacing)]
            self._held.pop(id(records), None)
            self._held[id(records)] = records
            while len(self._held) > self._size:
                del self._held[next(iter(self._held))]


_BY_NAME = _SortedByName()


def _apply(old: tuple[R, ...], changed: tuple[R, ...], removed: tuple[str, ...]) -> tuple[R, ...]:
    """`old` with `changed` records put in by name and `removed` names taken out, sorted by name."""
    if not changed and not removed:
        return old
    if _BY_NAME.holds(old):
        # sorted by name (as the service sends them): each record goes in or out in its place, so
        # an object added to a campus robot's 16k does not sort them all again
        out = list(old)
        for n in removed:
            i = bisect.bisect_left(out, n, key=_NAME)
            if i < len(out) and out[i].name == n:
                del out[i]
        for r in changed:
            i = bisect.bisect_left(out, r.name, key=_NAME)
            if i < len(out) and out[i].name == r.name:
                out[i] = r
            else:
                out.insert(i, r)
        made = tuple(out)
        _BY_NAME.add(made, replacing=old)  # sorted as `old` was: the next patch need not look
        return made
    upd = {r.name: r for r in changed}
    gone = set(removed)
    merged = {r.name: r for r in old if r.name not in gone}
    merged.update(upd)
    return tuple(merged[k] for k in sorted(merged))
