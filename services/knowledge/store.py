"""The embedded store: pyoxigraph (Oxigraph), in memory or persisted in RocksDB.

The only module that imports pyoxigraph. Three named graphs keep the T-box, the asserted A-box and
the inferred facts apart; SPARQL sees their union by default and any one of them with GRAPH.
Every change is one SPARQL Update request, which Oxigraph applies in one transaction: after a
kill -9, a change is either wholly there or wholly absent.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

import pyoxigraph as ox

from schemas import ErrorCode, TosmError

from .terms import Lit, Triple
from .vocab import G_ASSERTED, G_INFERRED, XSD

__all__ = ["TripleStore", "QueryResult", "G_META", "SparqlError"]

G_META = "urn:tosmnav:graph:meta"
_REVISION = "urn:tosmnav:revision"
_SITE = "urn:tosmnav:site"


class SparqlError(TosmError):
    code = ErrorCode.INVALID_SPARQL


class QueryResult:
    """A serialised query result: its media type and bytes."""

    __slots__ = ("media_type", "body", "form")

    def __init__(self, media_type: str, body: bytes, form: str) -> None:
        self.media_type = media_type
        self.body = body
        self.form = form


def _term(t: str | Lit) -> ox.NamedNode | ox.BlankNode | ox.Literal:
    if isinstance(t, Lit):
        return ox.Literal(t.lexical, datatype=ox.NamedNode(t.datatype))
    if t.startswith("_:"):
        return ox.BlankNode(t[2:])
    return ox.NamedNode(t)


def _py(t: object) -> str | Lit:
    if isinstance(t, ox.NamedNode):
        return t.value
    if isinstance(t, ox.BlankNode):
        return "_:" + t.value
    if isinstance(t, ox.Literal):
        return Lit(t.value, t.datatype.value if t.datatype is not None else XSD + "string")
    raise TypeError(f"unsupported RDF term {t!r}")


def _nt(t: str | Lit) -> str:
    """N-Triples form of a term, for SPARQL Update data blocks."""
    if isinstance(t, Lit):
        esc = t.lexical.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\r", "\\r")
        return f'"{esc}"^^<{t.datatype}>'
    if t.startswith("_:"):
        return t
    return f"<{t}>"


class TripleStore:
    def __init__(self, path: Path | None = None) -> None:
        self.path = path
        if path is not None:
            path.mkdir(parents=True, exist_ok=True)
            self._store = ox.Store(str(path))
        else:
            self._store = ox.Store()

    # ------------------------------------------------------------------ loading and reading
    def is_initialised(self) -> bool:
        return self.revision() is not None

    def load_turtle(self, text: str, graph: str) -> None:
        try:
            self._store.load(text, format=ox.RdfFormat.TURTLE, to_graph=ox.NamedNode(graph))
        except SyntaxError as exc:
            raise TosmError(f"site data is not valid Turtle: {exc}", ErrorCode.BAD_REQUEST) from None

    def triples(self, graph: str) -> Iterator[Triple]:
        for q in self._store.quads_for_pattern(None, None, None, ox.NamedNode(graph)):
            s = _py(q.subject)
            p = _py(q.predicate)
            assert isinstance(s, str) and isinstance(p, str)
            yield (s, p, _py(q.object))

    def revision(self) -> int | None:
        for q in self._store.quads_for_pattern(ox.NamedNode(_REVISION), None, None, ox.NamedNode(G_META)):
            if isinstance(q.object, ox.Literal):
                return int(q.object.value)
        return None

    def site(self) -> str | None:
        for q in self._store.quads_for_pattern(ox.NamedNode(_SITE), None, None, ox.NamedNode(G_META)):
            if isinstance(q.object, ox.Literal):
                return str(q.object.value)
        return None

    # ------------------------------------------------------------------ writing
    def commit(self, *, revision: int, site: str | None = None,
               asserted_add: Iterable[Triple] = (), asserted_remove: Iterable[Triple] = (),
               inferred_add: Iterable[Triple] = (), inferred_remove: Iterable[Triple] = (),
               replace_inferred: bool = False) -> None:
        """Apply one change as a single SPARQL Update request (one transaction)."""
        ops: list[str] = []

        def data(graph: str, triples: Iterable[Triple]) -> str:
            body = " .\n".join(f"{_nt(s)} {_nt(p)} {_nt(o)}" for s, p, o in triples)
            return f"GRAPH <{graph}> {{ {body} }}" if body else ""

        if replace_inferred:
            ops.append(f"CLEAR SILENT GRAPH <{G_INFERRED}>")
        for graph, triples, verb in ((G_ASSERTED, asserted_remove, "DELETE"), (G_INFERRED, inferred_remove, "DELETE"),
                                     (G_ASSERTED, asserted_add, "INSERT"), (G_INFERRED, inferred_add, "INSERT")):
            block = data(graph, triples)
            if block:
                ops.append(f"{verb} DATA {{ {block} }}")
        ops.append(f"DELETE WHERE {{ GRAPH <{G_META}> {{ <{_REVISION}> ?p ?o }} }}")
        ops.append(f'INSERT DATA {{ GRAPH <{G_META}> {{ <{_REVISION}> <{_REVISION}> "{revision}"^^<{XSD}integer> }} }}')
        if site is not None:
            esc = site.replace("\\", "\\\\").replace('"', '\\"')
            ops.append(f"DELETE WHERE {{ GRAPH <{G_META}> {{ <{_SITE}> ?p ?o }} }}")
            ops.append(f'INSERT DATA {{ GRAPH <{G_META}> {{ <{_SITE}> <{_SITE}> "{esc}" }} }}')
        self._store.update(" ;\n".join(ops))

    def flush(self) -> None:
        if self.path is not None:
            self._store.flush()

    def sparql_update(self, text: str) -> None:
        try:
            self._store.update(text)
        except SyntaxError as exc:
            raise SparqlError(f"invalid SPARQL update: {exc}") from None

    # ------------------------------------------------------------------ SPARQL
    def query(self, text: str, *, accept: str = "") -> QueryResult:
        try:
            result = self._store.query(text, use_default_graph_as_union=True)
        except SyntaxError as exc:
            msg = str(exc)
            hint = ""
            lowered = text.lower()
            if any(w in lowered for w in ("insert", "delete", "clear", "drop", "load ")):
                hint = " (updates are not accepted here: send them to the sparql-update key)"
            raise SparqlError(f"invalid SPARQL query: {msg}{hint}") from None
        except OSError as exc:
            raise TosmError(f"store error while querying: {exc}", ErrorCode.INTERNAL) from None
        if isinstance(result, ox.QueryBoolean):
            fmt = ox.QueryResultsFormat.XML if "xml" in accept else ox.QueryResultsFormat.JSON
            return QueryResult(fmt.media_type, _serialized(result.serialize(format=fmt)), "ask")
        if isinstance(result, ox.QuerySolutions):
            fmt = ox.QueryResultsFormat.XML if "xml" in accept else (
                ox.QueryResultsFormat.CSV if "csv" in accept else ox.QueryResultsFormat.JSON)
            return QueryResult(fmt.media_type, _serialized(result.serialize(format=fmt)), "select")
        rdf_fmt = ox.RdfFormat.TURTLE if "turtle" in accept else ox.RdfFormat.N_TRIPLES
        return QueryResult(rdf_fmt.media_type, _serialized(result.serialize(format=rdf_fmt)), "graph")

    def all_graphs_count(self) -> int:
        return len(self._store)


def _serialized(data: bytes | None) -> bytes:
    """pyoxigraph returns the bytes when given no output to write to (None only with an output)."""
    if data is None:
        raise TosmError("the store serialised a result to nowhere", ErrorCode.INTERNAL)
    return data
