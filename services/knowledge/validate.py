"""Site validation: what a site author wrote wrong, with the line and what to write instead.

Three checks, all on the Turtle text (no store, no bus):
- terms: classes and properties of the TOSM namespace that the ontology does not declare (a
  misspelt `tosm:Coridor` or `tosm:isConectedTo` would silently drop places and connections), and
  TOSM individuals that are referred to but never described, each with "did you mean";
- shapes: the SHACL shapes shipped beside the ontology (ontology/tosm-shapes.ttl: required data,
  value ranges, door states, elevator floors, datatypes), run by pySHACL so that Protégé and other
  SHACL tools can apply the same shapes;
- connectivity: leaf places no connection reaches, and groups of places cut off from the rest.

`tosmnav validate FILE.ttl` prints the findings; a site loaded from a file is validated first and
refused when it has errors (warnings are logged).
"""

from __future__ import annotations

import dataclasses
import difflib
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rdflib import Graph

from schemas import ErrorCode, TosmError

__all__ = ["Finding", "validate_site", "SiteInvalid", "SHAPES_PATH", "format_findings"]

SHAPES_PATH = Path(__file__).parent / "ontology" / "tosm-shapes.ttl"
TOSM = "https://w3id.org/tosmnav/tosm#"
_RDF_TYPE = "http://www.w3.org/1999/02/22-rdf-syntax-ns#type"
_SH = "http://www.w3.org/ns/shacl#"
_DECLARATIONS = ("Class", "ObjectProperty", "DatatypeProperty", "AnnotationProperty")


class SiteInvalid(TosmError, ValueError):
    code = ErrorCode.BAD_REQUEST


@dataclasses.dataclass(frozen=True)
class Finding:
    severity: str  # "error" (the site is refused) | "warning"
    subject: str  # local name (or full IRI outside the TOSM namespace)
    message: str  # what is wrong and what to write instead
    line: int | None = None  # 1-based line of the Turtle text where it can be found

    def __str__(self) -> str:
        where = f"line {self.line}: " if self.line else ""
        return f"{where}{self.severity}: {self.subject}: {self.message}"


def format_findings(findings: Iterable[Finding], source: str = "") -> str:
    """One line per finding; with a source, in the `FILE:LINE: severity: ...` form editors jump to."""
    if not source:
        return "\n".join(str(f) for f in findings)
    return "\n".join(f"{source}:{f.line or 0}: {f.severity}: {f.subject}: {f.message}" for f in findings)


def _local(iri: str) -> str:
    return iri[len(TOSM):] if iri.startswith(TOSM) else iri


class _Lines:
    """Where a subject's block and a predicate within it start, in the Turtle text."""

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()
        self.starts: dict[str, int] = {}
        head = re.compile(r"^\s*(?:tosm:([A-Za-z0-9_.\-]+)|<([^>]+)>)(?=[\s;,]|$)")
        for i, line in enumerate(self.lines):
            m = head.match(line)
            if m:
                name = m.group(1) if m.group(1) is not None else _local(m.group(2))
                self.starts.setdefault(name, i)

    def of(self, subject: str, needle: str | None = None) -> int | None:
        i = self.starts.get(subject)
        if i is None:
            if needle is None:
                return None
            return next((j + 1 for j, line in enumerate(self.lines) if needle in line), None)
        if needle is None:
            return i + 1
        for j in range(i, min(len(self.lines), i + 200)):
            if needle in self.lines[j]:
                return j + 1
            if j > i and self.lines[j].rstrip().endswith(" .") and needle not in self.lines[j]:
                break
        return i + 1


def validate_site(turtle: str, *, tbox: str | None = None, shapes: bool = True) -> list[Finding]:
    """Every finding of the three checks, errors first, each with its line where one is known."""
    import rdflib

    from .core import tbox_turtle

    lines = _Lines(turtle)
    site = rdflib.Graph()
    try:
        site.parse(data=turtle, format="turtle")
    except Exception as exc:  # noqa: BLE001 - rdflib raises several parser types; report, never crash
        m = re.search(r"line (\d+)", str(exc))
        return [Finding("error", "(syntax)", f"not valid Turtle: {str(exc).splitlines()[0][:300]}",
                        int(m.group(1)) if m else None)]
    onto = rdflib.Graph()
    onto.parse(data=tbox if tbox is not None else tbox_turtle(), format="turtle")
    findings = _terms(site, onto, lines) + _connectivity(site, lines)
    if shapes:
        findings += _shapes(site, onto, lines)
    return sorted(findings, key=lambda f: (f.severity != "error", f.line or 0, f.subject, f.message))


