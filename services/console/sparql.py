"""The SPARQL 1.1 Protocol's content negotiation, over the knowledge service's formats.

The knowledge service serialises results itself (JSON or XML or CSV for SELECT/ASK; N-Triples or
Turtle for CONSTRUCT/DESCRIBE), chosen by its `accept` selector parameter; the console turns an
HTTP `Accept` header (or SPARQLWrapper's `format` parameter) into that parameter. One format it
lacks, TSV, is made here from the JSON results (W3C "SPARQL 1.1 Query Results CSV and TSV
Formats": terms in Turtle syntax, a header of `?variables`).
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from schemas import ErrorCode, TosmError

__all__ = ["Negotiated", "negotiate", "json_to_tsv", "SOLUTION_TYPES", "GRAPH_TYPES", "media_types"]

JSON, XML, CSV, TSV = ("application/sparql-results+json", "application/sparql-results+xml", "text/csv",
                       "text/tab-separated-values")
NTRIPLES, TURTLE = "application/n-triples", "text/turtle"
# media type -> (the knowledge service's accept word, or "tsv" made here)
SOLUTION_TYPES: dict[str, str] = {JSON: "json", "application/json": "json", XML: "xml", "application/xml": "xml",
                                  "text/xml": "xml", CSV: "csv", TSV: "tsv"}
GRAPH_TYPES: dict[str, str] = {NTRIPLES: "ntriples", TURTLE: "turtle", "application/x-turtle": "turtle"}
_FORMAT_PARAM = {"json": ("json", None), "xml": ("xml", None), "csv": ("csv", None), "tsv": ("tsv", None),
                 "turtle": (None, "turtle"), "ttl": (None, "turtle"), "n3": (None, "turtle"),
                 "ntriples": (None, "ntriples"), "nt": (None, "ntriples")}


def media_types() -> list[str]:
    return [*SOLUTION_TYPES, *GRAPH_TYPES]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Negotiated:
    solutions: str = "json"  # json | xml | csv | tsv
    graph: str = "ntriples"  # ntriples | turtle

    @property
    def selector(self) -> str:
        """The `accept` parameter for the knowledge service (it looks for these words in it)."""
        words = [w for w in (self.solutions if self.solutions in ("xml", "csv") else "",
                             "turtle" if self.graph == "turtle" else "") if w]
        return "-".join(words)


def _accept_list(header: str) -> list[str]:
    ranked: list[tuple[float, int, str]] = []
    for i, part in enumerate(header.split(",")):
        fields = [f.strip() for f in part.split(";")]
        if not fields[0]:
            continue
        q = 1.0
        for f in fields[1:]:
            if f.startswith("q="):
                try:
                    q = float(f[2:])
                except ValueError:
                    q = 0.0
        if q > 0:
            ranked.append((-q, i, fields[0].lower()))
    return [t for _q, _i, t in sorted(ranked)]


def negotiate(accept: str | None, format_param: str | None = None) -> Negotiated:
    """Result formats from a `format` parameter or `Accept` (q-values honoured); JSON and
    N-Triples when nothing we serve is asked for by name (`*/*`, or no header)."""
    if format_param:  # a short name (json, xml, ...) or a media type (SPARQLWrapper sends both kinds)
        f = format_param.strip().lower()
        sol, graph = _FORMAT_PARAM.get(f, (SOLUTION_TYPES.get(f), GRAPH_TYPES.get(f)))
        if sol is not None or graph is not None:
            return Negotiated(solutions=sol or "json", graph=graph or "ntriples")
        # a value we do not know (some clients send their own): Accept decides
    types = _accept_list(accept or "*/*")
    sol = next((SOLUTION_TYPES[t] for t in types if t in SOLUTION_TYPES), None)
    graph = next((GRAPH_TYPES[t] for t in types if t in GRAPH_TYPES), None)
    if sol is None and graph is None and not any(t in ("*/*", "application/*", "text/*") for t in types):
        raise TosmError(f"none of the asked media types is served here: {', '.join(media_types())}",
                        ErrorCode.BAD_REQUEST)
    return Negotiated(solutions=sol or "json", graph=graph or "ntriples")


def _escape(s: str) -> str:
    return (s.replace("\\", "\\\\").replace('"', '\\"').replace("\t", "\\t").replace("\n", "\\n")
            .replace("\r", "\\r"))


def _term(t: dict[str, Any]) -> str:
    kind, value = t.get("type"), str(t.get("value", ""))
    if kind == "uri":
        return f"<{value}>"
    if kind == "bnode":
        return f"_:{value}"
    lit = f'"{_escape(value)}"'
    if "xml:lang" in t:
        return f"{lit}@{t['xml:lang']}"
    dt = t.get("datatype")
    if dt and dt != "http://www.w3.org/2001/XMLSchema#string":
        return f"{lit}^^<{dt}>"
    return lit


def json_to_tsv(body: bytes) -> bytes | None:
    """TSV of a SELECT's JSON results; None for an ASK (TSV has no boolean form)."""
    doc = json.loads(body)
    if "boolean" in doc:
        return None
    names = list(doc["head"].get("vars", []))
    lines = ["\t".join(f"?{n}" for n in names)]
    for row in doc["results"]["bindings"]:
        lines.append("\t".join(_term(row[n]) if n in row else "" for n in names))
    return ("\n".join(lines) + "\n").encode()
