"""An in-memory index over asserted and inferred facts, for validation and on-demand building.

Pure: no store, no bus. Kept in step with the reasoner by the knowledge core after every change.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping
from collections.abc import Set as AbstractSet
from types import MappingProxyType
from typing import Any

from .terms import Lit, Triple, py_value
from .vocab import RDF_TYPE

__all__ = ["FactIndex", "value_of"]

_NONE: frozenset[Any] = frozenset()
_MISSING = object()
_NO_ROW: Mapping[str, Any] = MappingProxyType({})


def _put(table: dict[Any, dict[Any, Any]], a: Any, b: Any, c: Any) -> None:
    d = table.get(a)
    if d is None:
        table[a] = {b: c}
        return
    x = d.get(b, _MISSING)
    if x is _MISSING:
        d[b] = c
    elif x.__class__ is set:
        x.add(c)
    elif x != c:
        d[b] = {x, c}


def _drop(table: dict[Any, dict[Any, Any]], a: Any, b: Any, c: Any) -> None:
    d = table.get(a)
    if d is None:
        return
    x = d.get(b, _MISSING)
    if x.__class__ is set:
        x.discard(c)
        if len(x) == 1:
            d[b] = next(iter(x))
    elif x is not _MISSING and x == c:
        del d[b]
        if not d:
            del table[a]


def value_of(x: Any) -> object | None:
    """The Python value of a data property in its stored form (`FactIndex.row`): one literal's
    value, the smallest of several (the first, if they do not compare), None for no literal."""
    if x.__class__ is not set:  # the common case: one value (or none)
        return py_value(x) if isinstance(x, Lit) else None
    vals = [py_value(o) for o in x if isinstance(o, Lit)]
    if not vals:
        return None
    try:
        return sorted(vals)[0]  # type: ignore[type-var]
    except TypeError:
        return vals[0]


def _union(stored: Iterable[Any]) -> set[Any]:
    """The terms of the index's stored forms (one term, a set of two or more, or None: none)."""
    out: set[Any] = set()
    add, update = out.add, out.update
    for x in stored:
        if x is None:
            continue
        if x.__class__ is set:
            update(x)
        else:
            add(x)
    return out


