"""A second closure, for checking the engine's: the T-box axioms and the SWRL rules as SPARQL
Update rules run in an Oxigraph store until nothing new is inserted.

Written from the ontology (services/knowledge/ontology/tosm.ttl), not from the engine: the axiom
rules read the T-box inside the store (any subclass, domain, range, inverse ... triple there
applies), and each SWRL rule is the ontology's rule text in SPARQL. Naive evaluation: every rule
runs on the whole graph each round, so it is slow, and exact. Pellet runs out of memory beyond
the paper's map; this does not, which makes it the check at 10x and 100x
(tests/knowledge/test_fixpoint.py, bench_reasoning).
"""

from __future__ import annotations

from collections.abc import Iterable

from . import vocab as v
from .store import TripleStore
from .terms import Triple

__all__ = ["AXIOM_RULES", "SWRL_RULES", "fixpoint_closure", "FixpointError"]

G = "urn:tosmnav:graph:fixpoint"
_PREFIXES = f"""PREFIX rdf: <{v.RDF}>
PREFIX rdfs: <{v.RDFS}>
PREFIX owl: <{v.OWL}>
PREFIX tosm: <{v.NS}>
"""

#: Entailments of the OWL constructs the ontology uses, each read from the T-box in the store.
AXIOM_RULES: dict[str, str] = {
    "subClassOf": "INSERT { ?x a ?d } WHERE { ?x a ?c . ?c rdfs:subClassOf ?d . FILTER(isIRI(?d)) }",
    "equivalentClass": """INSERT { ?x a ?d } WHERE { { ?c owl:equivalentClass ?d } UNION { ?d owl:equivalentClass ?c }
        ?x a ?c . FILTER(isIRI(?c) && isIRI(?d)) }""",
    "subPropertyOf": "INSERT { ?x ?q ?y } WHERE { ?p rdfs:subPropertyOf ?q . ?x ?p ?y }",
    "domain": "INSERT { ?x a ?d } WHERE { ?p rdfs:domain ?d . FILTER(isIRI(?d)) ?x ?p ?y }",
    "range": "INSERT { ?y a ?d } WHERE { ?p rdfs:range ?d . ?d a owl:Class . FILTER(isIRI(?d)) ?x ?p ?y . FILTER(isIRI(?y)) }",
    "inverseOf": """INSERT { ?y ?q ?x } WHERE { { ?p owl:inverseOf ?q } UNION { ?q owl:inverseOf ?p }
        ?x ?p ?y . FILTER(isIRI(?y)) }""",
    "SymmetricProperty": "INSERT { ?y ?p ?x } WHERE { ?p a owl:SymmetricProperty . ?x ?p ?y . FILTER(isIRI(?y)) }",
    "TransitiveProperty": "INSERT { ?x ?p ?z } WHERE { ?p a owl:TransitiveProperty . ?x ?p ?y . ?y ?p ?z }",
    # C == (named classes and hasValue restrictions): a member of C is in each part ...
    "intersectionOf (into the parts)": """INSERT { ?x a ?m } WHERE { ?c owl:equivalentClass ?b .
        ?b owl:intersectionOf/rdf:rest*/rdf:first ?m . FILTER(isIRI(?m)) ?x a ?c }""",
    "hasValue (into the value)": """INSERT { ?x ?p ?val } WHERE { ?c owl:equivalentClass ?b .
        ?b owl:intersectionOf/rdf:rest*/rdf:first ?m . ?m owl:onProperty ?p ; owl:hasValue ?val . ?x a ?c }""",
    # ... and an individual in every part is in C
    "intersectionOf (from the parts)": """INSERT { ?x a ?c } WHERE { ?c owl:equivalentClass ?b .
        ?b owl:intersectionOf ?list . ?list rdf:rest*/rdf:first ?first . FILTER(isIRI(?first)) ?x a ?first .
        FILTER NOT EXISTS { ?list rdf:rest*/rdf:first ?m .
            FILTER NOT EXISTS { { ?x a ?m } UNION { ?m owl:onProperty ?p ; owl:hasValue ?val . ?x ?p ?val } } } }""",
}

