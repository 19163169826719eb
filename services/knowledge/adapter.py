"""Zenoh adapter of the knowledge service.

Declares: `<ns>/knowledge/sparql`, `<ns>/knowledge/sparql-update`, `<ns>/knowledge/update`,
`<ns>/knowledge/ondemand/*`, `<ns>/knowledge/revision`, `<ns>/knowledge/snapshot` (for read replicas:
snapshots.py) (queryables), `<ns>/info/knowledge/<instance>`
(queryable), puts `<ns>/knowledge/events`, and the liveliness token `<ns>/alive/knowledge/<instance>`.

State-changing requests (updates, SPARQL updates) and on-demand builds are handled one at a
time; on-demand fetches the last committed state answers, and the revision key, are answered
beside them without the writer (KnowledgeCore.ondemand_read); SPARQL reads run beside them in
reader processes (readers.py), with time and size limits. Every reply tap carries the sequence number of its place in the
order the map changed in (readers.py says how reads get theirs), so replay follows that order.
"""

from __future__ import annotations

import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from schemas import Keys, ServiceInfo, decode, encode
from schemas.replica import SnapshotRequest
from services.common.bus import Handler, Publisher, Reply, Request, call, msgpack_encoding, serve, serve_info
from services.common.logs import get_logger, kv

from . import gcpolicy
from .core import KnowledgeCore
from .handlers import KnowledgeHandlers
from .quiet import Quiet
from .reader_worker import Commit
from .readers import ReaderPool
from .snapshots import SnapshotPages, store_graphs
from .sparql_limits import SparqlLimits
from .store import QueryResult
from .terms import Triple

__all__ = ["knowledge_setup"]

log = get_logger("knowledge")
_WRITER = Reply(ok=False, payload=b"", encoding="")  # "the writer answers this one", never sent
SLOW_S = 0.1  # a request that held or waited for the writer longer is logged, with how long each
PREPARE_QUIET_S = 0.5  # the writer idle this long after live: build what the first update needs
PREPARE_LATEST_S = 20.0  # or this long after live, busy or not


class _Flush:
    """At shutdown, after the last update, write the persistent store to disk."""

    def __init__(self, core: KnowledgeCore, lock: threading.Lock) -> None:
        self.core, self.lock = core, lock

    def undeclare(self) -> None:
        with self.lock:
            self.core.flush()


class _Pauses:
    """The collector's pauses while the service serves: each one over 20 ms logged (a warning,
    after the request it fell in), and a summary at shutdown (the longest, how many)."""

    def __init__(self) -> None:
        self.stats = gcpolicy.PauseStats().install()

    def log_long(self) -> None:
        for generation, ms, cpu_ms, at in self.stats.take_long():
            log.warning("collector pause", extra=kv(generation=generation, ms=round(ms, 2), cpu_ms=round(cpu_ms, 2),
                                                    at=round(at, 6)))

    def undeclare(self) -> None:
        self.stats.remove()
        self.log_long()
        log.info("collector pauses", extra=kv(**self.stats.summary()))


