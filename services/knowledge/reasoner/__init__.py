"""Incremental rule engine for the TOSM ontology (pure: no I/O).

    from services.knowledge.reasoner import Reasoner, Delta, Conflict
    r = Reasoner(triples)          # T-box + asserted A-box; SWRL rules compiled from the triples
    r.asserted(), r.inferred()     # frozensets of triples; inferred excludes asserted
    d = r.apply(add=[...], remove=[...])   # Delta(added, removed, conflicts) of the inferred facts
    r.rules                        # compiled SWRL rules (label, text, atoms)
"""

from .engine import ENGINE_MARK, Reasoner
from .errors import (
    InconsistentOntologyError,
    NotAssertedError,
    ReasonerError,
    RuleCompileError,
    SchemaChangeError,
    UnsupportedAxiomError,
)
from .model import Atom, Builtin, Conflict, ConflictKind, Delta, Rule, RuleOrigin, Var

__all__ = [
    "Reasoner", "ENGINE_MARK", "Delta", "Conflict", "ConflictKind", "Rule", "RuleOrigin", "Atom", "Builtin", "Var",
    "ReasonerError", "SchemaChangeError", "RuleCompileError", "UnsupportedAxiomError",
    "InconsistentOntologyError", "NotAssertedError",
]
