"""The counts of the paper's Table 4 (the whole database) and Table 5 (per robot), as plain functions
on triples. The paper does not define them; these are our definitions (data/README.md explains why):

Table 4, over the asserted A-box and the facts after inference:
- objects / places / robots: individuals typed Object / Place / Robot (after inference, so subclasses
  count);
- object- / data-property assertions: asserted triples whose predicate is a TOSM property and whose
  object is an IRI / a literal.

Table 5, per robot r, with A = the places r is asserted to canWorkingAt:
- canWorkingAt (a): A;
- canWorkingAt (i): every canWorkingAt fact of r after inference (asserted + Rule 1);
- working leaves W: the leaf places (isLeafPlace true) among them;
- canNotGoThrough: canNotGoThrough facts of r whose place is in W;
- area: A and every place inside (isInsideOf, transitive) a place of A;
- places: the area, plus the place on the far side of each doorway in W (where its doors lead);
- objects: the objects inside (isInsideOf) a place of the area.

`facts` is asserted ∪ inferred as the reasoner produced it (class memberships of superclasses,
the transitive isInsideOf and symmetric isConnectedTo closures included); nothing is re-derived here,
so a reasoner that misses a fact gives a different count.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

from .. import vocab as V
from ..terms import Lit, Triple

__all__ = ["Table4", "RobotCounts", "table4", "table5", "Facts"]


@dataclasses.dataclass(frozen=True, slots=True)
class Table4:
    objects: int
    places: int
    robots: int
    object_property_assertions: int
    data_property_assertions: int


@dataclasses.dataclass(frozen=True, slots=True)
class RobotCounts:
    robot: str  # local name
    can_working_at_asserted: tuple[str, ...]  # local names, sorted
    can_working_at: int
    can_not_go_through: int
    objects: int
    places: int


class Facts:
    """Indexes over asserted ∪ inferred triples."""

    def __init__(self, asserted: Iterable[Triple], inferred: Iterable[Triple]) -> None:
        self.asserted = frozenset(asserted)
        self.all = self.asserted | frozenset(inferred)
        self._by_p: dict[str, list[tuple[str, str | Lit]]] = {}
        for s, p, o in self.all:
            self._by_p.setdefault(p, []).append((s, o))

    def pairs(self, prop: str) -> list[tuple[str, str | Lit]]:
        return self._by_p.get(prop, [])

    def of_class(self, cls: str) -> frozenset[str]:
        return frozenset(s for s, o in self.pairs(V.RDF_TYPE) if o == cls)

    def leaves(self) -> frozenset[str]:
        return frozenset(s for s, o in self.pairs(V.IS_LEAF_PLACE) if isinstance(o, Lit) and o.value() is True)

    def objects_of(self, subject: str, prop: str) -> frozenset[str]:
        return frozenset(o for s, o in self.pairs(prop) if s == subject and isinstance(o, str))


def table4(asserted: Iterable[Triple], inferred: Iterable[Triple]) -> Table4:
    f = Facts(asserted, inferred)
    obj = data = 0
    for _s, p, o in f.asserted:
        if p.startswith(V.NS):
            if isinstance(o, Lit):
                data += 1
            else:
                obj += 1
    return Table4(objects=len(f.of_class(V.OBJECT)), places=len(f.of_class(V.PLACE)),
                  robots=len(f.of_class(V.ROBOT)), object_property_assertions=obj,
                  data_property_assertions=data)


def table5(asserted: Iterable[Triple], inferred: Iterable[Triple]) -> dict[str, RobotCounts]:
    """Table 5's counts for every robot of the site, keyed by the robot's local name."""
    f = Facts(asserted, inferred)
    places, objects, doorways = f.of_class(V.PLACE), f.of_class(V.OBJECT), f.of_class(V.DOORWAY)
    leaves = f.leaves()
    inside: dict[str, set[str]] = {}  # container -> things inside it (as the facts say)
    for s, o in f.pairs(V.IS_INSIDE_OF):
        if isinstance(o, str):
            inside.setdefault(o, set()).add(s)
    links: dict[str, set[str]] = {}
    for s, o in f.pairs(V.IS_CONNECTED_TO):
        if isinstance(o, str):
            links.setdefault(s, set()).add(o)
            links.setdefault(o, set()).add(s)
    cwa_asserted: dict[str, set[str]] = {}
    for s, p, o in f.asserted:
        if p == V.CAN_WORKING_AT and isinstance(o, str):
            cwa_asserted.setdefault(s, set()).add(o)
    cwa: dict[str, set[str]] = {}
    for s, o in f.pairs(V.CAN_WORKING_AT):
        if isinstance(o, str):
            cwa.setdefault(s, set()).add(o)
    cngt: dict[str, set[str]] = {}
    for s, o in f.pairs(V.CAN_NOT_GO_THROUGH):
        if isinstance(o, str):
            cngt.setdefault(s, set()).add(o)
    out: dict[str, RobotCounts] = {}
    for r in sorted(f.of_class(V.ROBOT)):
        a = cwa_asserted.get(r, set())
        working = cwa.get(r, set()) & leaves
        area = set(a) | {p for q in a for p in inside.get(q, ()) if p in places}
        seen = set(area)
        for d in working & doorways:
            seen |= links.get(d, set()) & places
        objs = {o for q in area for o in inside.get(q, ()) if o in objects}
        out[V.local(r)] = RobotCounts(
            robot=V.local(r),
            can_working_at_asserted=tuple(sorted(V.local(x) for x in a)),
            can_working_at=len(cwa.get(r, ())),
            can_not_go_through=len(cngt.get(r, set()) & working),
            objects=len(objs),
            places=len(seen),
        )
    return out
