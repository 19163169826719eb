"""Request -> Reply functions of the knowledge service (bus-free; the adapter and replay call them)."""

from __future__ import annotations

from collections.abc import Callable

from schemas import (
    DecodeError,
    ErrorCode,
    Keys,
    MapChanged,
    MapUpdate,
    OnDemandRequest,
    TosmError,
    decode,
    encode,
)
from schemas.keys import valid_chunk
from services.common.bus import Reply, Request, msgpack_encoding

from .core import KnowledgeCore
from .sparql_limits import SparqlLimits, check

__all__ = ["KnowledgeHandlers", "MAX_QUERY_BYTES"]

MAX_QUERY_BYTES = SparqlLimits().max_bytes


def _text(req: Request, what: str, limits: SparqlLimits) -> str:
    """The request's SPARQL text, refused before any parser sees it when it is over a limit."""
    if not req.payload:
        raise DecodeError(f"empty payload: send a {what} as UTF-8 text")
    if len(req.payload) > limits.max_bytes:
        raise DecodeError(f"{what} of {len(req.payload)} bytes exceeds the limit of {limits.max_bytes} bytes "
                          "(the site's --sparql-max-bytes)", ErrorCode.TOO_LARGE)
    try:
        text = req.payload.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DecodeError(f"{what} is not UTF-8 text: {exc}") from None
    check(text, limits, what=what.split()[-1])
    return text


def _param(req: Request, name: str) -> str:
    for part in req.parameters.split(";"):
        k, _, val = part.partition("=")
        if k.strip() == name:
            return val.strip()
    return ""


class KnowledgeHandlers:
    def __init__(self, core: KnowledgeCore, keys: Keys,
                 on_change: Callable[[MapChanged], None] = lambda _e: None,
                 limits: SparqlLimits | None = None) -> None:
        self.core = core
        self.keys = keys
        self.on_change = on_change
        self.limits = limits or SparqlLimits()

    def routes(self) -> dict[str, Callable[[Request], Reply]]:
        k = self.keys
        return {k.sparql: self.sparql, k.sparql_update: self.sparql_update, k.update: self.update,
                k.ondemand("*"): self.ondemand}

    def sparql(self, req: Request) -> Reply:
        text = _text(req, "SPARQL query", self.limits)
        accept = _param(req, "accept") or _param(req, "format")
        result = self.core.query(text, accept=accept)
        return Reply(ok=True, payload=result.body, encoding=result.media_type)

    def sparql_update(self, req: Request) -> Reply:
        text = _text(req, "SPARQL update", self.limits)
        ack, event = self.core.sparql_update(text)
        if ack.applied:
            self.on_change(event)
        return Reply(ok=True, payload=encode(ack), encoding=msgpack_encoding(ack.TYPE))

    def update(self, req: Request) -> Reply:
        upd = decode(req.payload, MapUpdate)
        ack, event = self.core.apply(upd)
        self.on_change(event)
        return Reply(ok=True, payload=encode(ack), encoding=msgpack_encoding(ack.TYPE))

    def ondemand(self, req: Request) -> Reply:
        prefix = self.keys.ondemand("")
        robot = req.key[len(prefix):] if req.key.startswith(prefix) else ""
        if not valid_chunk(robot):
            raise TosmError(f"ask {self.keys.ondemand('<robot>')} with one robot name", ErrorCode.BAD_REQUEST)
        assigned_at = since = None
        if req.payload:
            r = decode(req.payload, OnDemandRequest)
            if r.robot != robot:
                raise TosmError(f"payload robot {r.robot!r} differs from key robot {robot!r}", ErrorCode.BAD_REQUEST)
            assigned_at, since = r.assigned_at, r.since
        db = self.core.ondemand(robot, assigned_at) if since is None else self.core.ondemand_since(robot, since,
                                                                                                  assigned_at)
        return Reply(ok=True, payload=encode(db), encoding=msgpack_encoding(db.TYPE))
