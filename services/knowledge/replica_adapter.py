"""Zenoh adapter of a knowledge read replica (`tosmnav knowledge --replica`).

Declares `<ns>/knowledge/replica/<instance>/{sparql,ondemand/*,update,sparql-update,status}` and
`<ns>/info/knowledge-replica/<instance>` (queryables), subscribes to `<ns>/knowledge/events`, puts
its status on `<ns>/knowledge/replica/<instance>/events` after each catch-up, and holds `<ns>/alive/knowledge-replica/<instance>`. It never declares the primary's keys: Zenoh gives
a query to one complete queryable, and the primary's keys keep read-your-writes for every client.

SPARQL runs in reader processes (readers.py) with the primary's limits, time limit included. The
snapshot is what the primary already serves: CONSTRUCT queries (in ordered pages) of its T-box and
asserted graphs between two asks of its revision (`info/knowledge/*`), retried until the two agree. The
replica reasons the snapshot itself. A read with `min_revision` newer than the replica waits up
to `wait_s` for the delta, then goes to the primary (which answers STALE if it has not got there
either). Writes are refused with an error naming the primary's keys.
"""

from __future__ import annotations

import queue
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from schemas import (
    DecodeError,
    ErrorCode,
    Keys,
    MapChanged,
    OnDemandRequest,
    ServiceInfo,
    TosmError,
    decode,
    encode,
)
from schemas.keys import valid_chunk
from schemas.replica import REPLICA_SERVICE, ReplicaStatus, SnapshotPage, SnapshotRequest, replica_key
from services.common.bus import Publisher, Reply, Request, msgpack_encoding, serve, serve_info
from services.common.client import SPARQL_QUERY, NoReply, request_bytes, service_infos
from services.common.logs import get_logger, kv

from . import vocab as v
from .handlers import _param, _text
from .reader_worker import Commit
from .readers import ReaderPool
from .replica import Follower, Snapshot, read_graph, read_snapshot
from .sparql_limits import SparqlLimits

__all__ = ["replica_setup"]

log = get_logger("knowledge-replica")

SNAPSHOT_TRIES = 10


class _Stop:
    """Stops following, the read threads and the reader processes (undeclared after the queryables)."""

    def __init__(self, stop: threading.Event, q: queue.SimpleQueue[MapChanged | None],
                 executor: ThreadPoolExecutor, pool: ReaderPool) -> None:
        self.stop, self.q, self.executor, self.pool = stop, q, executor, pool

    def undeclare(self) -> None:
        self.stop.set()
        self.q.put(None)
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.pool.close()


def _min_revision(req: Request) -> int | None:
    raw = _param(req, "min_revision")
    if not raw:
        return None
    try:
        return int(raw)
    except ValueError:
        raise TosmError(f"selector parameter min_revision={raw!r} is not a revision number", ErrorCode.BAD_REQUEST) from None


def _timeout(req: Request, limit: float) -> float:
    """The site's query time limit, or less when the asker says `timeout=S` (as on the primary)."""
    raw = _param(req, "timeout")
    try:
        asked = float(raw) if raw else limit
    except ValueError:
        asked = float("nan")
    if not asked > 0:
        raise TosmError(f"selector parameter timeout={raw!r} is not a positive number of seconds", ErrorCode.BAD_REQUEST)
    return min(asked, limit)


def _wait(req: Request, most: float) -> float:
    raw = _param(req, "wait")
    if not raw:
        return most
    try:
        asked = float(raw)
    except ValueError:
        asked = float("nan")
    if not asked >= 0:
        raise TosmError(f"selector parameter wait={raw!r} is not a number of seconds", ErrorCode.BAD_REQUEST)
    return min(asked, most)


def _wait_primary(session: Any, keys: Keys, timeout: float) -> None:
    """Until a primary's liveliness token is seen (a replica may start first, or just before its
    session's routes are known), at most `timeout` seconds."""
    seen = threading.Event()
    token = session.liveliness().declare_subscriber(keys.alive("knowledge", "*"), lambda _s: seen.set(),
                                                    history=True)
    try:
        if not seen.wait(timeout):
            raise TosmError(f"no knowledge primary is live on {keys.alive('knowledge', '*')} after {timeout:g} s: "
                            "start it first (a replica follows the namespace's primary)", ErrorCode.UNAVAILABLE)
    finally:
        token.undeclare()


