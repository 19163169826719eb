"""Turtle / N-Triples <-> the engine's triples, through rdflib (parsing text, not files)."""

from __future__ import annotations

from collections.abc import Iterable

from ..terms import Lit, Triple
from ..vocab import RDF, XSD

__all__ = ["parse_turtle", "to_ntriples"]


def parse_turtle(text: str, fmt: str = "turtle") -> list[Triple]:
    import rdflib

    g = rdflib.Graph()
    g.parse(data=text, format=fmt)
    out: list[Triple] = []
    for s, p, o in g:
        out.append((_node(s), str(p), _obj(o)))
    return out


def _node(n: object) -> str:
    import rdflib

    return "_:" + str(n) if isinstance(n, rdflib.BNode) else str(n)


def _obj(o: object) -> str | Lit:
    import rdflib

    if isinstance(o, rdflib.Literal):
        if o.language:
            return Lit(str(o), RDF + "langString")
        return Lit(str(o), str(o.datatype) if o.datatype else XSD + "string")
    return _node(o)


def _nt_term(t: str | Lit) -> str:
    if isinstance(t, Lit):
        esc = t.lexical.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\r", "\\r")
        if t.datatype == RDF + "langString":
            return f'"{esc}"'
        return f'"{esc}"^^<{t.datatype}>'
    if t.startswith("_:"):
        return "_:" + "".join(c if c.isalnum() else "x" for c in t[2:])
    return f"<{t}>"


def to_ntriples(triples: Iterable[Triple]) -> str:
    return "".join(f"{_nt_term(s)} {_nt_term(p)} {_nt_term(o)} .\n" for s, p, o in triples)
