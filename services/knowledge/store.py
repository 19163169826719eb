"""The embedded store: pyoxigraph (Oxigraph), in memory or persisted in RocksDB.

The only module that imports pyoxigraph. Three named graphs keep the T-box, the asserted A-box and
the inferred facts apart; SPARQL sees their union by default and any one of them with GRAPH.
Every change is one SPARQL Update request, which Oxigraph applies in one transaction: after a
kill -9, a change is either wholly there or wholly absent.
"""

from __future__ import annotations

import io
import itertools
import os
import shutil
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import pyoxigraph as ox

from schemas import ErrorCode, TosmError

from .terms import Lit, Triple
from .vocab import G_ASSERTED, G_INFERRED, XSD

__all__ = ["TripleStore", "QueryResult", "G_META", "SparqlError", "scratch_update"]

G_META = "urn:tosmnav:graph:meta"
_REVISION = "urn:tosmnav:revision"
_SITE = "urn:tosmnav:site"
_CLOSURE = "urn:tosmnav:closure"  # the engine mark the inferred graph was computed under
_FACTS = "urn:tosmnav:facts"  # the token of the facts file that mirrors this state (factcache.py)
_ACKS = "urn:tosmnav:acks"  # the acks of recent requests: <acks> <acks> "json" in the meta graph


_FORGET_FACTS = f"DELETE WHERE {{ GRAPH <{G_META}> {{ <{_FACTS}> ?p ?o }} }}"


class SparqlError(TosmError):
    code = ErrorCode.INVALID_SPARQL


class ResultTooLarge(Exception):
    """Raised by `_Capped.write` to stop a serialisation that went over its limit."""


class _Capped(io.BytesIO):
    """A binary sink for pyoxigraph's serialisers that stops them past a size."""

    def __init__(self, limit: int | None) -> None:
        super().__init__()
        self._limit = limit

    def write(self, data: bytes) -> int:  # type: ignore[override]
        if self._limit is not None and self.tell() + len(data) > self._limit:
            raise ResultTooLarge
        return super().write(data)

    def body(self) -> bytes:
        return self.getvalue()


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


_COPIES = ".readers"  # inside an on-disk store: the reader processes' checkpoints (`checkpoint()`)


