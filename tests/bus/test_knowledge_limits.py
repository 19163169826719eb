"""SPARQL limits over the bus: the asker's `?timeout=` stops its query, writes and small reads go on
beside a slow read, and every reply tap is numbered in the order the map changed in."""

from __future__ import annotations

import threading
import time
from functools import cache
from typing import Any

import zenoh

from schemas import (
    ChangeKind,
    DoorState,
    ErrorCode,
    ErrorReply,
    Keys,
    MapChange,
    MapUpdate,
    ReplyTap,
    UpdateAck,
    decode,
    encode,
)
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.knowledge.sparql_limits import SparqlLimits
from tests.conftest import wait_queryable, wait_subscriber

SPARQL = zenoh.Encoding("application/sparql-query")
# three copies of the map joined: 10^11 rows and more, so it runs into every time limit on any machine
CARTESIAN = b"SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }"
DOOR = b"SELECT ?s WHERE { <https://w3id.org/tosmnav/tosm#hingeddoor102> <https://w3id.org/tosmnav/tosm#doorState> ?s }"


@cache
def _site() -> str:
    return resolve_site("paper").turtle


def _err(reply: Any) -> ErrorReply:
    assert reply.err is not None, reply.ok.payload.to_bytes()[:200]
    return decode(reply.err.payload.to_bytes(), ErrorReply)


def test_timeouts_writes_beside_slow_reads_and_numbered_taps(server_session: Any, client_session: Any,
                                                             keys: Keys) -> None:
    core = KnowledgeCore(_site(), site_name="paper")
    handles = knowledge_setup(core, keys, limits=SparqlLimits(timeout_s=20.0))(server_session, "k1")
    taps: list[ReplyTap] = []
    sub = client_session.declare_subscriber(f"{keys.namespace}/_tap/reply/**",
                                            lambda s: taps.append(decode(s.payload.to_bytes(), ReplyTap)))
    try:
        wait_queryable(client_session, keys.sparql)
        wait_subscriber(server_session, f"{keys.namespace}/_tap/reply/{keys.sparql}")
        # the asker waits 0.5 s: its query is stopped then, not at the site's 20 s
        t0 = time.perf_counter()
        (r,) = list(client_session.get(f"{keys.sparql}?timeout=0.5", payload=CARTESIAN, encoding=SPARQL, timeout=30))
        assert _err(r).code is ErrorCode.TIMEOUT and time.perf_counter() - t0 < 3
        (r,) = list(client_session.get(f"{keys.sparql}?timeout=soon", payload=DOOR, encoding=SPARQL, timeout=10))
        assert _err(r).code is ErrorCode.BAD_REQUEST and "timeout='soon'" in _err(r).message
        pool = handles[0].pool
        assert pool.replaced <= 1 and pool.wait_ready(2, 60)  # the stopped query's reader was replaced

        slow: list[Any] = []
        th = threading.Thread(target=lambda: slow.extend(client_session.get(
            f"{keys.sparql}?timeout=6", payload=CARTESIAN, encoding=SPARQL, timeout=30)))
        th.start()
        t0 = time.perf_counter()
        upd = MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor102", state=DoorState.CLOSED),))
        (w,) = list(client_session.get(keys.update, payload=encode(upd), timeout=10))
        ack = decode(w.ok.payload.to_bytes(), UpdateAck)
        write_s = time.perf_counter() - t0
        (d,) = list(client_session.get(keys.sparql, payload=DOOR, encoding=SPARQL, timeout=10))
        beside = time.perf_counter() - t0
        th.join(40)
        assert ack.revision == 1 and b"closed" in d.ok.payload.to_bytes()
        assert slow and _err(slow[0]).code is ErrorCode.TIMEOUT
        assert write_s < 2.0 and beside < 3.0, (write_s, beside)  # neither waited for the 6 s query
    finally:
        sub.undeclare()
        for h in handles:
            h.undeclare()
    numbered = [t for t in taps if t.seq > 0]
    assert len({t.seq for t in numbered}) == len(numbered)  # one number each
    by_key = {t.key: t.seq for t in numbered if t.ok}
    write_seq = next(t.seq for t in numbered if t.key == keys.update)
    door_seq = max(t.seq for t in numbered if t.key == keys.sparql and t.ok)
    assert door_seq > write_seq and by_key
