"""A pool of reader processes (reader_worker.py): SPARQL with time limits, cancellation, crash
isolation, and concurrency with the writer.

Ordering: one lock (`order`) hands out the sequence numbers of the service's reply taps and puts
both queries and committed changes on the readers' pipes. A query sent with number n runs on the
map as it was after exactly the changes numbered below n, so replaying the taps in number order
gives the same answers. Taking the lock is quick (the writer holds it only to queue its change,
never while it reasons), so no read waits for a write and no write waits for a read.

A query that runs over its time limit is answered with a `timeout` error and its process is
killed (by its pid) and replaced; a process that dies (a SIGSEGV, an OOM kill) costs only the
query it was running. A new process starts from a snapshot taken under the lock, so it misses no
change, and serves once the changes it holds have all been numbered.
"""

from __future__ import annotations

import itertools
import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Collection
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from schemas import ErrorCode, TosmError

from .reader_worker import Commit
from .store import QueryResult
from .terms import Triple

__all__ = ["ReaderPool"]


class _Job:
    __slots__ = ("id", "done", "value", "error")

    def __init__(self, job_id: int) -> None:
        self.id = job_id
        self.done = threading.Event()
        self.value: Any = None
        # the error's code and text, not an exception: one kept here and raised would tie, through its
        # traceback, the Zenoh query object to a reference cycle and delay its final reply until a GC
        self.error: tuple[ErrorCode, str] | None = None


_ROOT = str(Path(__file__).resolve().parents[2])  # the tree holding services/ and schemas/
_BOOT = ("import sys; sys.path.insert(0, sys.argv[1]); "
         "from services.knowledge.reader_worker import run_fds; run_fds(int(sys.argv[2]), int(sys.argv[3]))")


class _Reader:
    """One reader process, its pipes, and the threads that feed it and read its answers.

    Started with exec (subprocess), not fork (the service has Zenoh threads) and not
    multiprocessing's spawn (it re-imports the caller's main module), on the same code as ours."""

    def __init__(self, snapshot: bytes | Path, on_exit: Callable[[_Reader], None]) -> None:
        to_child_r, to_child_w = os.pipe()
        from_child_r, from_child_w = os.pipe()
        self.proc = subprocess.Popen([sys.executable, "-c", _BOOT, _ROOT, str(to_child_r), str(from_child_w)],
                                     pass_fds=(to_child_r, from_child_w), stdin=subprocess.DEVNULL)
        os.close(to_child_r)
        os.close(from_child_w)
        self._send_conn = Connection(to_child_w, readable=False)
        self.conn = Connection(from_child_r, writable=False)
        self.revision: int | None = None  # the snapshot's, once the process says it is ready
        self.ready = threading.Event()
        self.busy = False
        self.dead = False
        self.job: _Job | None = None
        self._out: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.copy = snapshot if isinstance(snapshot, Path) else None  # removed when the process is gone
        self._out.put(("open", str(snapshot)) if isinstance(snapshot, Path) else ("snapshot", snapshot))
        self._on_exit = on_exit
        threading.Thread(target=self._feed, daemon=True, name="reader-feed").start()
        threading.Thread(target=self._read, daemon=True, name="reader-read").start()

    def send(self, msg: Any) -> None:
        self._out.put(msg)

    def _feed(self) -> None:  # a pipe can fill while a query runs: the writer never blocks on it
        while True:
            msg = self._out.get()
            if msg is None:
                return
            try:
                self._send_conn.send(msg)
            except (OSError, ValueError):
                return

    def _read(self) -> None:
        while True:
            try:
                msg = self.conn.recv()
            except (EOFError, OSError):
                break
            if msg[0] == "ready":
                self.revision = msg[1]
                self.ready.set()
                continue
            job = self.job
            if job is None or job.id != msg[1]:
                continue  # the answer of a job its asker already gave up on
            if msg[0] == "ok":
                job.value = msg[2]
            else:
                job.error = (ErrorCode(msg[2]), msg[3])
            job.done.set()
        self.dead = True
        self._out.put(None)
        try:
            code: int | None = self.proc.wait(5)
        except subprocess.TimeoutExpired:
            code = None
        self.conn.close()
        self.remove_copy()
        job = self.job
        if job is not None and not job.done.is_set():
            how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
            job.error = (ErrorCode.UNAVAILABLE, f"the SPARQL request stopped its reader process ({how}); nothing "
                         "was changed and the service goes on with a new reader")
            job.done.set()
        self.ready.set()
        self._on_exit(self)

    def remove_copy(self) -> None:
        if self.copy is not None:
            shutil.rmtree(self.copy, ignore_errors=True)

    def kill(self) -> None:
        self.dead = True
        if self.proc.poll() is None:
            self.proc.kill()  # this process only, by its pid
        self._out.put(None)


