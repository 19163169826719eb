"""Errors of the rule engine: misuse or input it cannot reason over (expected outcomes are values)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from schemas import ErrorCode, TosmError

if TYPE_CHECKING:
    from .model import Conflict

__all__ = [
    "ReasonerError",
    "SchemaChangeError",
    "RuleCompileError",
    "UnsupportedAxiomError",
    "InconsistentOntologyError",
    "NotAssertedError",
]


class ReasonerError(TosmError):
    """Root of the reasoner's errors."""

    code = ErrorCode.BAD_REQUEST


class SchemaChangeError(ReasonerError):
    """apply() was given a T-box triple (class/property axiom, characteristic or SWRL); the schema is fixed
    at construction: build a new Reasoner with the changed T-box instead."""


class RuleCompileError(ReasonerError):
    """A SWRL rule in the triples is malformed or uses a construct the engine does not evaluate."""


class UnsupportedAxiomError(ReasonerError):
    """The T-box uses an OWL construct whose individual entailments the engine does not compute."""


class InconsistentOntologyError(ReasonerError):
    """The triples given to the constructor are already inconsistent (see .conflicts)."""

    code = ErrorCode.INCONSISTENT

    def __init__(self, message: str, conflicts: tuple[Conflict, ...]) -> None:
        super().__init__(message)
        self.conflicts = conflicts


class NotAssertedError(ReasonerError):
    """A removal named a fact that is only inferred; remove the asserted facts it follows from instead."""
