"""Thin Zenoh helpers shared by every adapter: queryables that always answer, taps, publishing.

A handler is a plain function `Request -> Reply` (no zenoh types), so cores and replay can call it
without a bus. `serve()` turns it into a queryable that answers every query exactly once — with the
handler's reply, or with a typed error reply when the handler raises — and taps the query and the
reply onto `<ns>/_tap/...` so that a recorder sees them (subscribers cannot see queries).
"""

from __future__ import annotations

import dataclasses
import itertools
import threading
import time
import traceback
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any

from schemas import ErrorCode, ErrorReply, Keys, QueryTap, ReplyTap, ServiceInfo, TosmError, encode
from schemas.codec import MSGPACK

from .logs import get_logger, kv
from .revision_probe import ARRIVED

__all__ = ["Request", "Reply", "Handler", "Runner", "serve", "serve_info", "call", "error_reply", "msgpack_encoding",
           "Publisher"]

log = get_logger("bus")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Request:
    key: str
    payload: bytes = b""
    encoding: str = ""
    parameters: str = ""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Reply:
    ok: bool
    payload: bytes
    encoding: str
    key: str | None = None  # reply key; default: the queryable's key


Handler = Callable[[Request], Reply]


def msgpack_encoding(type_name: str) -> str:
    return f"{MSGPACK};{type_name}"


def error_reply(code: ErrorCode, message: str, key: str = "") -> Reply:
    return Reply(ok=False, payload=encode(ErrorReply(code=code, message=message, key=key)),
                 encoding=msgpack_encoding(ErrorReply.TYPE))


def call(handler: Handler, request: Request) -> Reply:
    """Run a handler; exceptions become typed error replies (the service never dies of a request)."""
    try:
        return handler(request)
    except TosmError as exc:
        return error_reply(exc.code, exc.message, request.key)
    except Exception as exc:  # noqa: BLE001 - the boundary: log it, answer, keep serving
        log.error("handler failed", extra=kv(key=request.key, error=repr(exc), tb=traceback.format_exc()))
        return error_reply(ErrorCode.INTERNAL, f"internal error while handling {request.key}: {exc!r}", request.key)


class _Counter:
    def __init__(self) -> None:
        self._it = itertools.count(1)
        self._lock = threading.Lock()

    def next(self) -> int:
        with self._lock:
            return next(self._it)


_QIDS = _Counter()
_SEQ = _Counter()  # handling order of the requests of serialised services


Runner = Callable[[Handler, Request], "tuple[Reply, int]"]


def serve(session: Any, keys: Keys, key: str, handler: Handler, *, service: str, instance: str,
          complete: bool = True, lock: threading.Lock | None = None, runner: Runner | None = None,
          executor: Executor | None = None) -> Any:
    """Declare a queryable on `key` that answers with `handler` and taps its traffic.

    With `lock` (one per service, shared by its queryables) requests are handled one at a time and
    each reply tap carries the sequence number of its handling, so replay can follow the order in
    which the service's state changed. A `runner` instead calls the handler itself and says which
    sequence number the reply has (a service that orders its requests in its own way). With an
    `executor` the handling runs there, off Zenoh's callback thread (which would otherwise hold
    the next query on this key until this one is answered)."""
    import zenoh

    counter = _QIDS  # one sequence per process: qids are unique across all of its queryables

    def on_query(query: Any) -> None:
        arrived = time.monotonic()
        qid = f"{instance}-{counter.next()}"
        payload = query.payload.to_bytes() if query.payload is not None else b""
        enc = str(query.encoding) if query.encoding is not None else ""
        qkey = str(query.key_expr)
        if "*" in qkey or "$" in qkey:  # a wildcard query: answer on our own (concrete) key if we have one
            qkey = key if "*" not in key else qkey
        req = Request(key=qkey, payload=payload, encoding=enc, parameters=str(query.parameters))
        _put(session, keys.tap("query", qkey), encode(QueryTap(qid=qid, key=qkey, parameters=req.parameters, payload=payload,
                                             encoding=enc, service=service)), QueryTap.TYPE)
        if executor is None:
            answer(query, req, qid, qkey, arrived)
        else:
            try:
                executor.submit(answer, query, req, qid, qkey, arrived)
            except RuntimeError:  # shut down: the service is stopping
                answer_now(query, error_reply(ErrorCode.UNAVAILABLE, f"{service} is stopping", qkey), qid, qkey, 0)

    def answer(query: Any, req: Request, qid: str, qkey: str, arrived: float) -> None:
        token = ARRIVED.set(arrived)  # a revision check that started after this answers for it
        try:
            if runner is not None:
                reply, seq = runner(handler, req)
            elif lock is None:
                reply = call(handler, req)
                seq = 0
            else:
                with lock:
                    reply = call(handler, req)
                    seq = _SEQ.next()
        finally:
            ARRIVED.reset(token)
        answer_now(query, reply, qid, qkey, seq)

    def answer_now(query: Any, reply: Reply, qid: str, qkey: str, seq: int) -> None:
        try:
            if reply.ok:
                query.reply(reply.key or qkey, reply.payload, encoding=zenoh.Encoding(reply.encoding))
            else:
                query.reply_err(reply.payload, encoding=zenoh.Encoding(reply.encoding))
        except zenoh.ZError as exc:
            log.warning("could not send reply", extra=kv(key=qkey, error=str(exc)))
        _put(session, keys.tap("reply", qkey), encode(ReplyTap(qid=qid, key=qkey, ok=reply.ok, payload=reply.payload,
                                             encoding=reply.encoding, service=service, seq=seq)), ReplyTap.TYPE)

    return session.declare_queryable(key, on_query, complete=complete)


def serve_info(session: Any, keys: Keys, service: str, instance: str,
               info: Callable[[], ServiceInfo] | None = None) -> Any:
    """Declare `<ns>/info/<service>/<instance>`, answering with `info()` (asked at each query, so
    that a revision is current) or with the bare service and instance."""

    def describe() -> ServiceInfo:
        return info() if info is not None else ServiceInfo(service=service, instance=instance)

    def handler(_req: Request) -> Reply:
        msg = describe()
        return Reply(ok=True, payload=encode(msg), encoding=msgpack_encoding(msg.TYPE))

    return serve(session, keys, keys.info(service, instance), handler, service=service, instance=instance)


def _put(session: Any, key: str, payload: bytes, type_name: str) -> None:
    import zenoh

    try:
        session.put(key, payload, encoding=zenoh.Encoding(msgpack_encoding(type_name)),
                    congestion_control=zenoh.CongestionControl.BLOCK)
    except zenoh.ZError as exc:
        log.warning("tap put failed", extra=kv(key=key, error=str(exc)))


class Publisher:
    """Puts messages with their schema in the encoding and BLOCK congestion control (state that
    tests and robots depend on must not be dropped)."""

    def __init__(self, session: Any) -> None:
        self._session = session

    def put(self, key: str, msg: Any) -> None:
        _put(self._session, key, encode(msg), msg.TYPE)
