"""One stored literal per value, on every write path: acks count exactly what changed."""

from __future__ import annotations

import json

import pytest

from schemas import ErrorCode, TosmError
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site

P = "PREFIX tosm: <https://w3id.org/tosmnav/tosm#>\nPREFIX xsd: <http://www.w3.org/2001/XMLSchema#>\n"


@pytest.fixture
def core() -> KnowledgeCore:
    return KnowledgeCore(resolve_site("minimal").turtle, site_name="minimal")


def _values(core: KnowledgeCore, subject: str, prop: str) -> list[str]:
    """The values in memory (canonical lexical forms), checked against the store's (its own forms)."""
    from services.knowledge import vocab as v

    mem = sorted(o.lexical for o in core.facts.objects(v.iri(subject), v.iri(prop)))  # type: ignore[union-attr]
    body = core.query(P + f"SELECT ?v WHERE {{ tosm:{subject} tosm:{prop} ?v }}").body
    stored = [float(b["v"]["value"]) for b in json.loads(body)["results"]["bindings"]]
    assert sorted(stored) == sorted(float(x) for x in mem)
    return mem


def test_the_same_value_in_another_lexical_form_is_the_same_fact(core: KnowledgeCore) -> None:
    ack, _ = core.sparql_update(P + 'INSERT DATA { tosm:corridor11 tosm:positionX "5"^^xsd:double }')
    assert (ack.applied, ack.inferred_added, ack.inferred_removed) == (0, 0, 0) and ack.revision == 0
    assert _values(core, "corridor11", "positionX") == ["5.0"]


def test_changing_one_value_acks_one_removal_and_one_addition(core: KnowledgeCore) -> None:
    ack, _ = core.sparql_update(P + 'DELETE DATA { tosm:corridor11 tosm:positionX "5.0"^^xsd:double } ;'
                                    'INSERT DATA { tosm:corridor11 tosm:positionX "11"^^xsd:double }')
    # one value out, one in; and its super-property tosm:explicitModel follows it (one inferred each way)
    assert (ack.applied, ack.inferred_added, ack.inferred_removed) == (2, 1, 1)
    assert _values(core, "corridor11", "positionX") == ["11.0"]
    again, _ = core.sparql_update(P + 'INSERT DATA { tosm:corridor11 tosm:positionX "11.00"^^xsd:double }')
    assert again.applied == 0 and _values(core, "corridor11", "positionX") == ["11.0"]


def test_a_literal_outside_the_range_is_refused_with_the_form_to_write(core: KnowledgeCore) -> None:
    before = core.revision
    with pytest.raises(TosmError) as exc:
        core.sparql_update(P + "INSERT DATA { tosm:robot1 tosm:velocity 0.7 }")
    assert exc.value.code is ErrorCode.BAD_REQUEST
    assert 'write "0.7"^^xsd:double' in exc.value.message and core.revision == before


def test_a_site_is_stored_in_canonical_forms() -> None:
    text = resolve_site("minimal").turtle.replace('tosm:positionY "7.0"^^xsd:double', 'tosm:positionY "7"^^xsd:double')
    assert text != resolve_site("minimal").turtle
    core = KnowledgeCore(text, site_name="minimal")
    assert _values(core, "room11", "positionY") == ["7.0"]
    assert next(p for p in core.ondemand("robot1").places if p.name == "room11").y == 7.0
