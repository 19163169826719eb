"""Values of the rule engine: variables, atoms, compiled rules, conflicts and deltas."""

from __future__ import annotations

import dataclasses
import enum
from typing import TypeAlias

from ..terms import Lit, Triple
from ..vocab import RDF_TYPE, local

__all__ = ["Var", "Arg", "Atom", "Builtin", "Rule", "RuleOrigin", "Conflict", "ConflictKind", "Delta"]


@dataclasses.dataclass(frozen=True, slots=True)
class Var:
    name: str

    def __str__(self) -> str:
        return "?" + self.name


Arg: TypeAlias = "Var | str | Lit"


@dataclasses.dataclass(frozen=True, slots=True)
class Atom:
    """A triple pattern with a constant predicate; a class atom is (x, rdf:type, Class)."""

    s: Arg
    p: str
    o: Arg

    def render(self) -> str:
        if self.p == RDF_TYPE and not isinstance(self.o, Var):
            return f"{_arg(self.o)}({_arg(self.s)})"
        return f"{local(self.p)}({_arg(self.s)}, {_arg(self.o)})"


@dataclasses.dataclass(frozen=True, slots=True)
class Builtin:
    """A swrlb comparison; `op` is the local name (lessThan, greaterThan, ...)."""

    op: str
    args: tuple[Arg, ...]

    def render(self) -> str:
        return f"swrlb:{self.op}({', '.join(_arg(a) for a in self.args)})"


class RuleOrigin(enum.StrEnum):
    SWRL = "swrl"  # a swrl:Imp found in the triples
    AXIOM = "axiom"  # compiled from a T-box axiom with more than one body atom (transitivity, intersection)
    CONSTRAINT = "constraint"  # a disjointness: a body that must never match


@dataclasses.dataclass(frozen=True, slots=True)
class Rule:
    label: str
    text: str  # the human-readable text (the rule's rdfs:comment, else the rendering)
    body: tuple[Atom, ...]
    builtins: tuple[Builtin, ...]
    head: tuple[Atom, ...]  # empty for a constraint
    origin: RuleOrigin = RuleOrigin.SWRL
    node: str = ""  # the swrl:Imp node in the source triples

    def render(self) -> str:
        body = " ^ ".join([a.render() for a in self.body] + [b.render() for b in self.builtins])
        head = " ^ ".join(a.render() for a in self.head) if self.head else "false"
        return f"{body} -> {head}"


class ConflictKind(enum.StrEnum):
    DISJOINT_PROPERTIES = "disjoint_properties"
    DISJOINT_CLASSES = "disjoint_classes"
    DOMAIN_RANGE = "domain_range"  # a domain/range union that no class of the individual can satisfy


@dataclasses.dataclass(frozen=True, slots=True)
class Conflict:
    """A contradiction the update would create; the reasoner's state was left unchanged."""

    kind: ConflictKind
    constraint: str  # the T-box axiom, e.g. "canGoThrough owl:propertyDisjointWith canNotGoThrough"
    facts: tuple[Triple, ...]  # the facts that together contradict it
    asserted: tuple[bool, ...]  # per fact: asserted (True) or inferred (False)
    reason: str


@dataclasses.dataclass(frozen=True, slots=True)
class Delta:
    """Change of the INFERRED facts made by one apply(); if `conflicts`, nothing changed."""

    added: frozenset[Triple] = frozenset()
    removed: frozenset[Triple] = frozenset()
    conflicts: tuple[Conflict, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.conflicts


def _arg(a: Arg) -> str:
    if isinstance(a, Var):
        return str(a)
    if isinstance(a, Lit):
        return a.lexical
    return local(a)