class TripleStore:
    def __init__(self, path: Path | None = None) -> None:
        self.path = path
        self._copies = itertools.count(1)
        if path is not None:
            path.mkdir(parents=True, exist_ok=True)
            self._store = ox.Store(str(path))
            # opened (RocksDB's lock is ours): copies left by a process killed before it removed them
            shutil.rmtree(path / _COPIES, ignore_errors=True)
        else:
            self._store = ox.Store()

    def checkpoint(self) -> Path | None:
        """A copy of an on-disk store at this instant, for a reader process: a RocksDB checkpoint
        (hard links to the immutable files, made in milliseconds at any size, where N-Quads of the
        100x site take 9 s to write and 3 s to read). None for an in-memory store (`dump` it).
        The caller removes the directory when its reader is gone."""
        if self.path is None:
            return None
        target = self.path / _COPIES / f"{os.getpid()}-{next(self._copies)}"
        target.parent.mkdir(exist_ok=True)
        try:
            self._store.backup(str(target))
        except OSError as exc:
            raise TosmError(f"cannot copy the store {self.path} for a SPARQL reader: {exc}",
                            ErrorCode.UNAVAILABLE) from None
        return target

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

    def acks(self) -> list[str]:
        """The remembered acks (JSON texts, as `commit(ack_add=...)` stored them)."""
        return [str(q.object.value) for q in self._store.quads_for_pattern(
            ox.NamedNode(_ACKS), ox.NamedNode(_ACKS), None, ox.NamedNode(G_META)) if isinstance(q.object, ox.Literal)]

    def closure_mark(self) -> str | None:
        """The engine mark (`reasoner.ENGINE_MARK`) the inferred graph was computed under, if any."""
        for q in self._store.quads_for_pattern(ox.NamedNode(_CLOSURE), None, None, ox.NamedNode(G_META)):
            if isinstance(q.object, ox.Literal):
                return str(q.object.value)
        return None

    def facts_token(self) -> str | None:
        """The token of the facts file written at this state; any commit since removed it."""
        for q in self._store.quads_for_pattern(ox.NamedNode(_FACTS), None, None, ox.NamedNode(G_META)):
            if isinstance(q.object, ox.Literal):
                return str(q.object.value)
        return None

    def set_facts_token(self, token: str) -> None:
        self._store.update(f"DELETE WHERE {{ GRAPH <{G_META}> {{ <{_FACTS}> ?p ?o }} }} ;\n"
                           f'INSERT DATA {{ GRAPH <{G_META}> {{ <{_FACTS}> <{_FACTS}> "{token}" }} }}')

    def site(self) -> str | None:
        for q in self._store.quads_for_pattern(ox.NamedNode(_SITE), None, None, ox.NamedNode(G_META)):
            if isinstance(q.object, ox.Literal):
                return str(q.object.value)
        return None

    # ------------------------------------------------------------------ writing
    def commit(self, *, revision: int, site: str | None = None,
               asserted_add: Iterable[Triple] = (), asserted_remove: Iterable[Triple] = (),
               inferred_add: Iterable[Triple] = (), inferred_remove: Iterable[Triple] = (),
               replace_inferred: bool = False, ack_add: Iterable[str] = (), ack_remove: Iterable[str] = (),
               closure: str | None = None) -> None:
        """Apply one change as a single SPARQL Update request (one transaction), with the ack of the
        request that made it (so that a retry after a crash between commit and reply finds it)."""
        ops: list[str] = [_FORGET_FACTS]  # the facts file no longer mirrors the store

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
        acks = [(_ACKS, _ACKS, Lit(a, XSD + "string")) for a in ack_remove]
        if acks:
            ops.append(f"DELETE DATA {{ {data(G_META, acks)} }}")
        acks = [(_ACKS, _ACKS, Lit(a, XSD + "string")) for a in ack_add]
        if acks:
            ops.append(f"INSERT DATA {{ {data(G_META, acks)} }}")
        ops.append(f"DELETE WHERE {{ GRAPH <{G_META}> {{ <{_REVISION}> ?p ?o }} }}")
        ops.append(f'INSERT DATA {{ GRAPH <{G_META}> {{ <{_REVISION}> <{_REVISION}> "{revision}"^^<{XSD}integer> }} }}')
        if closure is not None:
            ops.append(f"DELETE WHERE {{ GRAPH <{G_META}> {{ <{_CLOSURE}> ?p ?o }} }}")
            ops.append(f'INSERT DATA {{ GRAPH <{G_META}> {{ <{_CLOSURE}> <{_CLOSURE}> "{closure}" }} }}')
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
            if self.path is not None:  # first: should the update fail, the facts file is only unused
                self._store.update(_FORGET_FACTS)
            self._store.update(text)
        except SyntaxError as exc:
            raise SparqlError(f"invalid SPARQL update: {exc}") from None

    # ------------------------------------------------------------------ SPARQL
    def query(self, text: str, *, accept: str = "", max_result_bytes: int | None = None) -> QueryResult:
        """Run a query and serialise its result (evaluation is lazy: most of the work happens while
        serialising); a result over `max_result_bytes` is refused as too large."""
        out = _Capped(max_result_bytes)
        try:
            result = self._store.query(text, use_default_graph_as_union=True)
            if isinstance(result, ox.QueryBoolean):
                fmt = ox.QueryResultsFormat.XML if "xml" in accept else ox.QueryResultsFormat.JSON
                result.serialize(out, format=fmt)
                return QueryResult(fmt.media_type, out.body(), "ask")
            if isinstance(result, ox.QuerySolutions):
                fmt = ox.QueryResultsFormat.XML if "xml" in accept else (
                    ox.QueryResultsFormat.CSV if "csv" in accept else ox.QueryResultsFormat.JSON)
                result.serialize(out, format=fmt)
                return QueryResult(fmt.media_type, out.body(), "select")
            rdf_fmt = ox.RdfFormat.TURTLE if "turtle" in accept else ox.RdfFormat.N_TRIPLES
            result.serialize(out, format=rdf_fmt)
            body = out.body()
            if rdf_fmt == ox.RdfFormat.N_TRIPLES:  # in one order whatever the store's (memory, RocksDB, a copy)
                body = b"".join(sorted(body.splitlines(keepends=True)))
            return QueryResult(rdf_fmt.media_type, body, "graph")
        except SyntaxError as exc:
            msg = str(exc)
            hint = ""
            lowered = text.lower()
            if any(w in lowered for w in ("insert", "delete", "clear", "drop", "load ")):
                hint = " (updates are not accepted here: send them to the sparql-update key)"
            raise SparqlError(f"invalid SPARQL query: {msg}{hint}") from None
        except ResultTooLarge:
            raise TosmError(f"the query's result exceeds {max_result_bytes} bytes (the site's "
                            "--sparql-max-result-bytes): ask for less (LIMIT, fewer variables)",
                            ErrorCode.TOO_LARGE) from None
        except OSError:
            # its text tells a reader whether some host's port is open: not for the client
            raise TosmError("the query failed while reading the store or calling an allowed SERVICE; "
                            "the service's operator can retry it locally", ErrorCode.UNAVAILABLE) from None

    def graphs_text(self, graphs: Sequence[str]) -> tuple[int | None, list[bytes]]:
        """The named graphs as N-Triples, every one from the same snapshot of the store, and the
        revision of that snapshot. An iterator reads the store as it was when it was made, and a
        commit changes the data and the revision in one transaction: iterators made between two
        reads of the revision that agree are all at that revision."""
        while True:
            before = self.revision()
            its = [self._store.quads_for_pattern(None, None, None, ox.NamedNode(g)) for g in graphs]
            if self.revision() == before:
                break
        return before, [ox.serialize((q.triple for q in it), format=ox.RdfFormat.N_TRIPLES) or b"" for it in its]

    def dump(self) -> bytes:
        """Every graph as N-Quads, from one consistent snapshot of the store."""
        return self._store.dump(format=ox.RdfFormat.N_QUADS) or b""

    def in_memory(self) -> TripleStore:
        """A copy of this store in memory, quad by quad (no text in between, blank nodes kept): a
        reader process opens its checkpoint in milliseconds and then queries a copy in memory,
        which answers about ten times faster than RocksDB (a graph's ordered pages on the paper
        site: 25 against 330 ms)."""
        mem = TripleStore()
        quads = self._store.quads_for_pattern(None, None, None, None)  # one snapshot of the store
        while batch := list(itertools.islice(quads, 5_000)):
            # in batches: the copy holds the interpreter while it runs in Oxigraph, and between
            # batches the reader's other thread answers queries from the checkpoint meanwhile
            mem._store.bulk_extend(batch)
        return mem

    def load_dump(self, data: bytes) -> None:
        """Load `dump()`'s output keeping its blank node labels (`load` would rename them, and a copy
        would then answer with other labels than the store it copies)."""
        self._store.extend(ox.parse(data, format=ox.RdfFormat.N_QUADS, rename_blank_nodes=False))

    def all_graphs_count(self) -> int:
        return len(self._store)