class ReaderPool:
    """`size` reader processes behind one queue; `query` and `update_changes` are the service's
    SPARQL paths, `commit` hands the writer's changes to every reader."""

    def __init__(self, snapshot: Callable[[], bytes | Path], *, size: int = 2,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if size < 1:
            raise ValueError(f"a reader pool needs at least one process, not {size}")
        self._snapshot = snapshot
        self._size = size
        self._clock = clock
        self.order = threading.Lock()
        self._seq = itertools.count(1)
        self._jobs = itertools.count(1)
        self.revision: int | None = None  # the last numbered revision
        self._readers: list[_Reader] = []
        self._cond = threading.Condition()
        self._closed = False
        self.replaced = 0  # readers killed or dead and replaced (for tests and the service's info)

    # ------------------------------------------------------------------ lifecycle
    def start(self, revision: int) -> None:
        with self.order:
            self.revision = revision
        for _ in range(self._size):
            self._spawn()

    def _spawn(self) -> None:
        with self.order:  # the snapshot and the first change it will be sent agree
            if self._closed:
                return
            reader = _Reader(self._snapshot(), self._exited)
            with self._cond:
                self._readers.append(reader)
        threading.Thread(target=self._wait_ready, args=(reader,), daemon=True, name="reader-start").start()

    def _wait_ready(self, reader: _Reader) -> None:
        reader.ready.wait()
        with self._cond:
            self._cond.notify_all()

    def _exited(self, reader: _Reader) -> None:
        with self._cond:
            if reader in self._readers:
                self._readers.remove(reader)
                self.replaced += 1
            closed = self._closed
            self._cond.notify_all()
        if not closed:
            self._spawn()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            readers = list(self._readers)
            self._readers.clear()
            self._cond.notify_all()
        for r in readers:
            r.kill()
        for r in readers:
            try:
                r.proc.wait(5)
            except subprocess.TimeoutExpired:
                r.proc.kill()
                r.proc.wait(5)
            r.remove_copy()

    def pids(self) -> list[int]:
        with self._cond:
            return [r.proc.pid for r in self._readers if not r.dead]

    def wait_busy(self, timeout: float) -> list[int]:
        """The pids of the readers running a request, once there is one (for operators and tests)."""
        with self._cond:
            self._cond.wait_for(lambda: any(r.busy and not r.dead for r in self._readers), timeout)
            return [r.proc.pid for r in self._readers if r.busy and not r.dead]

    def wait_ready(self, n: int, timeout: float, exclude: Collection[int] = ()) -> bool:
        """True once `n` readers (not among the pids `exclude`) are ready to serve."""
        with self._cond:
            return self._cond.wait_for(lambda: sum(r.ready.is_set() and not r.dead and r.proc.pid not in exclude
                                                   for r in self._readers) >= n, timeout)

    # ------------------------------------------------------------------ the writer's side
    def commit(self, commits: list[Commit]) -> int:
        """Number the end of one state-changing request and pass its changes to every reader."""
        with self.order:
            seq = next(self._seq)
            with self._cond:
                readers = list(self._readers)
            for c in commits:
                for r in readers:
                    r.send(("commit", c))
                self.revision = c.revision
            if commits:
                with self._cond:  # a new reader whose snapshot held this change may serve now
                    self._cond.notify_all()
            return seq

    def number(self) -> tuple[int, int]:
        """A sequence number for a read answered in the service's own process (an on-demand
        database), and the revision it must be answered at: the last one numbered."""
        with self.order:
            return next(self._seq), self.revision or 0

    # ------------------------------------------------------------------ the readers' side
    def _take(self, deadline: float, what: str) -> _Reader:
        with self._cond:
            while True:
                if self._closed:
                    raise TosmError("the knowledge service is stopping", ErrorCode.UNAVAILABLE)
                for r in self._readers:
                    if (r.ready.is_set() and not r.busy and not r.dead and r.revision is not None
                            and self.revision is not None and r.revision <= self.revision
                            and r.proc.poll() is None):  # died idle, its reading thread not yet told
                        r.busy = True
                        self._cond.notify_all()
                        return r
                left = deadline - self._clock()
                if left <= 0:
                    raise TosmError(f"all {self._size} SPARQL readers stayed busy for the {what}'s time limit; "
                                    "try again, or ask the site for more (--sparql-readers)", ErrorCode.TIMEOUT)
                self._cond.wait(min(left, 0.5))

    def _run(self, msg: tuple[Any, ...], timeout: float, what: str) -> tuple[Any, int]:
        value, seq, _rev = self._run_at(msg, timeout, what)
        return value, seq

    def _run_at(self, msg: tuple[Any, ...], timeout: float, what: str) -> tuple[Any, int, int]:
        deadline = self._clock() + timeout
        reader = self._take(deadline, what)
        job = _Job(next(self._jobs))
        reader.job = job
        with self.order:
            seq = next(self._seq)
            revision = self.revision or 0  # the reader has every change numbered before this
            reader.send((msg[0], job.id, *msg[1:]))
        finished = job.done.wait(max(deadline - self._clock(), 0.0))
        if not finished:
            reader.job = None
            reader.kill()  # its reading thread sees the pipe close and starts a new reader
            raise TosmError(f"the SPARQL {what} ran over its time limit of {timeout:g} s and was stopped; ask for "
                            "less (LIMIT, fewer joins or path repetitions) or ask the site to raise "
                            f"--sparql-{'update-' if what == 'update' else ''}timeout", ErrorCode.TIMEOUT)
        with self._cond:
            reader.job = None
            reader.busy = False
            self._cond.notify_all()
        if job.error is not None:
            raise TosmError(job.error[1], job.error[0])
        return job.value, seq, revision

    def query(self, text: str, *, accept: str = "", timeout: float, max_result_bytes: int | None = None,
              ) -> tuple[QueryResult, int]:
        """The query's result (on the map at the returned sequence number), or a typed error."""
        (media_type, body, form), seq = self._run(("query", text, accept, max_result_bytes), timeout, "query")
        return QueryResult(media_type, body, form), seq

    def query_at(self, text: str, *, accept: str = "", timeout: float, max_result_bytes: int | None = None,
                 ) -> tuple[QueryResult, int]:
        """The query's result and the revision of the map it ran on (a read replica states it)."""
        (media_type, body, form), _seq, revision = self._run_at(("query", text, accept, max_result_bytes), timeout,
                                                                "query")
        return QueryResult(media_type, body, form), revision

    def reload(self, revision: int) -> None:
        """Start again from the snapshot callable's map at `revision` (a replica that caught up):
        every reader is replaced; a query running on one is answered `unavailable`."""
        with self.order:
            self.revision = revision
            with self._cond:
                readers = list(self._readers)
        for r in readers:
            r.kill()  # its reading thread starts a reader from the new snapshot

    def update_changes(self, text: str, timeout: float) -> tuple[list[Triple], list[Triple]]:
        """What a SPARQL Update would add and remove, computed by a reader at the current revision
        (the caller holds the write lock, so that is the revision it will commit on)."""
        value, _seq = self._run(("update", text), timeout, "update")
        add, remove = value
        return list(add), list(remove)
