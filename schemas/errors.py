"""Error codes that cross the bus, and the exception root every service derives from."""

from __future__ import annotations

import enum

__all__ = ["ErrorCode", "TosmError", "DecodeError"]


class ErrorCode(enum.StrEnum):
    BAD_REQUEST = "bad_request"  # well-formed bytes, wrong content
    DECODE_ERROR = "decode_error"  # not msgpack / not UTF-8 / not a map
    WRONG_TYPE = "wrong_type"  # a type tag other than the key's message type
    WRONG_VERSION = "wrong_version"  # a version this build does not speak
    TOO_LARGE = "too_large"
    UNKNOWN_ROBOT = "unknown_robot"
    UNKNOWN_INDIVIDUAL = "unknown_individual"
    INVALID_SPARQL = "invalid_sparql"
    INCONSISTENT = "inconsistent"  # the change would contradict the ontology
    NOT_FOUND = "not_found"
    UNAVAILABLE = "unavailable"  # a service this one needs did not answer
    FORBIDDEN = "forbidden"
    TIMEOUT = "timeout"
    STALE = "stale"  # asked for a revision newer than the service has (min_revision)
    INTERNAL = "internal"


class TosmError(Exception):
    """Root of tosmnav's exceptions; carries the code that goes on the wire."""

    code: ErrorCode = ErrorCode.INTERNAL

    def __init__(self, message: str, code: ErrorCode | None = None) -> None:
        super().__init__(message)
        if code is not None:
            self.code = code

    @property
    def message(self) -> str:
        return str(self.args[0]) if self.args else ""


class DecodeError(TosmError, ValueError):
    """Bytes that are not a valid message of the expected type."""

    code = ErrorCode.DECODE_ERROR
