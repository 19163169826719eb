"""The T-box as data: which triples are schema, and the axioms the engine reasons with.

Reads classes, the class and property hierarchies, property characteristics, domains, ranges,
disjointness and the `Place and isLeafPlace value true` style definitions (intersections of named
classes and hasValue restrictions). Everything else that would change the individuals' entailments
is refused with UnsupportedAxiomError rather than silently ignored.
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from collections.abc import Iterable

from ..terms import Lit, Triple
from ..vocab import OWL, RDF, RDF_TYPE, RDFS, SWRL
from .errors import UnsupportedAxiomError

__all__ = ["Schema", "read_schema", "is_schema_triple", "rdf_list", "SCHEMA_PREDICATES", "META_TYPES"]

RDF_FIRST, RDF_REST, RDF_NIL = RDF + "first", RDF + "rest", RDF + "nil"

SCHEMA_PREDICATES = frozenset(
    [RDFS + n for n in ("subClassOf", "subPropertyOf", "domain", "range")]
    + [OWL + n for n in (
        "equivalentClass", "equivalentProperty", "inverseOf", "propertyDisjointWith", "disjointWith",
        "unionOf", "intersectionOf", "complementOf", "oneOf", "onProperty", "hasValue", "someValuesFrom",
        "allValuesFrom", "members", "propertyChainAxiom", "imports", "versionIRI", "disjointUnionOf",
        "hasKey", "hasSelf", "cardinality", "minCardinality", "maxCardinality", "qualifiedCardinality",
        "minQualifiedCardinality", "maxQualifiedCardinality", "onClass", "onDataRange", "withRestrictions",
        "onDatatype", "datatypeComplementOf", "distinctMembers")]
    + [RDF_FIRST, RDF_REST]
)
_PROPERTY_TYPES = {OWL + n for n in (
    "ObjectProperty", "DatatypeProperty", "AnnotationProperty", "TransitiveProperty", "SymmetricProperty",
    "FunctionalProperty", "InverseFunctionalProperty", "AsymmetricProperty", "ReflexiveProperty",
    "IrreflexiveProperty")} | {RDF + "Property"}
META_TYPES = frozenset(_PROPERTY_TYPES | {OWL + n for n in (
    "Class", "Ontology", "Restriction", "AllDisjointClasses", "AllDisjointProperties", "AllDifferent")}
    | {RDFS + "Class", RDFS + "Datatype"})
# Characteristics whose entailments for individuals this engine does not compute.
_UNSUPPORTED_TYPES = {OWL + n for n in (
    "FunctionalProperty", "InverseFunctionalProperty", "AsymmetricProperty", "ReflexiveProperty",
    "IrreflexiveProperty")}
_UNSUPPORTED_PREDICATES = {OWL + n for n in (
    "propertyChainAxiom", "disjointUnionOf", "hasKey", "sameAs", "complementOf", "oneOf")}


@dataclasses.dataclass(frozen=True)
class Schema:
    classes: frozenset[str]
    object_properties: frozenset[str]
    data_properties: frozenset[str]
    sub_class: dict[str, frozenset[str]]  # class -> direct named superclasses (equivalences both ways)
    has_value: dict[str, tuple[tuple[str, str | Lit], ...]]  # class -> (property, value) it implies
    definitions: tuple[tuple[str, tuple[str, ...], tuple[tuple[str, str | Lit], ...]], ...]
    # (C, named classes, hasValue pairs): C is equivalent to their intersection
    sub_property: dict[str, frozenset[str]]  # property -> direct superproperties
    inverse: dict[str, frozenset[str]]
    transitive: frozenset[str]
    symmetric: frozenset[str]
    domain: dict[str, tuple[tuple[str, ...], ...]]  # property -> domains; a domain is a union of classes
    range: dict[str, tuple[tuple[str, ...], ...]]  # object properties only
    disjoint_properties: frozenset[tuple[str, str]]
    disjoint_classes: frozenset[tuple[str, str]]
    schema_nodes: frozenset[str]  # subjects whose triples are schema (classes, properties, lists, rules)

    def superclasses(self, c: str) -> frozenset[str]:
        """All named superclasses of `c` including itself."""
        seen = {c}
        stack = [c]
        while stack:
            for s in self.sub_class.get(stack.pop(), ()):
                if s not in seen:
                    seen.add(s)
                    stack.append(s)
        return frozenset(seen)


def rdf_list(spo: dict[str, dict[str, list[str | Lit]]], head: str | Lit) -> list[str | Lit]:
    out: list[str | Lit] = []
    seen: set[str] = set()
    node = head
    while node != RDF_NIL:
        if isinstance(node, Lit) or node in seen:
            raise UnsupportedAxiomError(f"malformed RDF list at {node!r}")
        seen.add(node)
        first = spo.get(node, {}).get(RDF_FIRST, [])
        rest = spo.get(node, {}).get(RDF_REST, [])
        if len(first) != 1 or len(rest) != 1:
            raise UnsupportedAxiomError(f"malformed RDF list node {node!r}")
        out.append(first[0])
        node = rest[0]
    return out


def is_schema_triple(t: Triple, schema_nodes: frozenset[str] | set[str]) -> bool:
    s, p, o = t
    if p in SCHEMA_PREDICATES or p.startswith(SWRL) or s in schema_nodes:
        return True
    return p == RDF_TYPE and isinstance(o, str) and (o in META_TYPES or o.startswith(SWRL))


def read_schema(triples: Iterable[Triple]) -> tuple[Schema, list[Triple], list[Triple]]:
    """Split `triples` into (schema, schema triples, A-box triples), in one pass over them."""
    triples = list(triples)
    spo: dict[str, dict[str, list[str | Lit]]] = defaultdict(lambda: defaultdict(list))
    nodes: set[str] = set()
    marked: list[bool] = []  # schema by its own predicate or class (else only by its subject)
    for s, p, o in triples:
        mine = p in SCHEMA_PREDICATES or p.startswith(SWRL) or (
            p == RDF_TYPE and isinstance(o, str) and (o in META_TYPES or o.startswith(SWRL)))
        marked.append(mine)
        if mine:
            nodes.add(s)
            spo[s][p].append(o)  # only what schema lookups (lists, restrictions, rule atoms) can reach
        elif s[:2] == "_:":
            spo[s][p].append(o)
    _blank_closure(nodes, spo)
    tbox: list[Triple] = []
    abox: list[Triple] = []
    for t, mine in zip(triples, marked, strict=True):
        if mine or t[0] in nodes:
            tbox.append(t)
        else:
            if t[1] in _UNSUPPORTED_PREDICATES:
                raise UnsupportedAxiomError(f"{t[1]} on {t[0]} is not supported by the rule engine")
            abox.append(t)
    return _axioms(tbox, spo, frozenset(nodes)), tbox, abox


def _blank_closure(nodes: set[str], spo: dict[str, dict[str, list[str | Lit]]]) -> None:
    """Blank nodes hanging off schema nodes (restrictions, lists, rule atoms) are schema too."""
    stack = list(nodes)
    while stack:
        for objs in spo.get(stack.pop(), {}).values():
            for o in objs:
                if isinstance(o, str) and o.startswith("_:") and o not in nodes:
                    nodes.add(o)
                    stack.append(o)


def _axioms(tbox: list[Triple], spo: dict[str, dict[str, list[str | Lit]]], nodes: frozenset[str]) -> Schema:
    classes: set[str] = set()
    obj_props: set[str] = set()
    data_props: set[str] = set()
    sub_class: dict[str, set[str]] = defaultdict(set)
    has_value: dict[str, list[tuple[str, str | Lit]]] = defaultdict(list)
    definitions = []
    sub_prop: dict[str, set[str]] = defaultdict(set)
    inverse: dict[str, set[str]] = defaultdict(set)
    transitive, symmetric = set(), set()
    domain: dict[str, list[tuple[str, ...]]] = defaultdict(list)
    rng: dict[str, list[tuple[str, ...]]] = defaultdict(list)
    dis_p: set[tuple[str, str]] = set()
    dis_c: set[tuple[str, str]] = set()

    def named(x: str | Lit) -> bool:
        return isinstance(x, str) and not x.startswith("_:")

    def restriction(node: str) -> tuple[str, str | Lit]:
        d = spo.get(node, {})
        if d.get(OWL + "onProperty") and d.get(OWL + "hasValue") and len(d) <= 3:
            prop = d[OWL + "onProperty"][0]
            assert isinstance(prop, str)
            return prop, d[OWL + "hasValue"][0]
        raise UnsupportedAxiomError(
            f"class expression {node} ({', '.join(sorted(d))}) is not supported: only named classes, "
            "hasValue restrictions and intersections of them")

    def class_union(x: str | Lit) -> tuple[str, ...]:
        if named(x):
            assert isinstance(x, str)
            return (x,)
        assert isinstance(x, str)
        members = spo.get(x, {}).get(OWL + "unionOf")
        if members and all(named(m) for m in rdf_list(spo, members[0])):
            return tuple(str(m) for m in rdf_list(spo, members[0]))
        raise UnsupportedAxiomError(f"domain/range {x} must be a named class or a union of named classes")

    for s, p, o in tbox:
        if p == RDF_TYPE:
            if o in (OWL + "Class", RDFS + "Class") and named(s):
                classes.add(s)
            elif o == OWL + "ObjectProperty":
                obj_props.add(s)
            elif o == OWL + "DatatypeProperty":
                data_props.add(s)
            elif o == OWL + "TransitiveProperty":
                transitive.add(s)
                obj_props.add(s)
            elif o == OWL + "SymmetricProperty":
                symmetric.add(s)
                obj_props.add(s)
            elif o in _UNSUPPORTED_TYPES:
                raise UnsupportedAxiomError(f"{s} is a {o}; the rule engine does not reason with that")
        elif p == RDFS + "subClassOf" and named(s):
            if named(o):
                sub_class[s].add(str(o))
            else:
                has_value[s].append(restriction(str(o)))
        elif p == OWL + "equivalentClass" and named(s):
            if named(o):
                sub_class[s].add(str(o))
                sub_class[str(o)].add(s)
            else:
                parts = spo.get(str(o), {}).get(OWL + "intersectionOf")
                members = rdf_list(spo, parts[0]) if parts else [o]
                names = tuple(str(m) for m in members if named(m))
                values = tuple(restriction(str(m)) for m in members if not named(m))
                sub_class[s].update(names)
                has_value[s].extend(values)
                definitions.append((s, names, values))
        elif p == RDFS + "subPropertyOf":
            sub_prop[s].add(str(o))
        elif p == OWL + "equivalentProperty":
            sub_prop[s].add(str(o))
            sub_prop[str(o)].add(s)
        elif p == OWL + "inverseOf":
            inverse[s].add(str(o))
            inverse[str(o)].add(s)
        elif p == RDFS + "domain":
            domain[s].append(class_union(o))
        elif p == RDFS + "range" and not (isinstance(o, str) and o.startswith("http://www.w3.org/2001/XMLSchema#")):
            if o != RDFS + "Literal":
                rng[s].append(class_union(o))
        elif p == OWL + "propertyDisjointWith":
            dis_p.add((s, str(o)))
        elif p == OWL + "disjointWith":
            dis_c.add((s, str(o)))
        elif p == OWL + "members" and spo.get(s, {}).get(RDF_TYPE, [None])[0] == OWL + "AllDisjointClasses":
            ms = [str(m) for m in rdf_list(spo, o)]
            dis_c.update((a, b) for i, a in enumerate(ms) for b in ms[i + 1:])
        elif p in _UNSUPPORTED_PREDICATES:
            raise UnsupportedAxiomError(f"{p} on {s} is not supported by the rule engine")
    rng = defaultdict(list, {p: v for p, v in rng.items() if p not in data_props})
    return Schema(
        classes=frozenset(classes), object_properties=frozenset(obj_props), data_properties=frozenset(data_props),
        sub_class={k: frozenset(v) for k, v in sub_class.items()},
        has_value={k: tuple(v) for k, v in has_value.items()}, definitions=tuple(definitions),
        sub_property={k: frozenset(v) for k, v in sub_prop.items()},
        inverse={k: frozenset(v) for k, v in inverse.items()},
        transitive=frozenset(transitive), symmetric=frozenset(symmetric),
        domain={k: tuple(v) for k, v in domain.items()}, range={k: tuple(v) for k, v in rng.items()},
        disjoint_properties=frozenset(dis_p), disjoint_classes=frozenset(dis_c), schema_nodes=nodes)
