"""Request -> Reply functions of the knowledge service (bus-free; the adapter and replay call them)."""

from __future__ import annotations

import time
from collections.abc import Callable

from schemas import (
    DecodeError,
    ErrorCode,
    Keys,
    KnowledgeRevision,
    MapChanged,
    MapUpdate,
    Message,
    OnDemandDatabase,
    OnDemandRequest,
    TosmError,
    decode,
    encode,
)
from schemas.codec import RowCache
from schemas.keys import valid_chunk
from services.common.bus import Reply, Request, msgpack_encoding
from services.common.logs import get_logger, kv

from .core import KnowledgeCore, UpdateEvaluator
from .sparql_limits import SparqlLimits, check
from .store import QueryResult

__all__ = ["KnowledgeHandlers", "MAX_QUERY_BYTES", "QueryRunner"]

QueryRunner = Callable[[str, str, float], QueryResult]  # (text, accept, time limit in s) -> result

MAX_QUERY_BYTES = SparqlLimits().max_bytes
log = get_logger("knowledge")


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
                 limits: SparqlLimits | None = None, run_query: QueryRunner | None = None,
                 update_changes: UpdateEvaluator | None = None, epoch: str = "") -> None:
        """`run_query` and `update_changes` run SPARQL elsewhere (the service's reader processes, with
        time limits); without them it runs here, in the caller's thread, untimed (replay, tests).
        `epoch` names this process in `revision` replies (the adapter draws one at each start)."""
        self.core = core
        self.epoch = epoch
        self.keys = keys
        self.on_change = on_change
        self.limits = limits or SparqlLimits()
        self.run_query = run_query or (lambda text, accept, _t: core.query(
            text, accept=accept, max_result_bytes=self.limits.max_result_bytes))
        self.update_changes = update_changes
        # each place and object record packed once, whichever robots' databases it is sent in
        # (a campus robot's 27k records, most of them in other robots' databases too); those of
        # the store's records file packed before the start (KnowledgeCore.packed_rows)
        self.rows: RowCache = core.packed_rows

    def time_limit(self, req: Request, limit: float) -> float:
        """The site's limit, or less when the asker says it will wait less (`timeout=SECONDS`):
        a query nobody waits for any more is stopped."""
        raw = _param(req, "timeout")
        if not raw:
            return limit
        try:
            asked = float(raw)
        except ValueError:
            asked = float("nan")
        if not asked > 0:
            raise TosmError(f"selector parameter timeout={raw!r} is not a positive number of seconds",
                            ErrorCode.BAD_REQUEST)
        return min(asked, limit)

    def routes(self) -> dict[str, Callable[[Request], Reply]]:
        k = self.keys
        return {k.sparql: self.sparql, k.sparql_update: self.sparql_update, k.update: self.update,
                k.ondemand("*"): self.ondemand, k.revision: self.revision}

    def sparql(self, req: Request) -> Reply:
        text = _text(req, "SPARQL query", self.limits)
        accept = _param(req, "accept") or _param(req, "format")
        result = self.run_query(text, accept, self.time_limit(req, self.limits.timeout_s))
        return Reply(ok=True, payload=result.body, encoding=result.media_type)

    def sparql_update(self, req: Request) -> Reply:
        text = _text(req, "SPARQL update", self.limits)
        ack, event = self.core.sparql_update(text, self.update_changes, request_id=_param(req, "request_id"))
        if event is not None:
            self.on_change(event)
        return Reply(ok=True, payload=encode(ack), encoding=msgpack_encoding(ack.TYPE))

    def update(self, req: Request) -> Reply:
        upd = decode(req.payload, MapUpdate)
        ack, event = self.core.apply_once(upd)
        if event is not None:  # None: a retry of a batch applied before, answered with its ack
            self.on_change(event)
        return Reply(ok=True, payload=encode(ack), encoding=msgpack_encoding(ack.TYPE))

    def revision(self, _req: Request, at: int | None = None) -> Reply:
        """The map's revision now: every update acknowledged before this reply is at or below it.
        `at`: the last revision the service numbered (its acks are sent after), read without the writer."""
        msg = KnowledgeRevision(revision=self.core.revision if at is None else at, epoch=self.epoch)
        return Reply(ok=True, payload=encode(msg), encoding=msgpack_encoding(msg.TYPE))

    def _ondemand_request(self, req: Request) -> tuple[str, float | None, int | None, int | None]:
        """(robot, assigned_at, since, min_revision) of an on-demand request."""
        prefix = self.keys.ondemand("")
        robot = req.key[len(prefix):] if req.key.startswith(prefix) else ""
        if not valid_chunk(robot):
            raise TosmError(f"ask {self.keys.ondemand('<robot>')} with one robot name", ErrorCode.BAD_REQUEST)
        if not req.payload:
            return robot, None, None, None
        r = decode(req.payload, OnDemandRequest)
        if r.robot != robot:
            raise TosmError(f"payload robot {r.robot!r} differs from key robot {robot!r}", ErrorCode.BAD_REQUEST)
        return robot, r.assigned_at, r.since, r.min_revision

    def ondemand(self, req: Request) -> Reply:
        robot, assigned_at, since, min_revision = self._ondemand_request(req)
        t0 = time.perf_counter()
        db = (self.core.ondemand(robot, assigned_at, min_revision) if since is None
              else self.core.ondemand_since(robot, since, assigned_at, min_revision))
        return self._reply(db, t0)

    def _reply(self, msg: Message, t0: float) -> Reply:
        """The encoded reply; a whole database is logged with what it cost (made, encoded), the
        figures a planner's wait for a new robot is made of."""
        t1 = time.perf_counter()
        payload = encode(msg, self.rows)
        if isinstance(msg, OnDemandDatabase):
            log.info("on-demand database", extra=kv(robot=msg.robot, revision=msg.revision, bytes=len(payload),
                                                    places=len(msg.places), objects=len(msg.objects),
                                                    made_ms=round((t1 - t0) * 1e3, 1),
                                                    encode_ms=round((time.perf_counter() - t1) * 1e3, 1)))
        return Reply(ok=True, payload=payload, encoding=msgpack_encoding(msg.TYPE))

    def ondemand_read(self, req: Request, numbered: int | None = None) -> Reply | None:
        """The reply to an on-demand request that the last committed state answers without the
        writer (`KnowledgeCore.ondemand_read`); None when the writer must answer it (`ondemand`)."""
        robot, assigned_at, since, min_revision = self._ondemand_request(req)
        if assigned_at is not None:
            return None  # a hypothetical task time: reasoned by the writer
        t0 = time.perf_counter()
        msg = self.core.ondemand_read(robot, since, min_revision, numbered)
        if msg is None:
            return None
        return self._reply(msg, t0)
