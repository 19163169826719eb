"""The planner's exceptions: raised only for misuse or corrupt input, never for an expected outcome.

An expected outcome (no route, a refused request) is a `PlanReply` with a status and a reason.
"""

from __future__ import annotations

from schemas.errors import ErrorCode, TosmError

__all__ = ["PlannerError", "BadRequest", "BackendUnavailable", "PddlSyntaxError"]


class PlannerError(TosmError):
    """Root of the planner's exceptions."""

    code = ErrorCode.INTERNAL


class BadRequest(PlannerError, ValueError):
    """A request the planner refuses (unknown place, missing goal, ...); the message says why."""

    code = ErrorCode.BAD_REQUEST


class BackendUnavailable(PlannerError, LookupError):
    """An unknown back-end name, or one whose optional package is not installed."""

    code = ErrorCode.UNAVAILABLE


class PddlSyntaxError(PlannerError, ValueError):
    """PDDL text the planner's own small reader cannot parse."""

    code = ErrorCode.BAD_REQUEST
