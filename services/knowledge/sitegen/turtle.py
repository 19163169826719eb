"""Render a `SiteModel` as a Turtle A-box that imports the TOSM T-box (and opens in Protégé).

Text is written directly (no rdflib) so that a 100× site renders in well under a second, and the
output depends only on the model: the same model gives byte-identical text.
"""

from __future__ import annotations

from collections.abc import Iterable

from ..vocab import NS, ONTOLOGY_IRI
from .model import SENSING_OF, SiteModel, _n

__all__ = ["render", "site_iri", "RULES"]

_PREFIXES = f"""@prefix tosm: <{NS}> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdf: <http://www.w3.org/1999/02/22-rdf-syntax-ns#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .
@prefix swrl: <http://www.w3.org/2003/11/swrl#> .
@prefix swrlb: <http://www.w3.org/2003/11/swrlb#> .
"""


def site_iri(name: str) -> str:
    return f"https://w3id.org/tosmnav/site/{name}"


def _d(v: float) -> str:
    return f'"{_n(v)}"^^xsd:double'


def _s(v: str) -> str:
    return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _b(v: bool) -> str:
    return "true" if v else "false"


def _block(subject: str, classes: str, props: Iterable[tuple[str, str]]) -> str:
    lines = [f"tosm:{subject} rdf:type owl:NamedIndividual, tosm:{classes}"]
    lines.extend(f"    tosm:{p} {o}" for p, o in props)
    return " ;\n".join(lines) + " .\n\n"


def _atom_list(atoms: list[str], indent: str) -> str:
    if not atoms:
        return "rdf:nil"
    head, rest = atoms[0], atoms[1:]
    inner = _atom_list(rest, indent + "  ")
    return (f"[ rdf:type swrl:AtomList ;\n{indent}  rdf:first {head} ;\n{indent}  rdf:rest {inner} ]")


def _class_atom(cls: str, var: str) -> str:
    return f"[ rdf:type swrl:ClassAtom ; swrl:classPredicate tosm:{cls} ; swrl:argument1 <urn:swrl:var#{var}> ]"


def _prop_atom(prop: str, a: str, b: str) -> str:
    return (f"[ rdf:type swrl:IndividualPropertyAtom ; swrl:propertyPredicate tosm:{prop} ; "
            f"swrl:argument1 {a} ; swrl:argument2 {b} ]")


def _imp(label: str, comment: str, body: list[str], head: list[str]) -> str:
    return (f"[ rdf:type swrl:Imp ;\n  rdfs:label {_s(label)} ;\n  rdfs:comment {_s(comment)} ;\n"
            f"  swrl:body {_atom_list(body, '  ')} ;\n  swrl:head {_atom_list(head, '  ')} ] .\n")


def _paper_rules() -> str:
    r = "<urn:swrl:var#r>"
    rule6 = _imp("Rule 6",
                 "Robot(?r) ^ canNotRotateInPlace(?r, elevator2) -> canNotGoThrough(?r, doorway115): a robot "
                 "that cannot turn inside the freight elevator cannot use its inner door on floor 1.",
                 [_class_atom("Robot", "r"), _prop_atom("canNotRotateInPlace", r, "tosm:elevator2")],
                 [_prop_atom("canNotGoThrough", r, "tosm:doorway115")])
    rule7 = _imp("Rule 7",
                 "TricycleRobot(?r) -> canNotRotateInPlace(?r, elevator2): a tricycle robot cannot rotate in "
                 "place inside elevator2.",
                 [_class_atom("TricycleRobot", "r")],
                 [_prop_atom("canNotRotateInPlace", r, "tosm:elevator2")])
    return "<urn:swrl:var#r> rdf:type swrl:Variable .\n\n" + rule6 + "\n" + rule7


RULES = {"paper_rules_6_7": _paper_rules}


def render(site: SiteModel) -> str:
    out: list[str] = [_PREFIXES, "\n"]
    out.append(f"<{site_iri(site.name)}> rdf:type owl:Ontology ;\n"
               f"    owl:imports <{ONTOLOGY_IRI}> ;\n"
               f"    rdfs:label {_s(site.label)} ;\n"
               f"    rdfs:comment {_s(site.comment)} .\n\n")
    leaves = site.leaf_names()
    links: dict[str, list[str]] = {}
    for a, b in site.connections:
        links.setdefault(a, []).append(b)
    next_id = 1
    out.append("# ---------------------------------------------------------------- places\n\n")
    for pl in site.places:
        props: list[tuple[str, str]] = []
        if pl.parents:
            props.append(("isInsideOf", ", ".join(f"tosm:{p}" for p in pl.parents)))
        if pl.name in links:
            props.append(("isConnectedTo", ", ".join(f"tosm:{p}" for p in links[pl.name])))
        cx, cy = pl.rect.centre
        props += [("hasID", str(next_id)), ("hasName", _s(pl.name)),
                  ("isLeafPlace", _b(pl.name in leaves)), ("floorLevel", str(pl.floor)),
                  ("positionX", _d(cx)), ("positionY", _d(cy)), ("positionZ", _d(pl.z)),
                  ("boundary", _s(pl.rect.wkt()))]
        next_id += 1
        if site.place_extent:
            props += [("width", _d(pl.rect.width)), ("length", _d(pl.rect.length))]
        if pl.height is not None:
            props.append(("height", _d(pl.height)))
        if pl.entrance is not None:
            props.append(("entranceSize", _d(pl.entrance)))
        if pl.start is not None:
            props.append(("availableStartTime", _d(pl.start)))
        if pl.end is not None:
            props.append(("availableEndTime", _d(pl.end)))
        if pl.can_open is not None:
            props.append(("canBeOpenedByRobot", _b(pl.can_open)))
        out.append(_block(pl.name, pl.cls, props))
    out.append("\n# --------------------------------------------------------------- objects\n\n")
    for o in site.objects:
        props = [("isInsideOf", f"tosm:{o.inside}")]
        if o.located_at is not None:
            props.append(("isLocatedAt", f"tosm:{o.located_at}"))
        props += [("hasID", str(next_id)), ("hasName", _s(o.name)),
                  ("positionX", _d(o.x)), ("positionY", _d(o.y)), ("positionZ", _d(o.z))]
        next_id += 1
        if o.material is not None:
            props += [("material", _s(o.material)), ("sensingModality", _s(SENSING_OF[o.material]))]
        if o.state is not None:
            props.append(("doorState", _s(o.state)))
        out.append(_block(o.name, o.cls, props))
    out.append("\n# ---------------------------------------------------------------- robots\n\n")
    for r in site.robots:
        props = [("canWorkingAt", ", ".join(f"tosm:{p}" for p in r.working_at)),
                 ("isLocatedAt", f"tosm:{r.located_at}"),
                 ("hasID", str(next_id)), ("hasName", _s(r.name)),
                 ("footPrintSize", _d(r.footprint)), ("velocity", _d(r.velocity)),
                 ("hasManipulator", _b(r.manipulator)), ("assignedTaskAt", _d(r.assigned_at))]
        next_id += 1
        out.append(_block(r.name, r.cls, props))
    for key in site.rules:
        out.append("\n# ------------------------------------------------- site-specific SWRL rules\n\n")
        out.append(RULES[key]())
    return "".join(out)
