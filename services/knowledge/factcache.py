"""A start from the store without reading it term by term: the engine's facts as one marshal file.

Reading the 100x site's 0.74 M facts out of RocksDB through pyoxigraph takes 6-17 s (each term a
Python object made from the store's encoding); the same facts in one marshal file, each term
written once and literals as pairs, load in a fraction of a second. The file mirrors the store,
it is never a second source of truth: it is read only while the store's meta graph holds the
token written with it, and every commit of the store removes that token in its own transaction
(store.py), so a file older than the store's last change is ignored and the store is read instead.
The file holds the facts in their in-memory forms (the canonical literals the engine reasons on),
under the engine mark of the code that wrote them, and the rule that derived each inferred fact of
`WHY_PREDICATES` (what an on-demand database names: a start from the file answers it before the
reasoner is built, `core.py`).
"""

from __future__ import annotations

import marshal
import os
import uuid
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from .store import TripleStore
from .terms import Lit, Triple

__all__ = ["FILE", "write", "read", "Cached"]

FILE = "facts.marshal"  # inside the store's directory (RocksDB leaves names not its own alone)
_FORMAT = 3


@dataclass(frozen=True)
class Cached:
    tbox: list[Triple]
    asserted: list[Triple]
    inferred: list[Triple]
    why: dict[Triple, str]  # inferred fact of WHY_PREDICATES -> the label of the rule that derived it


def _rows(triples: Iterable[Triple]) -> tuple[list[Triple], list[tuple[str, str, str, str]]]:
    """Facts with an IRI object as they are (marshal gives them back as the same tuples), and
    those with a literal as four strings (the only ones made again when read)."""
    iris: list[Triple] = []
    lits: list[tuple[str, str, str, str]] = []
    for s, p, o in triples:
        if isinstance(o, Lit):
            lits.append((s, p, o.lexical, o.datatype))
        else:
            iris.append((s, p, o))
    return iris, lits


def write(store: TripleStore, mark: str, tbox: Iterable[Triple], asserted: Iterable[Triple],
          inferred: Iterable[Triple], why: Mapping[Triple, str]) -> bool:
    """Write the facts file of the store's current state and record its token; False for an
    in-memory store (nothing to start again from). `why`: the derivations' labels to keep."""
    if store.path is None:
        return False
    token = uuid.uuid4().hex
    data = marshal.dumps({"format": _FORMAT, "mark": mark, "token": token, "revision": store.revision(),
                          "tbox": _rows(tbox), "asserted": _rows(asserted), "inferred": _rows(inferred),
                          "why": [(*t, label) for t, label in why.items() if not isinstance(t[2], Lit)]})
    target = store.path / FILE
    tmp = target.with_suffix(".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, target)
    store.set_facts_token(token)  # after the file is whole: a crash in between leaves it unused
    store.flush()
    return True


def read(store: TripleStore, mark: str) -> Cached | None:
    """The T-box, asserted and inferred facts and the kept labels from the facts file when it mirrors the store's state and this
    engine wrote it, else None (then the caller reads the store)."""
    token = store.facts_token()
    if store.path is None or token is None or store.closure_mark() != mark:
        return None  # no file, a change since, or an inferred graph another engine wrote
    try:
        data = marshal.loads((store.path / FILE).read_bytes())
    except (OSError, EOFError, ValueError, TypeError):
        return None
    if not isinstance(data, dict) or data.get("format") != _FORMAT or data.get("token") != token \
            or data.get("mark") != mark or data.get("revision") != store.revision():
        return None
    lits: dict[tuple[str, str], Lit] = {}

    def triples(rows: tuple[list[Triple], list[tuple[str, str, str, str]]]) -> list[Triple]:
        out, with_lits = rows
        for s, p, lex, dt in with_lits:
            lit = lits.get((lex, dt))
            if lit is None:
                lit = lits[(lex, dt)] = Lit(lex, dt)
            out.append((s, p, lit))
        return out

    why = {(s, p, o): label for s, p, o, label in data["why"]}
    return Cached(triples(data["tbox"]), triples(data["asserted"]), triples(data["inferred"]), why)