def scratch_update(before: set[Triple], text: str) -> tuple[list[Triple], list[Triple]]:
    """The triples a SPARQL Update would add to and remove from `before` (run on a scratch copy,
    so that rules and consistency checks can see its effect before anything is committed). Both
    lists are in the store's literal forms (it writes "5" for "5.0"^^xsd:double): the caller maps
    them to its canonical forms."""
    scratch = ox.Store()
    scratch.extend(ox.Quad(_term(s), _term(p), _term(o), ox.DefaultGraph())  # type: ignore[arg-type]
                   for s, p, o in before)
    was = _default_graph(scratch)  # `before` as the store holds it
    try:
        scratch.update(text)
    except SyntaxError as exc:
        raise SparqlError(f"invalid SPARQL update: {exc}") from None
    except OSError:
        raise TosmError("the update failed while calling an allowed SERVICE or LOAD source; the service's "
                        "operator can retry it locally", ErrorCode.UNAVAILABLE) from None
    after = _default_graph(scratch)
    return sorted(after - was, key=repr), sorted(was - after, key=repr)


def _default_graph(store: ox.Store) -> set[Triple]:
    out: set[Triple] = set()
    for q in store.quads_for_pattern(None, None, None, ox.DefaultGraph()):
        s_, p_, o_ = _py(q.subject), _py(q.predicate), _py(q.object)
        assert isinstance(s_, str) and isinstance(p_, str)
        out.add((s_, p_, o_))
    return out
