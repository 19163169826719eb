"""A queryable made by `serve` answers every query once, errors included, and taps its traffic."""

from __future__ import annotations

import threading
from typing import Any

import msgpack
import zenoh

from schemas import ErrorCode, ErrorReply, Keys, QueryTap, ReplyTap, TosmError, decode
from services.common.bus import Reply, Request, serve
from tests.conftest import wait_queryable


def echo_upper(req: Request) -> Reply:
    if req.payload == b"boom":
        raise RuntimeError("kaboom")
    if req.payload == b"typed":
        raise TosmError("no such robot 'r2d2'", ErrorCode.UNKNOWN_ROBOT)
    return Reply(ok=True, payload=req.payload.upper(), encoding="text/plain")


def _get(session: Any, key: str, payload: bytes) -> list[Any]:
    return list(session.get(key, payload=payload, timeout=5.0))


def test_replies_errors_and_taps(server_session: Any, client_session: Any, keys: Keys) -> None:
    key = f"{keys.namespace}/echo"
    taps: list[tuple[str, bytes]] = []
    done = threading.Event()

    def on_tap(s: Any) -> None:
        taps.append((str(s.key_expr), s.payload.to_bytes()))
        if len(taps) == 6:
            done.set()

    tap_sub = client_session.declare_subscriber(f"{keys.namespace}/_tap/**", on_tap)
    q = serve(server_session, keys, key, echo_upper, service="echo", instance="i1")
    wait_queryable(client_session, key)

    (ok,) = _get(client_session, key, b"abc")
    assert ok.ok is not None and ok.ok.payload.to_bytes() == b"ABC"

    (err,) = _get(client_session, key, b"boom")
    assert err.err is not None
    e = decode(err.err.payload.to_bytes(), ErrorReply)
    assert e.code is ErrorCode.INTERNAL and "kaboom" in e.message

    (err2,) = _get(client_session, key, b"typed")
    e2 = decode(err2.err.payload.to_bytes(), ErrorReply)
    assert e2.code is ErrorCode.UNKNOWN_ROBOT and "r2d2" in e2.message

    (again,) = _get(client_session, key, b"still")  # the service keeps serving after a failure
    assert again.ok.payload.to_bytes() == b"STILL"

    assert done.wait(5.0) or len(taps) >= 6
    queries = [decode(p, QueryTap) for k, p in taps if "/_tap/query/" in k]
    replies = [decode(p, ReplyTap) for k, p in taps if "/_tap/reply/" in k]
    assert [q.payload for q in queries][:3] == [b"abc", b"boom", b"typed"]
    assert [r.ok for r in replies][:3] == [True, False, False]
    assert {q.qid for q in queries} >= {r.qid for r in replies[:3]}
    tap_sub.undeclare()
    q.undeclare()


def test_plain_client_sees_error_encoding(server_session: Any, client_session: Any, keys: Keys) -> None:
    key = f"{keys.namespace}/echo"
    q = serve(server_session, keys, key, echo_upper, service="echo", instance="i1")
    wait_queryable(client_session, key)
    (err,) = list(client_session.get(key, payload=b"boom", timeout=5.0))
    assert str(err.err.encoding).startswith("application/msgpack")
    raw = msgpack.unpackb(err.err.payload.to_bytes())
    assert raw["_type"] == "tosm.ErrorReply" and raw["code"] == "internal"
    assert isinstance(zenoh.Encoding(str(err.err.encoding)), zenoh.Encoding)
    q.undeclare()
