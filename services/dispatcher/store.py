"""The dispatcher's durable task store: one SQLite file, one row per task (`tosm.StoredFleetTask`).

A restarted dispatcher reads it back (`DispatcherCore.restore`), so `fleet/tasks` answers with the
same tasks and a client id submitted again is still one task. Each `save` is one transaction
(SQLite's journal makes it atomic: a crash leaves the old rows or the new ones, never half);
without a path the store is in memory, like the knowledge service without `--store`.
"""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Callable, Iterable
from pathlib import Path

from schemas import decode, encode
from schemas.errors import ErrorCode, TosmError
from schemas.fleet import StoredFleetTask
from services.common.logs import get_logger, kv

__all__ = ["TaskStore"]

log = get_logger("dispatcher")

_SCHEMA = "CREATE TABLE IF NOT EXISTS tasks (number INTEGER PRIMARY KEY, task_id TEXT UNIQUE NOT NULL, body BLOB NOT NULL)"
_CLOCK = "CREATE TABLE IF NOT EXISTS clock (id INTEGER PRIMARY KEY CHECK (id = 0), now REAL NOT NULL)"


class TaskStore:
    def __init__(self, path: Path | None = None) -> None:
        self.path = path
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._db = sqlite3.connect(str(path) if path is not None else ":memory:", check_same_thread=False,
                                       isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL" if path is not None else "PRAGMA journal_mode=MEMORY")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute(_SCHEMA)
            self._db.execute(_CLOCK)
        except sqlite3.Error as exc:
            raise TosmError(f"cannot open the dispatcher's task store {path}: {exc}; give another --store",
                            ErrorCode.BAD_REQUEST) from None
        self._lock = threading.Lock()
        self.clock: Callable[[], float] | None = None  # the dispatcher's clock, kept at a clean stop

    def load(self) -> list[StoredFleetTask]:
        """Every stored task, in the order of submission. A row that does not decode is an error that
        names it (the file is not ours, or was written by an incompatible version)."""
        with self._lock:
            rows = self._db.execute("SELECT task_id, body FROM tasks ORDER BY number").fetchall()
        out = []
        for tid, body in rows:
            try:
                out.append(decode(bytes(body), StoredFleetTask))
            except TosmError as exc:
                raise TosmError(f"task {tid} in the dispatcher's store {self.path} cannot be read: {exc.message}",
                                ErrorCode.BAD_REQUEST) from None
        return out

    def save(self, tasks: Iterable[StoredFleetTask]) -> None:
        rows = [(t.number, t.task.task_id, encode(t)) for t in tasks]
        if not rows:
            return
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.executemany("INSERT OR REPLACE INTO tasks (number, task_id, body) VALUES (?, ?, ?)", rows)
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise

    def last_time(self) -> float:
        """Where a restarted clock continues: the clock at the last clean stop, or the latest time a
        stored task changed when that is later (a crash keeps only the tasks' own times)."""
        with self._lock:
            row = self._db.execute("SELECT now FROM clock WHERE id = 0").fetchone()
        return max([t.task.updated_at for t in self.load()] + ([float(row[0])] if row else []), default=0.0)

    def undeclare(self) -> None:
        """Keep the clock (a restarted dispatcher's time never goes back behind what it said before
        it stopped), then close the file (the name matches the adapter's other resources)."""
        with self._lock:
            if self.clock is not None:
                try:
                    self._db.execute("INSERT OR REPLACE INTO clock (id, now) VALUES (0, ?)", (float(self.clock()),))
                except sqlite3.Error as exc:  # a full disk at stop: the tasks' own times are still there
                    log.warning("could not keep the dispatcher's clock", extra=kv(store=str(self.path), error=str(exc)))
            self._db.close()
