"""Property tests: incremental updates equal recomputation from scratch (the retraction oracle)."""

from __future__ import annotations

import os
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, os.path.dirname(__file__))
from reasoner_fixture import site_triples  # noqa: E402

from services.knowledge.reasoner import InconsistentOntologyError, Reasoner  # noqa: E402
from services.knowledge.reasoner.schema import read_schema  # noqa: E402
from services.knowledge.terms import lit  # noqa: E402
from services.knowledge.vocab import RDF_TYPE, iri  # noqa: E402

_, TBOX, ABOX = read_schema(site_triples())
ABOX = sorted(set(ABOX), key=repr)


def _t(s: str, p: str, o: object) -> tuple:
    return (iri(s), RDF_TYPE if p == "a" else iri(p), iri(o) if isinstance(o, str) else lit(o))


# Facts beyond the site: cycles in the place tree, new links, conflicting go-throughs, class changes.
EXTRA = [
    _t("building1", "isInsideOf", "room101"), _t("floor1", "isInsideOf", "floor2"), _t("floor2", "isInsideOf", "floor1"),
    _t("room101", "isInsideOf", "outdoor1"), _t("corridor11", "isConnectedTo", "road1"),
    _t("room102", "isConnectedTo", "room103"), _t("nrlab04", "canGoThrough", "doorway115"),
    _t("kirobot", "canGoThrough", "doorway101"), _t("kirobot", "canGoThrough", "doorway103"),
    _t("kirobot", "a", "TricycleRobot"), _t("nrlab02", "canWorkingAt", "building1"),
    _t("kirobot", "assignedTaskAt", 7.0), _t("smartcookie", "assignedTaskAt", 12.0),
    _t("doorway101", "availableStartTime", 13.0), _t("elevator1", "canBeOpenedByRobot", False),
    _t("printer1", "isRightOf", "box1"), _t("box1", "isLeftOf", "printer1"), _t("road1", "isLeafPlace", False),
    _t("tree1", "a", "Doorway"), _t("x9", "canNotRotateInPlace", "elevator2"), _t("room201", "a", "LeafPlace"),
]
POOL = ABOX + EXTRA
RELEVANT = [i for i, t in enumerate(POOL) if t[1] != iri("hasName")]

ops = st.lists(
    st.tuples(st.sets(st.sampled_from(RELEVANT), max_size=4), st.sets(st.sampled_from(RELEVANT), max_size=4)),
    min_size=1, max_size=6)


def _fresh(asserted: set) -> Reasoner:
    return Reasoner(TBOX + sorted(asserted, key=repr))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ops)
def test_incremental_equals_recomputation(sequence: list[tuple[set[int], set[int]]]) -> None:
    r = _fresh(set(ABOX))
    current = set(ABOX)
    for add_i, rem_i in sequence:
        add = [POOL[i] for i in sorted(add_i)]
        rem = [POOL[i] for i in sorted(rem_i)]
        before_a, before_i = r.asserted(), r.inferred()
        d = r.apply(add=add, remove=[t for t in rem if t not in r.inferred() or t in current])
        target = (current - set(rem)) | set(add)
        if d.conflicts:
            assert (r.asserted(), r.inferred()) == (before_a, before_i)  # nothing changed
            with pytest.raises(InconsistentOntologyError):
                _fresh(target)  # and the target state really is inconsistent
            continue
        current = target
        ref = _fresh(current)
        assert r.asserted() == ref.asserted() == frozenset(current)
        assert r.inferred() == ref.inferred()
        assert d.added == r.inferred() - before_i and d.removed == before_i - r.inferred()


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sets(st.sampled_from(RELEVANT), min_size=1, max_size=8))
def test_remove_then_restore_is_identity(idx: set[int]) -> None:
    r = _fresh(set(ABOX))
    before = (r.asserted(), r.inferred())
    facts = [POOL[i] for i in sorted(idx) if POOL[i] in r.asserted()]
    d1 = r.apply(remove=facts)
    d2 = r.apply(add=facts)
    assert not d1.conflicts and not d2.conflicts
    assert (r.asserted(), r.inferred()) == before
    assert d2.added == d1.removed and d2.removed == d1.added
