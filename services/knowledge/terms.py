"""RDF terms as plain Python values, for the pure cores (reasoner, on-demand builder).

An IRI is a `str` (full IRI); a literal is a `Lit`. A triple is `(subject, predicate, object)`.
Conversions to and from pyoxigraph live in `store.py`, the only module that imports it.
"""

from __future__ import annotations

from typing import NamedTuple, TypeAlias

from .vocab import XSD

__all__ = ["Lit", "Term", "Triple", "lit", "py_value"]


class Lit(NamedTuple):
    """A typed literal. A named tuple, not a dataclass: its hash and equality run in C, and sets
    of facts hash their literals millions of times while a map loads."""

    lexical: str
    datatype: str = XSD + "string"

    def value(self) -> object:
        return py_value(self)


Term: TypeAlias = "str | Lit"
Triple: TypeAlias = "tuple[str, str, str | Lit]"

_NUMERIC = frozenset(XSD + t for t in ("double", "float", "decimal"))
NUMERIC_TYPES = _NUMERIC  # the datatypes whose values are floats
_INTEGER = {XSD + t for t in ("integer", "int", "long", "short", "nonNegativeInteger", "positiveInteger")}


def lit(value: object) -> Lit:
    """A typed literal of a Python value (bool -> xsd:boolean, int -> xsd:integer, float -> xsd:double)."""
    if isinstance(value, bool):
        return Lit("true" if value else "false", XSD + "boolean")
    if isinstance(value, int):
        return Lit(str(value), XSD + "integer")
    if isinstance(value, float):
        return Lit(repr(value), XSD + "double")
    return Lit(str(value), XSD + "string")


_BOOLEAN = XSD + "boolean"


def py_value(term: Lit) -> object:
    """The Python value of a literal; lexical forms that do not parse stay strings."""
    dt = term.datatype
    try:
        if dt in _NUMERIC:  # the common case first (positions, sizes, times): one set lookup
            return float(term.lexical)
        if dt == _BOOLEAN:
            return term.lexical.strip() in ("true", "1")
        if dt in _INTEGER:
            return int(term.lexical)
    except ValueError:
        return term.lexical
    return term.lexical