class FactIndex:
    """By subject and predicate (`_spo`) and by predicate and object (`_pos`). A key with one value
    holds the term itself, a set only from the second value on: most (subject, predicate) and
    (predicate, literal) keys have one, and a set per fact was 200 bytes of the 100x site's
    0.74 M facts."""

    def __init__(self, asserted: Iterable[Triple] = (), inferred: Iterable[Triple] = ()) -> None:
        self._spo: dict[str, dict[str, Any]] = {}
        self._pos: dict[str, dict[str | Lit, Any]] = {}
        self._asserted: set[Triple] = set()
        spo, pos, missing = self._spo, self._pos, _MISSING
        for triples, is_asserted in ((asserted, True), (inferred, False)):
            if is_asserted:
                triples = list(triples)
                self._asserted.update(triples)
            for s, p, o in triples:  # `_put` twice, written out: 0.74 M facts at the 100x site
                d = spo.get(s)
                if d is None:
                    spo[s] = {p: o}
                else:
                    x = d.get(p, missing)
                    if x is missing:
                        d[p] = o
                    elif x.__class__ is set:
                        x.add(o)
                    elif x != o:
                        d[p] = {x, o}
                e = pos.get(p)
                if e is None:
                    pos[p] = {o: s}
                else:
                    x = e.get(o, missing)
                    if x is missing:
                        e[o] = s
                    elif x.__class__ is set:
                        x.add(s)
                    elif x != s:
                        e[o] = {x, s}

    def add(self, t: Triple, *, asserted: bool) -> None:
        s, p, o = t
        _put(self._spo, s, p, o)
        _put(self._pos, p, o, s)
        if asserted:
            self._asserted.add(t)

    def discard(self, t: Triple) -> None:
        s, p, o = t
        self._asserted.discard(t)
        _drop(self._spo, s, p, o)
        _drop(self._pos, p, o, s)

    def change(self, *, remove: Iterable[Triple], add_asserted: Iterable[Triple],
               add_inferred: Iterable[Triple]) -> None:
        """Remove first, then add: a fact both removed and re-added (asserted now, inferred before)
        ends up present."""
        for t in remove:
            self.discard(t)
        for t in add_asserted:
            self.add(t, asserted=True)
        for t in add_inferred:
            self.add(t, asserted=False)

    # ------------------------------------------------------------------ reading
    def objects(self, s: str, p: str) -> AbstractSet[str | Lit]:
        """The set of objects (read only; valid until the next change), or an empty one."""
        d = self._spo.get(s)
        if d is None:
            return _NONE
        x = d.get(p, _NONE)
        return x if x.__class__ is set or x is _NONE else frozenset((x,))

    def _one(self, s: str, p: str) -> Any:
        """The stored form: _MISSING, one term, or a set of two or more."""
        d = self._spo.get(s)
        return _MISSING if d is None else d.get(p, _MISSING)

    def iris(self, s: str, p: str) -> set[str]:
        x = self._one(s, p)
        if x.__class__ is set:
            return {o for o in x if o.__class__ is str}
        return {x} if x.__class__ is str else set()

    def subjects(self, p: str, o: str | Lit) -> AbstractSet[str]:
        """The set of subjects (read only; valid until the next change), or an empty one."""
        d = self._pos.get(p)
        if d is None:
            return _NONE
        x = d.get(o, _NONE)
        return x if x.__class__ is set or x is _NONE else frozenset((x,))

    def value(self, s: str, p: str) -> object | None:
        """The Python value of a functional data property (the smallest, if several)."""
        return value_of(self._one(s, p))

    def where_true(self, subjects: Iterable[str], p: str) -> set[str]:
        """The subjects whose `value(s, p)` is True (a robot's working places that are leaves),
        each distinct literal read once."""
        spo, out = self._spo, set()
        memo: dict[Any, object] = {}
        for s in subjects:
            d = spo.get(s)
            x = None if d is None else d.get(p)
            if x is None:
                continue
            if x.__class__ is set:
                val = value_of(x)
            else:
                val = memo.get(x, _MISSING)
                if val is _MISSING:
                    val = memo[x] = value_of(x)
            if val is True:
                out.add(s)
        return out

    def subjects_with(self, p: str) -> set[str]:
        """Every subject with a fact under `p`."""
        out: set[str] = set()
        for x in self._pos.get(p, {}).values():
            if x.__class__ is set:
                out |= x
            else:
                out.add(x)
        return out

    def subjects_of_any(self, p: str, objects: Iterable[str | Lit]) -> set[str]:
        """The union of `subjects(p, o)` over `objects` (what is inside any place of an area)."""
        d = self._pos.get(p)
        return set() if d is None else _union(map(d.get, objects))

    def objects_of_any(self, subjects: Iterable[str], p: str) -> set[str | Lit]:
        """The union of `objects(s, p)` over `subjects` (the far sides of a robot's doorways)."""
        get = self._spo.get
        return _union(d.get(p) if (d := get(s)) is not None else None for s in subjects)

    def subjects_pointing_to(self, objects: AbstractSet[str], skip: str) -> set[str]:
        """Every subject with a fact under a predicate but `skip` whose object is one of `objects`
        (the reverse of `iri_objects`): one look-up per predicate and object."""
        out: set[str] = set()
        for p, d in self._pos.items():
            if p == skip:
                continue
            for o in objects:
                x = d.get(o)
                if x is None:
                    continue
                if x.__class__ is set:
                    out |= x
                else:
                    out.add(x)
        return out

    def row(self, s: str) -> Mapping[str, Any]:
        """The subject's facts as the index holds them: predicate -> one term, or a set of two or
        more (read only; valid until the next change). `value_of` reads a data property from it:
        a builder reading many properties of many subjects looks each subject up once."""
        return self._spo.get(s, _NO_ROW)

    def rows(self, subjects: Iterable[str]) -> list[Mapping[str, Any]]:
        """`row` of each subject, in C: a builder of many records reads them a column at a time."""
        return list(map(self._spo.get, subjects, itertools.repeat(_NO_ROW)))

    def types(self, s: str) -> set[str]:
        return self.iris(s, RDF_TYPE)

    def has_type(self, s: str, cls: str) -> bool:
        x = self._one(s, RDF_TYPE)
        return cls in x if x.__class__ is set else x == cls

    def instances(self, cls: str) -> AbstractSet[str]:
        return self.subjects(RDF_TYPE, cls)

    def exists(self, s: str) -> bool:
        return bool(self._spo.get(s))

    def is_asserted(self, t: Triple) -> bool:
        return t in self._asserted

    def asserted_objects(self, s: str, p: str) -> set[str | Lit]:
        return {o for o in self.objects(s, p) if (s, p, o) in self._asserted}

    def iri_objects(self, s: str, skip: str) -> tuple[str, ...]:
        """The IRI objects of the subject's facts under every predicate but `skip`, once per
        predicate they are under (what `predicates` gives, without a set per predicate)."""
        out: list[str] = []
        for p, x in self._spo.get(s, {}).items():
            if p == skip:
                continue
            if x.__class__ is set:
                out.extend(o for o in x if o.__class__ is str)
            elif x.__class__ is str:
                out.append(x)
        return tuple(out)

    def iri_objects_of(self, subjects: Iterable[str], skip: str) -> list[tuple[str, ...]]:
        """`iri_objects(s, skip)` of each subject (a database from nothing reads 27k of them)."""
        out: list[tuple[str, ...]] = []
        add = out.append
        for d in self.rows(subjects):
            found: list[str] = []
            for p, x in d.items():
                c = x.__class__
                if c is str:
                    if p != skip:
                        found.append(x)
                elif c is set and p != skip:
                    found += [o for o in x if o.__class__ is str]
            add(tuple(found))
        return out

    def predicates(self, s: str) -> dict[str, AbstractSet[str | Lit]]:
        """Each predicate of the subject with its objects (a new dict: change the index freely)."""
        return {p: x if x.__class__ is set else frozenset((x,)) for p, x in self._spo.get(s, {}).items()}