def _declared(g: Graph) -> tuple[set[str], set[str]]:
    import rdflib

    classes: set[str] = set()
    props: set[str] = set()
    for kind in _DECLARATIONS:
        for s in g.subjects(rdflib.RDF.type, rdflib.OWL[kind]):
            if isinstance(s, rdflib.URIRef) and str(s).startswith(TOSM):
                (classes if kind == "Class" else props).add(_local(str(s)))
    return classes, props


def _near(name: str, known: Iterable[str]) -> str:
    best = difflib.get_close_matches(name, sorted(known), n=2, cutoff=0.7)
    return f"; did you mean {' or '.join('tosm:' + b for b in best)}?" if best else ""


def _terms(g: Graph, onto: Graph, lines: _Lines) -> list[Finding]:
    import rdflib

    classes, props = _declared(onto)
    described = {_local(str(s)) for s in g.subjects(rdflib.RDF.type, None) if str(s).startswith(TOSM)}
    out: list[Finding] = []
    seen: set[tuple[str, str]] = set()
    for s, p, o in g:
        subj = _local(str(s))
        ps = str(p)
        if ps.startswith(TOSM) and _local(ps) not in props and ("p", _local(ps)) not in seen:
            seen.add(("p", _local(ps)))
            out.append(Finding("error", subj, f"unknown property tosm:{_local(ps)}{_near(_local(ps), props)}",
                               lines.of(subj, f"tosm:{_local(ps)}")))
        if not isinstance(o, rdflib.URIRef) or not str(o).startswith(TOSM):
            continue
        name = _local(str(o))
        if ps == _RDF_TYPE:
            if name not in classes and ("c", name) not in seen:
                seen.add(("c", name))
                out.append(Finding("error", subj, f"unknown class tosm:{name}{_near(name, classes)}",
                                   lines.of(subj, f"tosm:{name}")))
        elif name not in described and name not in classes and name not in props and ("i", name) not in seen:
            seen.add(("i", name))
            out.append(Finding("error", subj, f"tosm:{name} is referred to but never described (no rdf:type)"
                               + _near(name, described), lines.of(subj, f"tosm:{name}")))
    return out


def _connectivity(g: Graph, lines: _Lines) -> list[Finding]:
    import rdflib

    leaf = {str(s) for s in g.subjects(rdflib.URIRef(TOSM + "isLeafPlace"), rdflib.Literal(True))}
    links: dict[str, set[str]] = {n: set() for n in leaf}
    for a, b in g.subject_objects(rdflib.URIRef(TOSM + "isConnectedTo")):
        if str(a) in links and str(b) in links:
            links[str(a)].add(str(b))
            links[str(b)].add(str(a))
    out: list[Finding] = []
    alone = sorted(n for n, v in links.items() if not v)
    for n in alone:
        out.append(Finding("warning", _local(n), "leaf place with no tosm:isConnectedTo: no robot can reach it; "
                           "connect it to a neighbouring place", lines.of(_local(n))))
    comps: list[list[str]] = []
    todo = {n for n, v in links.items() if v}
    while todo:
        stack = [todo.pop()]
        comp = []
        while stack:
            u = stack.pop()
            comp.append(u)
            for w in links[u]:
                if w in todo:
                    todo.discard(w)
                    stack.append(w)
        comps.append(sorted(comp))
    comps.sort(key=len, reverse=True)
    for comp in comps[1:]:
        names = ", ".join(_local(n) for n in comp[:6]) + (", ..." if len(comp) > 6 else "")
        out.append(Finding("warning", _local(comp[0]), f"{len(comp)} leaf places ({names}) are connected to each "
                           "other but to nothing else of the site: connect one of them", lines.of(_local(comp[0]))))
    return out


