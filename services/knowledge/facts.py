"""An in-memory index over asserted and inferred facts, for validation and on-demand building.

Pure: no store, no bus. Kept in step with the reasoner by the knowledge core after every change.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from collections.abc import Set as AbstractSet
from typing import Any

from .terms import Lit, Triple, py_value
from .vocab import RDF_TYPE

__all__ = ["FactIndex"]

_NONE: frozenset[Any] = frozenset()


class FactIndex:
    def __init__(self, asserted: Iterable[Triple] = (), inferred: Iterable[Triple] = ()) -> None:
        self._spo: dict[str, dict[str, set[str | Lit]]] = defaultdict(lambda: defaultdict(set))
        self._pos: dict[str, dict[str | Lit, set[str]]] = defaultdict(lambda: defaultdict(set))
        self._asserted: set[Triple] = set()
        for t in asserted:
            self.add(t, asserted=True)
        for t in inferred:
            self.add(t, asserted=False)

    def add(self, t: Triple, *, asserted: bool) -> None:
        s, p, o = t
        self._spo[s][p].add(o)
        self._pos[p][o].add(s)
        if asserted:
            self._asserted.add(t)

    def discard(self, t: Triple) -> None:
        s, p, o = t
        self._asserted.discard(t)
        objs = self._spo.get(s, {}).get(p)
        if objs is not None:
            objs.discard(o)
        subs = self._pos.get(p, {}).get(o)
        if subs is not None:
            subs.discard(s)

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
        """The live set of objects (read only), or an empty one."""
        d = self._spo.get(s)
        if d is None:
            return _NONE
        return d.get(p, _NONE)

    def iris(self, s: str, p: str) -> set[str]:
        return {o for o in self.objects(s, p) if isinstance(o, str)}

    def subjects(self, p: str, o: str | Lit) -> AbstractSet[str]:
        """The live set of subjects (read only), or an empty one."""
        d = self._pos.get(p)
        if d is None:
            return _NONE
        return d.get(o, _NONE)

    def value(self, s: str, p: str) -> object | None:
        """The Python value of a functional data property (the smallest, if several)."""
        objs = self.objects(s, p)
        if len(objs) == 1:  # the common case: one value
            (o,) = objs
            return py_value(o) if isinstance(o, Lit) else None
        vals = [py_value(o) for o in objs if isinstance(o, Lit)]
        if not vals:
            return None
        try:
            return sorted(vals)[0]  # type: ignore[type-var]
        except TypeError:
            return vals[0]

    def types(self, s: str) -> set[str]:
        return self.iris(s, RDF_TYPE)

    def has_type(self, s: str, cls: str) -> bool:
        return cls in self.objects(s, RDF_TYPE)

    def instances(self, cls: str) -> AbstractSet[str]:
        return self.subjects(RDF_TYPE, cls)

    def exists(self, s: str) -> bool:
        return s in self._spo and any(self._spo[s].values())

    def is_asserted(self, t: Triple) -> bool:
        return t in self._asserted

    def asserted_objects(self, s: str, p: str) -> set[str | Lit]:
        return {o for o in self.objects(s, p) if (s, p, o) in self._asserted}

    def predicates(self, s: str) -> dict[str, set[str | Lit]]:
        return self._spo.get(s, {})