#: The ontology's SWRL rules, by label, as SPARQL (the rule text is in the ontology's rdfs:comment).
SWRL_RULES: dict[str, str] = {
    "Rule 1": """INSERT { ?r tosm:canWorkingAt ?lp } WHERE { ?r a tosm:Robot ; tosm:canWorkingAt ?p . ?p a tosm:Place .
        ?lp a tosm:Place ; tosm:isLeafPlace true ; tosm:isInsideOf ?p }""",
    "Rule 2": """INSERT { ?r tosm:canNotGoThrough ?dw } WHERE { ?r a tosm:Robot ; tosm:assignedTaskAt ?amt .
        ?dw a tosm:Doorway ; tosm:availableStartTime ?st . FILTER(?amt < ?st) }""",
    "Rule 3": """INSERT { ?r tosm:canNotGoThrough ?dw } WHERE { ?r a tosm:Robot ; tosm:assignedTaskAt ?amt .
        ?dw a tosm:Doorway ; tosm:availableEndTime ?et . FILTER(?amt > ?et) }""",
    "Rule 4": """INSERT { ?r tosm:canNotGoThrough ?dw } WHERE { ?r a tosm:Robot ; tosm:footPrintSize ?fs .
        ?dw a tosm:Doorway ; tosm:entranceSize ?es . FILTER(?fs > ?es) }""",
    "Rule 5": """INSERT { ?r tosm:canNotGoThrough ?ev } WHERE { ?r a tosm:Robot . ?ev a tosm:Elevator ;
        tosm:canBeOpenedByRobot false }""",
    # the paper site's own rules (services/knowledge/data/paper_site.ttl)
    "Rule 6": """INSERT { ?r tosm:canNotGoThrough tosm:doorway115 } WHERE { ?r a tosm:Robot ;
        tosm:canNotRotateInPlace tosm:elevator2 }""",
    "Rule 7": "INSERT { ?r tosm:canNotRotateInPlace tosm:elevator2 } WHERE { ?r a tosm:TricycleRobot }",
}


class FixpointError(Exception):
    """The data has SWRL rules this check has no SPARQL for, or no fixpoint came."""


def _rule_labels(store: TripleStore) -> set[str]:
    q = f"""PREFIX swrl: <{v.SWRL}> PREFIX rdfs: <{v.RDFS}>
        SELECT ?l WHERE {{ GRAPH <{G}> {{ ?imp a swrl:Imp ; rdfs:label ?l }} }}"""
    body = store.query(q, accept="text/csv").body.decode()
    return {line.strip() for line in body.splitlines()[1:] if line.strip()}


def fixpoint_closure(tbox_turtle: str, site_turtle: str, *, max_rounds: int = 200) -> tuple[set[Triple], int]:
    """Every triple of T-box + site + what the rules entail, and the number of rounds it took."""
    store = TripleStore()
    store.load_turtle(tbox_turtle, G)
    store.load_turtle(site_turtle, G)
    labels = _rule_labels(store)
    if not labels <= set(SWRL_RULES):
        raise FixpointError(f"the data has SWRL rules {sorted(labels - set(SWRL_RULES))}, which this check has no "
                            "SPARQL for: add them to SWRL_RULES")
    swrl = [text for label, text in SWRL_RULES.items() if label in labels]
    rules = [f"{_PREFIXES}WITH <{G}> {text}" for text in (*AXIOM_RULES.values(), *swrl)]
    size = store.all_graphs_count()
    for rounds in range(1, max_rounds + 1):
        for rule in rules:
            store.sparql_update(rule)
        now = store.all_graphs_count()
        if now == size:
            return set(store.triples(G)), rounds
        size = now
    raise FixpointError(f"no fixpoint after {max_rounds} rounds")


def compare(ours: Iterable[Triple], theirs: Iterable[Triple]) -> tuple[set[Triple], set[Triple]]:
    """(only ours, only theirs)."""
    a, b = set(ours), set(theirs)
    return a - b, b - a