def _shapes(site: Graph, onto: Graph, lines: _Lines) -> list[Finding]:
    """SHACL Core shapes by pySHACL; the SHACL-SPARQL constraints evaluated once each over the whole
    site (pySHACL runs them once per focus node: 100x slower on the paper site)."""
    import pyshacl
    import rdflib

    data = rdflib.Graph()
    for t in site:
        data.add(t)
    for t in onto:
        data.add(t)
    shapes = rdflib.Graph()
    shapes.parse(SHAPES_PATH, format="turtle")
    sh = rdflib.Namespace(_SH)
    sparql = [(node, c) for node, c in shapes.subject_objects(sh.sparql)]
    core = rdflib.Graph()
    for t in shapes:
        if t[1] != sh.sparql:
            core.add(t)
    _conforms, report, _text = pyshacl.validate(data, shacl_graph=core, inference="none", abort_on_first=False,
                                                allow_warnings=True)
    out: list[Finding] = []
    for res in report.subjects(rdflib.RDF.type, sh.ValidationResult):
        focus = report.value(res, sh.focusNode)
        path = report.value(res, sh.resultPath)
        msg = str(report.value(res, sh.resultMessage) or "does not conform to the TOSM shapes")
        subj = _local(str(focus))
        needle = f"tosm:{_local(str(path))}" if path is not None and str(path).startswith(TOSM) else None
        out.append(Finding("error", subj, msg.replace(TOSM, "tosm:"), lines.of(subj, needle)))
    out += _sparql_constraints(shapes, sparql, data, lines)
    return out


def _prefixes(g: Graph, decl: Any) -> str:
    import rdflib

    sh = rdflib.Namespace(_SH)
    return "".join(f"PREFIX {g.value(d, sh.prefix)}: <{g.value(d, sh.namespace)}>\n"
                   for d in g.objects(decl, sh.declare))


def _sparql_constraints(g: Graph, constraints: Sequence[tuple[Any, Any]], data: Graph,
                        lines: _Lines) -> list[Finding]:
    """Each sh:sparql constraint as one query with `$this` free and bound to the shape's targets by
    `?this a/rdfs:subClassOf* ?target` (the solutions SHACL defines, focus node by focus node)."""
    import pyoxigraph as ox
    import rdflib

    sh = rdflib.Namespace(_SH)
    store = ox.Store()
    store.load(data.serialize(format="nt").encode(), format=ox.RdfFormat.N_TRIPLES)
    out: list[Finding] = []
    for node, c in constraints:
        targets = " ".join(f"<{t}>" for t in g.objects(node, sh.targetClass))
        select = str(g.value(c, sh.select)).replace("$this", "?this")
        message = str(g.value(c, sh.message) or "does not conform to the TOSM shapes")
        query = (_prefixes(g, g.value(c, sh.prefixes)) + "PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>\n"
                 f"SELECT * WHERE {{ {{ {select} }} ?this a/rdfs:subClassOf* ?target . VALUES ?target {{ {targets} }} }}")
        seen: set[tuple[str, str]] = set()
        solutions: Any = store.query(query)
        names = [v.value for v in solutions.variables]
        for row in solutions:
            values = {n: row[n] for n in names if row[n] is not None}
            this = values.get("this")
            subj = _local(this.value) if this is not None else "(site)"
            text = _fill(message, values)
            if (subj, text) in seen:
                continue
            seen.add((subj, text))
            p = values.get("p")
            needle = f"tosm:{_local(p.value)}" if p is not None and p.value.startswith(TOSM) else None
            out.append(Finding("error", subj, text, lines.of(subj, needle)))
    return out


def _fill(message: str, values: dict[str, Any]) -> str:
    """A SHACL message with its {$this} / {?var} placeholders filled from one solution."""
    return re.sub(r"\{[$?](\w+)\}", lambda m: _show(values.get(m.group(1))), message)


def _show(term: object) -> str:
    if term is None:
        return "?"
    value = str(getattr(term, "value", term))
    if value.startswith(TOSM):
        return "tosm:" + value[len(TOSM):]
    return value.replace("http://www.w3.org/2001/XMLSchema#", "xsd:")
