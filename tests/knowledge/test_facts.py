"""The fact index keeps a key's one value as the term itself and a set from the second on: every
read must answer as a plain set-per-key index would, through adds and removals in any order."""

from __future__ import annotations

import random

from services.knowledge.facts import FactIndex
from services.knowledge.terms import Lit, Triple
from services.knowledge.vocab import RDF_TYPE, XSD

SUBJECTS = [f"urn:s{i}" for i in range(4)]
PREDICATES = [RDF_TYPE, "urn:p", "urn:q"]
OBJECTS: list[str | Lit] = ["urn:a", "urn:b", "urn:s1",
                           Lit("1.0", XSD + "double"), Lit("2.0", XSD + "double"), Lit("1", XSD + "integer")]


def _check(ix: FactIndex, facts: set[Triple], asserted: set[Triple]) -> None:
    for s in SUBJECTS:
        assert ix.exists(s) == any(t[0] == s for t in facts)
        assert sorted(ix.iri_objects(s, RDF_TYPE)) == sorted(
            t[2] for t in facts if t[0] == s and t[1] != RDF_TYPE and isinstance(t[2], str))
        assert [sorted(e) for e in ix.iri_objects_of([s], RDF_TYPE)] == [sorted(ix.iri_objects(s, RDF_TYPE))]
        assert ix.rows([s]) == [ix.row(s)]
        preds = ix.predicates(s)
        assert {p: set(os) for p, os in preds.items()} == {
            p: {t[2] for t in facts if t[:2] == (s, p)} for p in PREDICATES if any(t[:2] == (s, p) for t in facts)}
        for p in PREDICATES:
            want = {t[2] for t in facts if t[:2] == (s, p)}
            assert set(ix.objects(s, p)) == want
            assert ix.iris(s, p) == {o for o in want if isinstance(o, str)}
            assert ix.asserted_objects(s, p) == {o for o in want if (s, p, o) in asserted}
            lits = sorted(float(o.lexical) for o in want if isinstance(o, Lit))
            assert ix.value(s, p) == (lits[0] if lits else None)
        for o in (o for o in OBJECTS if isinstance(o, str)):
            assert ix.has_type(s, o) == ((s, RDF_TYPE, o) in facts)
    assert [sorted(e) for e in ix.iri_objects_of(SUBJECTS, "urn:p")] == [
        sorted(ix.iri_objects(s, "urn:p")) for s in SUBJECTS]
    for p in PREDICATES:
        for obj in OBJECTS:
            assert set(ix.subjects(p, obj)) == {t[0] for t in facts if t[1:] == (p, obj)}


def test_reads_agree_with_a_set_per_key_index_through_random_changes() -> None:
    rng = random.Random(7)
    universe = [(s, p, o) for s in SUBJECTS for p in PREDICATES for o in OBJECTS]
    start = rng.sample(universe, 20)
    ix = FactIndex(start[:10], start[10:])
    facts, asserted = set(start), set(start[:10])
    _check(ix, facts, asserted)
    for _ in range(300):
        t = rng.choice(universe)
        if t in facts and rng.random() < 0.5:
            ix.change(remove=[t], add_asserted=[], add_inferred=[])
            facts.discard(t)
            asserted.discard(t)
        else:
            is_asserted = rng.random() < 0.5
            ix.add(t, asserted=is_asserted)
            facts.add(t)
            if is_asserted:
                asserted.add(t)
        _check(ix, facts, asserted)
