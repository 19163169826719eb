"""Our closure equals Pellet's (OWL DL + SWRL, through owlready2) on the sites.

Pellet is slow (seconds to minutes, a JVM), so each site is reasoned once per session. Skipped, with
the reason, only where Java/owlready2 are absent.
"""

from __future__ import annotations

import os
import sys
import tempfile
from functools import cache
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from reasoner_fixture import site_turtle, tbox_triples  # noqa: E402

from bench import owlref  # noqa: E402
from services.knowledge.reasoner import Reasoner  # noqa: E402
from services.knowledge.reasoner.rdfio import parse_turtle  # noqa: E402
from services.knowledge.vocab import iri, local  # noqa: E402

pytestmark = [pytest.mark.pellet, pytest.mark.slow]

_problem = owlref.java_problem()
if _problem:
    pytestmark.append(pytest.mark.skip(reason=f"Pellet reference unavailable: {_problem}"))


@cache
def _triples(site: str) -> tuple:
    if site == "fixture":
        return tuple(tbox_triples() + parse_turtle(site_turtle()))
    from services.knowledge.sites import resolve_site

    return tuple(tbox_triples() + parse_turtle(resolve_site(site).turtle))


@cache
def _pellet(site: str) -> frozenset:
    return owlref.pellet_entailments(_triples(site))


def _show(facts: frozenset) -> list:
    return sorted(tuple(local(x) if isinstance(x, str) else x.lexical for x in t) for t in facts)[:20]


@pytest.mark.parametrize("site", ["fixture", "paper", "skku"])
def test_closure_equals_pellet(site: str) -> None:
    triples = _triples(site)
    r = Reasoner(triples)
    ours = owlref.engine_facts(r, r.schema)
    theirs = _pellet(site)
    assert ours - theirs == set(), f"we entail what Pellet does not: {_show(ours - theirs)}"
    assert theirs - ours == set(), f"Pellet entails what we miss: {_show(theirs - ours)}"
    # The comparison is not vacuous: rule conclusions are in both.
    kinds = {t[1] for t in theirs}
    assert {iri("canWorkingAt"), iri("canNotGoThrough"), iri("isInsideOf")} <= kinds


def test_conflict_is_an_inconsistency_for_pellet_too(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where owlready2 would leave Pellet's input
    extra = "tosm:nrlab04 tosm:canGoThrough tosm:doorway115 .\n"
    triples = tbox_triples() + parse_turtle(site_turtle() + extra)
    from services.knowledge.reasoner import InconsistentOntologyError

    with pytest.raises(InconsistentOntologyError):
        Reasoner(triples)
    with pytest.raises(owlref.PelletError) as e:
        owlref.pellet_entailments(triples)
    assert "inconsistent" in e.value.message
    assert list(tmp_path.iterdir()) == [], "Pellet's input file was left behind"


def test_decimal_literals_for_double_properties_are_refused_as_pellet_calls_them_inconsistent() -> None:
    """Turtle's bare 0.5 is an xsd:decimal; tosm:velocity's range is xsd:double, and OWL 2's value
    spaces of the two are disjoint. Pellet calls such a site inconsistent; we refuse it at load with
    the line and the literal to write, and once it is written so, both close it to the same facts."""
    from services.knowledge.sites import resolve_site
    from services.knowledge.validate import validate_site

    good = resolve_site("minimal").turtle
    bad = good.replace('tosm:velocity "0.5"^^xsd:double', "tosm:velocity 0.5")
    assert bad != good
    with pytest.raises(owlref.PelletError) as exc:
        owlref.pellet_entailments(tbox_triples() + parse_turtle(bad))
    assert exc.value.code.value == "inconsistent"
    errors = [f for f in validate_site(bad) if f.severity == "error"]
    assert errors and all(f.subject == "robot1" for f in errors)
    assert any('write "0.5"^^xsd:double' in f.message for f in errors)
    triples = tuple(tbox_triples() + parse_turtle(good))
    r = Reasoner(triples)
    assert owlref.engine_facts(r, r.schema) == owlref.pellet_entailments(triples)