def replica_setup(keys: Keys, *, limits: SparqlLimits | None = None, readers: int = 2, wait_s: float = 1.0,
                  check_s: float = 2.0, timeout_s: float = 30.0) -> Any:
    lim = limits or SparqlLimits()

    def setup(session: Any, instance: str) -> list[Any]:
        def rk(leaf: str) -> str:
            return replica_key(keys.namespace, instance, leaf)

        def primary_info() -> ServiceInfo:
            infos = service_infos(session, keys, "knowledge", timeout=timeout_s)
            if not infos:
                raise TosmError(f"no knowledge primary answers {keys.info('knowledge', '*')}: start it first",
                                ErrorCode.UNAVAILABLE)
            return max(infos, key=lambda i: i.revision)

        def sparql_primary(text: str) -> bytes:
            return request_bytes(session, keys.sparql, text.encode(), SPARQL_QUERY, timeout_s)[0]

        def construct(graph: str) -> str:
            return read_graph(sparql_primary, graph)

        def ask_page(req: SnapshotRequest) -> SnapshotPage:
            body, _enc = request_bytes(session, keys.snapshot, encode(req), msgpack_encoding(SnapshotRequest.TYPE),
                                       timeout_s)
            return decode(body, SnapshotPage)

        def fetch() -> Snapshot:
            try:
                return read_snapshot(ask_page)
            except NoReply as exc:
                if exc.code is not ErrorCode.UNAVAILABLE:
                    raise
                log.info("the primary has no snapshot key: copying its graphs by SPARQL", extra=kv(instance=instance))
            for _ in range(SNAPSHOT_TRIES):
                before = primary_info()
                tbox, asserted = construct(v.G_TBOX), construct(v.G_ASSERTED)
                after = primary_info()
                if before.revision == after.revision:
                    return Snapshot(revision=after.revision, site=after.site, tbox=tbox, asserted=asserted)
            raise TosmError(f"the primary's map changed during each of {SNAPSHOT_TRIES} snapshots; try again when "
                            "it is quieter", ErrorCode.UNAVAILABLE)

        events: queue.SimpleQueue[MapChanged | None] = queue.SimpleQueue()

        def on_event(sample: Any) -> None:
            try:
                events.put(decode(bytes(sample.payload.to_bytes()), MapChanged))
            except DecodeError as exc:
                log.warning("undecodable MapChanged ignored", extra=kv(key=str(sample.key_expr), error=exc.message))

        sub = session.declare_subscriber(keys.events, on_event)  # before the snapshot: no delta falls between
        _wait_primary(session, keys, timeout_s)

        def to_readers(commit: Commit) -> None:
            pool.commit([commit])

        follower = Follower(fetch, on_commit=to_readers, on_swap=lambda core: pool.reload(core.revision))
        # SPARQL runs in reader processes, as on the primary: time limits, and no query holds up a delta
        pool = ReaderPool(lambda: follower.core.snapshot(), size=readers)
        pool.start(follower.revision)
        pool.wait_ready(readers, 60)
        log.info("replica loaded", extra=kv(instance=instance, revision=follower.revision, site=follower.site))
        stop = threading.Event()
        pub = Publisher(session)

        def current() -> ReplicaStatus:
            return ReplicaStatus(instance=instance, primary=keys.update, revision=follower.revision,
                                 applied=follower.applied, catch_ups=follower.catch_ups,
                                 last_catch_up=follower.last_catch_up, forwarded=follower.forwarded,
                                 served=follower.served)

        def catch_up(reason: str) -> None:
            log.warning("catching up from the primary", extra=kv(instance=instance, reason=reason))
            old, new = follower.catch_up(reason)
            log.info("caught up", extra=kv(instance=instance, reason=reason, revision_before=old, revision=new))
            pub.put(rk("events"), current())

        def follow() -> None:
            last_delta = time.monotonic()
            next_check = last_delta + check_s
            while not stop.is_set():
                try:
                    ev = events.get(timeout=max(next_check - time.monotonic(), 0.0))
                except queue.Empty:
                    ev = None
                if stop.is_set():
                    return
                try:
                    reason = follower.follow(ev) if ev is not None else None
                    if ev is not None:
                        last_delta = time.monotonic()  # after applying it: a slow apply is not a silence
                    if reason is None and time.monotonic() >= next_check:  # also while deltas come in
                        next_check = time.monotonic() + check_s
                        # ahead matters only once the deltas stopped: none waiting, none for check_s
                        quiet = events.empty() and time.monotonic() - last_delta >= check_s
                        reason = follower.behind(primary_info().revision, quiet=quiet)
                    if reason is not None:
                        catch_up(reason)
                except TosmError as exc:  # the primary did not answer: try again at the next check
                    log.warning("cannot reach the primary", extra=kv(instance=instance, error=exc.message))

        threading.Thread(target=follow, daemon=True, name="replica-follow").start()

        def fresh(req: Request, min_revision: int | None) -> bool:
            """False when the asker wants a revision this replica did not reach in time (the
            replica's wait, or less when the asker says `wait=S`)."""
            if min_revision is None or follower.wait_for(min_revision, _wait(req, wait_s)):
                return True
            follower.count_forward()
            log.info("forwarding a read to the primary",
                     extra=kv(instance=instance, min_revision=min_revision, revision=follower.revision))
            return False

        def sparql(req: Request) -> Reply:
            text = _text(req, "SPARQL query", lim)
            accept = _param(req, "accept") or _param(req, "format")
            wanted = _min_revision(req)
            if not fresh(req, wanted):
                primary = primary_info().revision  # the primary's SPARQL takes no min_revision: check it here
                if wanted is not None and primary < wanted:
                    raise TosmError(f"the map is at revision {primary} on the primary and {follower.revision} here; "
                                    f"revision {wanted} was asked for, which the primary has not acknowledged",
                                    ErrorCode.STALE)
                sel = keys.sparql + (f"?{req.parameters}" if req.parameters else "")
                body, enc = request_bytes(session, sel, req.payload, SPARQL_QUERY, timeout_s)
                return Reply(ok=True, payload=body, encoding=f"{enc};forwarded")
            result, rev = pool.query_at(text, accept=accept, timeout=_timeout(req, lim.timeout_s),
                                        max_result_bytes=lim.max_result_bytes)
            follower.count_served()
            return Reply(ok=True, payload=result.body, encoding=f"{result.media_type};revision={rev}")

        def ondemand(req: Request) -> Reply:
            robot = req.key.rsplit("/", 1)[-1] if req.key.startswith(rk("ondemand/")) else ""
            if not valid_chunk(robot):
                raise TosmError(f"ask {rk('ondemand/<robot>')} with one robot name", ErrorCode.BAD_REQUEST)
            r = decode(req.payload, OnDemandRequest) if req.payload else OnDemandRequest(robot=robot)
            if r.robot != robot:
                raise TosmError(f"payload robot {r.robot!r} differs from key robot {robot!r}", ErrorCode.BAD_REQUEST)
            if not fresh(req, r.min_revision):
                body, enc = request_bytes(session, keys.ondemand(robot), req.payload,
                                          msgpack_encoding(OnDemandRequest.TYPE), timeout_s)
                return Reply(ok=True, payload=body, encoding=enc)
            db = follower.ondemand(robot, r.assigned_at, r.since, r.min_revision)
            follower.count_served()
            return Reply(ok=True, payload=encode(db), encoding=msgpack_encoding(db.TYPE))

        def refuse(req: Request) -> Reply:
            raise TosmError(f"{instance} is a read replica of the knowledge service and takes no writes: send them "
                            f"to the primary, {keys.update} (typed) or {keys.sparql_update} (SPARQL)",
                            ErrorCode.FORBIDDEN)

        def status(_req: Request) -> Reply:
            msg = current()
            return Reply(ok=True, payload=encode(msg), encoding=msgpack_encoding(msg.TYPE))

        # reads that wait for a delta wait off Zenoh's callback thread, which delivers the deltas
        threads = ThreadPoolExecutor(max_workers=4 * readers + 4, thread_name_prefix="replica")
        out: list[Any] = [sub, _Stop(stop, events, threads, pool)]
        for leaf, fn, ex in (("sparql", sparql, threads), ("ondemand/*", ondemand, threads), ("update", refuse, None),
                             ("sparql-update", refuse, None), ("status", status, None)):
            out.append(serve(session, keys, rk(leaf), fn, service=REPLICA_SERVICE, instance=instance, executor=ex))
        out.append(serve_info(session, keys, REPLICA_SERVICE, instance, lambda: ServiceInfo(
            service=REPLICA_SERVICE, instance=instance, site=follower.site, revision=follower.revision)))
        return out

    return setup
