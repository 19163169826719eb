"""The engine's closure equals a naive SPARQL fixpoint written from the ontology, beyond the paper's
map too (where Pellet runs out of memory)."""

from __future__ import annotations

import pytest

from bench import owlref
from services.knowledge.core import tbox_turtle
from services.knowledge.fixpoint import FixpointError, compare, fixpoint_closure
from services.knowledge.reasoner import Reasoner
from services.knowledge.reasoner.rdfio import parse_turtle
from services.knowledge.sites import resolve_site


def _both(site_turtle: str) -> tuple[frozenset, frozenset]:
    theirs, rounds = fixpoint_closure(tbox_turtle(), site_turtle)
    assert rounds >= 2  # at least one round inserted something, one found nothing new
    r = Reasoner(parse_turtle(tbox_turtle()) + parse_turtle(site_turtle))
    return owlref.engine_facts(r, r.schema), owlref.individual_facts(theirs, r.schema)


def test_the_paper_map_closure_equals_the_fixpoint() -> None:
    ours, theirs = _both(resolve_site("paper").turtle)
    assert compare(ours, theirs) == (set(), set())
    assert len(ours) > 7000


def test_a_closure_missing_a_rule_differs(monkeypatch: pytest.MonkeyPatch) -> None:
    """The fixpoint without Rule 1: the leaf places a robot works at are only on our side."""
    from services.knowledge import fixpoint

    monkeypatch.setitem(fixpoint.SWRL_RULES, "Rule 1", "INSERT { ?r a tosm:Nothing } WHERE { ?r a tosm:Nothing }")
    ours, theirs = _both(resolve_site("paper").turtle)
    only_ours, only_theirs = compare(ours, theirs)
    assert sum(1 for t in only_ours if t[1].endswith("#canWorkingAt")) > 50
    assert not only_theirs


def test_unknown_swrl_rules_are_refused() -> None:
    extra = resolve_site("paper").turtle.replace('rdfs:label "Rule 7"', 'rdfs:label "Rule 99"')
    assert extra != resolve_site("paper").turtle
    with pytest.raises(FixpointError, match="Rule 99"):
        fixpoint_closure(tbox_turtle(), extra)


@pytest.mark.slow
def test_the_10x_closure_equals_the_fixpoint() -> None:
    ours, theirs = _both(resolve_site("x10").turtle)
    assert compare(ours, theirs) == (set(), set())