class _PoolHandle:
    """Stops the read threads and the reader processes when the service tears its declarations down."""

    def __init__(self, pool: ReaderPool, executor: ThreadPoolExecutor) -> None:
        self.pool = pool
        self.executor = executor

    def undeclare(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.pool.close()


def knowledge_setup(core: KnowledgeCore, keys: Keys, service: str = "knowledge", *,
                    limits: SparqlLimits | None = None, readers: int = 2, pool: ReaderPool | None = None) -> Any:
    """`pool`: readers already started from the core's store at its revision (while it loaded)."""
    lim = limits or SparqlLimits()
    if pool is not None and pool.revision != core.revision:
        raise ValueError(f"the readers were started at revision {pool.revision}, the map is at {core.revision}")

    def setup(session: Any, instance: str) -> list[Any]:
        nonlocal pool
        pub = Publisher(session)
        write_lock = threading.Lock()
        pending: list[Commit] = []
        core.on_commit = pending.append  # called only under write_lock: every change is a write
        if pool is None:
            pool = ReaderPool(core.reader_snapshot, size=readers)
            pool.start(core.revision)
        pool.wait_ready(readers, 60)  # alive means answering: a first query need not wait for readers
        gcpolicy.freeze_loaded()  # the loaded map out of the collector's reach: pauses stay short
        pauses = _Pauses()
        idle = Quiet()
        numbered = threading.local()

        def run_query(text: str, accept: str, timeout: float) -> QueryResult:
            result, numbered.seq = pool.query(text, accept=accept, timeout=timeout,
                                              max_result_bytes=lim.max_result_bytes)
            return result

        def update_changes(_before: set[Triple], text: str) -> tuple[list[Triple], list[Triple]]:
            return pool.update_changes(text, lim.update_timeout_s)

        def write(handler: Handler, req: Request, *, build: bool = False) -> tuple[Reply, int]:
            """`build`: an on-demand database the writer makes (and keeps): made with the collector
            off and frozen after (gcpolicy.run_kept), so its objects cost no pause."""
            t0 = time.perf_counter()
            with write_lock:
                idle.busy()
                try:
                    t1 = time.perf_counter()
                    reply = gcpolicy.run_kept(lambda: call(handler, req), lambda r: r.ok) if build else call(handler, req)
                    commits = list(pending)
                    pending.clear()
                    seq = pool.commit(commits)
                    gcpolicy.settle()
                finally:
                    idle.done()
            pauses.log_long()
            t2 = time.perf_counter()
            if t2 - t0 > SLOW_S:
                log.warning("slow write", extra=kv(key=req.key, wait_ms=round((t1 - t0) * 1e3, 1),
                                                  handle_ms=round((t2 - t1) * 1e3, 1)))
            return reply, seq

        def ondemand(handler: Handler, req: Request) -> tuple[Reply, int]:
            """From the last committed state without the writer when it has the database, else
            after the writer (a build, a hypothetical task time, a revision not yet committed)."""
            seq, at = pool.number()
            reply = call(lambda r: handlers.ondemand_read(r, at) or _WRITER, req)  # a bad request: its error
            if reply is _WRITER:
                return write(handler, req, build=True)
            return reply, seq

        def revision(_handler: Handler, req: Request) -> tuple[Reply, int]:
            """The last numbered revision, without the writer: every ack is sent after its number."""
            seq, at = pool.number()
            return call(lambda r: handlers.revision(r, at), req), seq

        def read(handler: Handler, req: Request) -> tuple[Reply, int]:
            numbered.seq = 0  # refused before it reached a reader: changes nothing, needs no number
            reply = call(handler, req)
            return reply, numbered.seq

        def prepare() -> None:
            """After live, once the writer has been idle a moment (3 s of CPU at the 100x site: the
            first databases asked for at a start do not share the cores with it): what the first
            update would build. Built beside the writer, not under its lock (core.prepare_updates)."""
            idle.wait_quiet(PREPARE_QUIET_S, PREPARE_LATEST_S)
            core.prepare_updates()

        handlers = KnowledgeHandlers(core, keys, on_change=lambda e: pub.put(keys.events, e), limits=lim,
                                     run_query=run_query, update_changes=update_changes,
                                     epoch=uuid.uuid4().hex)
        # reads wait for a reader off Zenoh's callback thread, so that a slow one holds up no other
        read_threads = ThreadPoolExecutor(max_workers=4 * readers + 4, thread_name_prefix="sparql")
        # undeclared after the queryables (handles go in reverse): the store is flushed, then readers stop
        out: list[Any] = [_PoolHandle(pool, read_threads), _Flush(core, write_lock)]
        runners = {keys.sparql: read, keys.ondemand("*"): ondemand, keys.revision: revision}
        out += [serve(session, keys, key, fn, service=service, instance=instance, runner=runners.get(key, write),
                      executor=read_threads if key in runners else None)
                for key, fn in handlers.routes().items()]
        snapshots = SnapshotPages(lambda: store_graphs(core.store, core.site_name, core.revision))

        def snapshot(req: Request) -> Reply:  # off the writer: the store's own snapshot keeps the pages at one revision
            page = snapshots.page(decode(req.payload, SnapshotRequest) if req.payload else SnapshotRequest())
            return Reply(ok=True, payload=encode(page), encoding=msgpack_encoding(page.TYPE))

        out.append(serve(session, keys, keys.snapshot, snapshot, service=service, instance=instance,
                         executor=read_threads))
        threading.Thread(target=prepare, name="prepare-updates", daemon=True).start()

        out.append(serve_info(session, keys, service, instance, lambda: ServiceInfo(
            service=service, instance=instance, site=core.site_name, revision=core.revision)))
        out.append(pauses)  # undeclared first: its summary covers the whole time the service served
        return out

    return setup
