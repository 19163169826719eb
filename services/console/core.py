"""Access, errors and requests of the console, without I/O.

The console asks the bus with its own identity, so it applies the bus's access rules itself:
readers read (the map, SPARQL queries, plans, tasks, events), operators also submit and cancel
tasks, admins also send SPARQL Update. Without tokens the console is open to whoever reaches its
loopback port, as the bus is without an ACL; browsers on other origins are still refused (see
`web`). A request body is parsed into a schema message here, so that a wrong field, type or name
is a 400 with the reason before anything reaches the bus.
"""

from __future__ import annotations

import enum
import hmac
from collections.abc import Iterable, Mapping
from typing import Any

from schemas import ErrorCode, PlanRequest, TosmError
from schemas.codec import from_wire
from schemas.fleet import SubmitRequest
from schemas.keys import valid_chunk
from services.viz.bus_json import jsonable, message_json

__all__ = ["Role", "Access", "NoToken", "parse_auth", "HTTP_STATUS", "http_status", "error_body", "jsonable",
           "message_json", "submit_from_json", "plan_from_json", "check_name", "MAX_BODY"]

MAX_BODY = 1 << 20  # bytes of a JSON request body (a task is a few hundred)


class Role(enum.IntEnum):
    """Each role may do what the ones below it may."""

    READER = 1
    OPERATOR = 2
    ADMIN = 3


# the bus's error codes as HTTP statuses (ErrorReply.code -> status)
HTTP_STATUS: dict[ErrorCode, int] = {
    ErrorCode.BAD_REQUEST: 400, ErrorCode.DECODE_ERROR: 400, ErrorCode.WRONG_TYPE: 400,
    ErrorCode.WRONG_VERSION: 400, ErrorCode.INVALID_SPARQL: 400, ErrorCode.TOO_LARGE: 413,
    ErrorCode.UNKNOWN_ROBOT: 404, ErrorCode.UNKNOWN_INDIVIDUAL: 404, ErrorCode.NOT_FOUND: 404,
    ErrorCode.INCONSISTENT: 409, ErrorCode.STALE: 409, ErrorCode.FORBIDDEN: 403,
    ErrorCode.UNAVAILABLE: 503, ErrorCode.TIMEOUT: 504, ErrorCode.INTERNAL: 500,
}


def http_status(code: ErrorCode) -> int:
    return HTTP_STATUS.get(code, 500)


def error_body(code: ErrorCode, message: str) -> dict[str, str]:
    return {"code": code.value, "message": message}


def parse_auth(specs: Iterable[str]) -> dict[str, Role]:
    """`TOKEN` (an admin) or `ROLE:TOKEN` (reader, operator, admin), each at least 16 characters."""
    out: dict[str, Role] = {}
    for spec in specs:
        role_name, sep, token = spec.partition(":")
        if not sep:
            role_name, token = "admin", spec
        try:
            role = Role[role_name.upper()]
        except KeyError:
            raise TosmError(f"--auth {role_name}:...: the role must be reader, operator or admin",
                            ErrorCode.BAD_REQUEST) from None
        if len(token) < 16 or any(c.isspace() for c in token):
            raise TosmError(f"--auth {role_name}: a token needs at least 16 characters and no spaces "
                            "(make one with: python -c 'import secrets; print(secrets.token_urlsafe())')",
                            ErrorCode.BAD_REQUEST)
        out[token] = role
    return out


class NoToken(TosmError):
    """A request without a token the console knows (HTTP 401, where a weak role is 403)."""

    code = ErrorCode.FORBIDDEN


class Access:
    """Who a request is, from its `Authorization: Bearer TOKEN` header."""

    def __init__(self, tokens: Mapping[str, Role] | None = None) -> None:
        self._tokens = dict(tokens or {})

    @property
    def open(self) -> bool:
        return not self._tokens

    def role(self, authorization: str | None) -> Role | None:
        """The role of the header's token; None when it names none (ADMIN when the console is open)."""
        if self.open:
            return Role.ADMIN
        scheme, _, token = (authorization or "").partition(" ")
        if scheme.lower() != "bearer" or not token:
            return None
        token = token.strip()
        found: Role | None = None
        for known, role in self._tokens.items():  # compare every token in constant time
            if hmac.compare_digest(known.encode(), token.encode()):
                found = role
        return found

    def check(self, authorization: str | None, needed: Role) -> TosmError | None:
        """None when allowed; otherwise the error to answer with (no token: 401, too weak: 403)."""
        role = self.role(authorization)
        if role is None:
            return NoToken("this console needs a token: send the header `Authorization: Bearer TOKEN`")
        if role < needed:
            return TosmError(f"a {role.name.lower()} may not do this: it needs the {needed.name.lower()} role",
                             ErrorCode.FORBIDDEN)
        return None


def check_name(value: Any, field: str) -> None:
    if not valid_chunk(value):
        raise TosmError(f"{field}: {str(value)[:80]!r} is not a name of the map (letters, digits, '_', '.', '-', "
                        "at most 256)", ErrorCode.BAD_REQUEST)


_NAME_FIELDS = ("robot", "goal", "stuff", "pickup", "region", "start")


def _checked(obj: Any, cls: type[Any], allowed: frozenset[str]) -> Any:
    if not isinstance(obj, dict):
        raise TosmError(f"the body must be a JSON object with the fields of {cls.TYPE}", ErrorCode.BAD_REQUEST)
    unknown = sorted(set(obj) - allowed)
    if unknown:
        raise TosmError(f"unknown field {unknown[0]!r}; the fields are: {', '.join(sorted(allowed))}",
                        ErrorCode.BAD_REQUEST)
    body = {k: v for k, v in obj.items() if v not in (None, "") or k == "robot"}
    if isinstance(body.get("places"), str):  # a comma-separated list, as on the command line
        body["places"] = [p for p in body["places"].split(",") if p]
    msg = from_wire(cls, body)  # types, enums and required fields, each refused with the field's name
    for f in _NAME_FIELDS:
        v = getattr(msg, f, None)
        if v:
            check_name(v, f)
    for i, p in enumerate(msg.places):
        check_name(p, f"places[{i}]")
    return msg


_SUBMIT_FIELDS = frozenset({"task", "robot", "goal", "stuff", "pickup", "places", "region", "return_home",
                            "assigned_at", "priority", "id", "deadline"})
_PLAN_FIELDS = frozenset({"task", "robot", "goal", "stuff", "pickup", "places", "region", "return_home",
                          "assigned_at", "start", "backend"})


def submit_from_json(obj: Any) -> SubmitRequest:
    """A task for the fleet from a JSON body; `robot` empty or absent lets the dispatcher choose."""
    msg: SubmitRequest = _checked(obj, SubmitRequest, _SUBMIT_FIELDS)
    if msg.id:
        check_name(msg.id, "id")
    return msg


def plan_from_json(obj: Any) -> PlanRequest:
    """A dry-run plan for one robot from a JSON body."""
    msg: PlanRequest = _checked(obj, PlanRequest, _PLAN_FIELDS)
    if not msg.robot:
        raise TosmError("robot: a plan is for one robot (see /api/robots)", ErrorCode.BAD_REQUEST)
    check_name(msg.backend, "backend")
    return msg
