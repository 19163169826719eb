"""The hand-kept class table says what the ontology says."""

from __future__ import annotations

from pathlib import Path

import rdflib
from rdflib.namespace import OWL, RDF, RDFS

from services.domain.taxonomy import PARENT, ancestors, is_a, lineage

TTL = Path(__file__).parents[2] / "services" / "knowledge" / "ontology" / "tosm.ttl"
NS = "https://w3id.org/tosmnav/tosm#"


def _named_subclass_axioms() -> dict[str, set[str]]:
    g = rdflib.Graph().parse(TTL)
    out: dict[str, set[str]] = {}
    for s, o in g.subject_objects(RDFS.subClassOf):
        if isinstance(s, rdflib.URIRef) and isinstance(o, rdflib.URIRef) and str(s).startswith(NS) \
                and str(o).startswith(NS):
            out.setdefault(str(s)[len(NS):], set()).add(str(o)[len(NS):])
    return out


def test_the_table_is_the_ontologys_subclass_axioms() -> None:
    axioms = _named_subclass_axioms()
    assert all(len(parents) == 1 for parents in axioms.values()), "the table holds one parent per class"
    from_ttl = {child: next(iter(parents)) for child, parents in axioms.items()}
    table = {c: p for c, p in PARENT.items() if c != "LeafPlace"}
    assert table == from_ttl


def test_leaf_place_is_a_place_by_its_definition() -> None:
    g = rdflib.Graph().parse(TTL)
    eq = g.value(rdflib.URIRef(NS + "LeafPlace"), OWL.equivalentClass)
    head = g.value(eq, OWL.intersectionOf)
    assert head is not None
    assert rdflib.URIRef(NS + "Place") in set(rdflib.collection.Collection(g, head))
    assert PARENT["LeafPlace"] == "Place"
    assert (g.value(rdflib.URIRef(NS + "LeafPlace"), RDF.type)) == OWL.Class


def test_ancestry() -> None:
    assert lineage("PassengerElevator") == ("PassengerElevator", "Elevator", "Place", "EnvironmentalElement")
    assert is_a(("AutomaticDoor",), "Door") and is_a(("AutomaticDoor",), "Object")
    assert not is_a(("AutomaticDoor",), "Place")
    assert is_a(("Chair",), "Furniture")
    assert ancestors(["Spaceship"]) == frozenset({"Spaceship"})  # unknown: only itself
    assert is_a(("Whatever", "Elevator"), "Place")  # lists that carry ancestors already work
