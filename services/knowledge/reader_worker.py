"""A reader process: a copy of the map's graphs at a stated revision that answers SPARQL.

Oxigraph's query has no time limit and cannot be cancelled, and a stack overflow in its parser
kills the process that runs it. So queries run here, in a process of their own (started with
exec, not forked: the service has Zenoh threads), which the service kills when a query overruns or its
asker has given up, and replaces when it dies. The process follows the writer: every committed
change arrives on the same pipe as the queries, in order, so a query sees exactly the revision
it was sent at. Work runs in a thread with a large stack (the parser recurses per nesting level).

Messages in (tuples): first ("open", checkpoint directory) or ("snapshot", N-Quads bytes), then
("commit", Commit), ("query", job, text, accept, max_result_bytes), ("update", job, text). Out: ("ready", revision), ("ok", job, value), ("err", job, code, message).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from schemas import ErrorCode, TosmError

from .store import TripleStore, scratch_update
from .terms import Triple
from .vocab import G_ASSERTED

__all__ = ["Commit", "run_fds", "STACK_BYTES"]

READER_NICE = 5  # scheduling priority below the service's (SPARQL readers yield to writes and on-demand)
STACK_BYTES = 512 * 1024 * 1024  # virtual: only the pages a deep query touches are ever committed


@dataclasses.dataclass(frozen=True, kw_only=True)
class Commit:
    """One committed change of the map, as the store applied it."""

    revision: int
    asserted_add: tuple[Triple, ...] = ()
    asserted_remove: tuple[Triple, ...] = ()
    inferred_add: tuple[Triple, ...] = ()
    inferred_remove: tuple[Triple, ...] = ()
    ack_add: tuple[str, ...] = ()
    ack_remove: tuple[str, ...] = ()


def _apply(store: TripleStore, c: Commit) -> None:
    store.commit(revision=c.revision, asserted_add=c.asserted_add, asserted_remove=c.asserted_remove,
                 inferred_add=c.inferred_add, inferred_remove=c.inferred_remove,
                 ack_add=c.ack_add, ack_remove=c.ack_remove)


def _serve(conn: Any) -> None:
    first = conn.recv()
    # a checkpoint answers at once (RocksDB) and is copied into memory meanwhile, which answers
    # about ten times faster: the copy is taken from a snapshot of the checkpoint, and the commits
    # applied since the copy began are applied to it again before it takes over. A commit sets
    # triples present or absent, so applying again one the snapshot already held changes nothing.
    copied: list[TripleStore] = []
    pending: list[Commit] | None = None
    if first[0] == "open":  # a checkpoint of the service's on-disk store, ours to change
        store = TripleStore(Path(first[1]))
        pending = []
        disk = store
        threading.Thread(target=lambda: copied.append(disk.in_memory()), daemon=True, name="reader-copy").start()
    else:
        assert first[0] == "snapshot"
        store = TripleStore()
        store.load_dump(first[1])
    revision = store.revision() or 0
    conn.send(("ready", revision))
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if pending is not None and copied:  # the copy in memory is done: it takes over
            mem = copied[0]
            for done in pending:
                _apply(mem, done)
            store, pending = mem, None
        kind = msg[0]
        if kind == "commit":
            c: Commit = msg[1]
            if c.revision > revision:  # the snapshot may already hold it
                _apply(store, c)
                revision = c.revision
                if pending is not None:
                    pending.append(c)
            continue
        job = msg[1]
        try:
            if kind == "query":
                result = store.query(msg[2], accept=msg[3], max_result_bytes=msg[4])
                conn.send(("ok", job, (result.media_type, result.body, result.form)))
            elif kind == "update":
                conn.send(("ok", job, scratch_update(set(store.triples(G_ASSERTED)), msg[2])))
            else:
                conn.send(("err", job, ErrorCode.INTERNAL.value, f"unknown reader job {kind!r}"))
        except TosmError as exc:
            conn.send(("err", job, exc.code.value, exc.message))
        except Exception as exc:  # noqa: BLE001 - the reader's boundary: answer and keep serving
            conn.send(("err", job, ErrorCode.INTERNAL.value, f"reader failed: {exc!r}"))


class _Duplex:
    """The two one-way pipes to the service as one connection."""

    def __init__(self, read_fd: int, write_fd: int) -> None:
        self._in = Connection(read_fd, writable=False)
        self._out = Connection(write_fd, readable=False)

    def recv(self) -> Any:
        return self._in.recv()

    def send(self, msg: Any) -> None:
        self._out.send(msg)


def _orphan_watch(parent: int) -> None:
    """Exit when the service is gone (kill -9) even while a long query keeps us from reading the
    pipe's end: an orphan would burn a core until its query finished."""
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(0)


def run_fds(read_fd: int, write_fd: int) -> None:
    """The process's entry point: serve on the pipes the service passed (their fd numbers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the service stops us
    # below the service: applying each commit here must not take a core from the writer's build of
    # the database a planner is waiting for (on two cores, two readers did: fetch p99 57 against 30 ms)
    os.nice(READER_NICE)
    threading.Thread(target=_orphan_watch, args=(os.getppid(),), daemon=True, name="orphan-watch").start()
    threading.stack_size(STACK_BYTES)
    t = threading.Thread(target=_serve, args=(_Duplex(read_fd, write_fd),), name="reader")
    t.start()
    t.join()
