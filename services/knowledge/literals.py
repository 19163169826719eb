"""One stored literal per value: literals normalised by their property's declared range.

`"11"` and `"11.0"` (both xsd:double) are the same value; stored as two literals they made one
SPARQL Update that changes one triple ack three changes. Every write path (site load, typed
updates, SPARQL Update) passes its triples through `Literals.canonical`, which writes the
canonical lexical form of the range's datatype, and refuses a literal whose datatype is not the
range (Turtle's bare `0.7` is an xsd:decimal: OWL reasoners call a double-ranged property with it
inconsistent, and so do we, with the literal to write instead). Pure: no store, no bus.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from schemas import ErrorCode, TosmError

from .terms import Lit, Triple
from .vocab import RDFS, XSD, local

__all__ = ["Literals", "LiteralError"]

_RANGE = RDFS + "range"
_DOUBLE, _INTEGER, _BOOLEAN, _STRING = XSD + "double", XSD + "integer", XSD + "boolean", XSD + "string"


class LiteralError(TosmError, ValueError):
    code = ErrorCode.BAD_REQUEST


class Literals:
    def __init__(self, tbox: Iterable[Triple]) -> None:
        self.ranges = {s: o for s, p, o in tbox if p == _RANGE and isinstance(o, str) and o.startswith(XSD)}

    def canonical(self, t: Triple) -> Triple:
        s, p, o = t
        dt = self.ranges.get(p)
        if dt is None or not isinstance(o, Lit):
            return t
        if o.datatype != dt:
            raise LiteralError(f"{local(p)} of {local(s)} is {o.lexical!r}, a {o.datatype.replace(XSD, 'xsd:')}; its "
                               f"range is {dt.replace(XSD, 'xsd:')}: write \"{o.lexical}\"^^{dt.replace(XSD, 'xsd:')}")
        lex = _lexical(o.lexical, dt)
        if lex is None:
            raise LiteralError(f"{local(p)} of {local(s)} is {o.lexical!r}, not a valid {dt.replace(XSD, 'xsd:')}")
        return t if lex == o.lexical else (s, p, Lit(lex, dt))

    def all(self, triples: Iterable[Triple]) -> list[Triple]:
        return [self.canonical(t) for t in triples]


def _lexical(lex: str, dt: str) -> str | None:
    text = lex.strip()
    try:
        if dt == _DOUBLE or dt == XSD + "float":
            v = float(text)
            return "NaN" if math.isnan(v) else ("INF" if v == math.inf else "-INF" if v == -math.inf else repr(v))
        if dt == _INTEGER:
            return str(int(text))
    except ValueError:
        return None
    if dt == _BOOLEAN:
        return {"true": "true", "1": "true", "false": "false", "0": "false"}.get(text)
    return lex
