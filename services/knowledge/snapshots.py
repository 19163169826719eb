"""The primary's snapshots for read replicas (`<ns>/knowledge/snapshot`): the T-box and asserted
graphs at one revision, in pages, from one snapshot of the store.

A replica used to copy the map in ordered pages of SPARQL CONSTRUCT (`replica.read_graph`): each page
sorted the whole graph (quadratic in the map), and each page ran at whatever revision the map had
then, so a copy was usable only when the revision had not moved while it was made; on a site whose
map changes several times a second a catch-up could fail every time. Here the first ask takes the
store's graphs as N-Triples from one snapshot (`TripleStore.graphs_text`: linear, and off the writer's
lock, which the store's snapshot makes unnecessary) and keeps them under a cursor; the pages are
slices of them at line ends, asked by number (a lost reply is asked again), and the cursor is
dropped `done_s` after its last page was asked, after `idle_s` unasked, or when more than `keep`
are open.
"""

from __future__ import annotations

import itertools
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass

from schemas import ErrorCode, TosmError
from schemas.replica import SnapshotPage, SnapshotRequest

from . import vocab as v
from .store import TripleStore

__all__ = ["SnapshotPages", "pages_of", "store_graphs", "PAGE_BYTES"]

PAGE_BYTES = 8 << 20  # a page's N-Triples, at most (a longer line is a page of its own)

#: (revision, site, [(graph, N-Triples)]): what one snapshot holds
Take = Callable[[], tuple[int, str, list[tuple[str, bytes]]]]


def store_graphs(store: TripleStore, site: str, revision: int) -> tuple[int, str, list[tuple[str, bytes]]]:
    """What a snapshot holds: the T-box and asserted graphs from one snapshot of the store, at the
    store's revision (`revision` for a store that has none yet)."""
    graphs = (v.G_TBOX, v.G_ASSERTED)
    at, texts = store.graphs_text(graphs)
    return (at if at is not None else revision), site, list(zip(graphs, texts, strict=True))


def pages_of(text: bytes, size: int) -> list[bytes]:
    """`text` in slices of at most `size` bytes that end at line ends (one longer line whole)."""
    out, start = [], 0
    while start < len(text):
        end = start + size
        if end < len(text):
            cut = text.rfind(b"\n", start, end)
            end = cut + 1 if cut >= start else text.find(b"\n", end) + 1 or len(text)
        out.append(text[start:end])
        start = end
    return out


@dataclass
class _Cursor:
    revision: int
    site: str
    pages: list[tuple[str, bytes]]
    used: float
    done: bool = False  # its last page was asked


class SnapshotPages:
    def __init__(self, take: Take, *, page_bytes: int = PAGE_BYTES, keep: int = 2, idle_s: float = 120.0,
                 done_s: float = 30.0, clock: Callable[[], float] = time.monotonic, ids: Callable[[], str] = lambda: uuid.uuid4().hex) -> None:
        self._take = take
        self.page_bytes = page_bytes
        self.keep = keep
        self.idle_s = idle_s
        self.done_s = done_s
        self._clock = clock
        self._ids = ids
        self._lock = threading.Lock()
        self._open: dict[str, _Cursor] = {}
        self.taken = 0  # snapshots taken

    def page(self, req: SnapshotRequest) -> SnapshotPage:
        if req.page < 0:
            raise TosmError(f"a snapshot page is a number from 0, got {req.page}", ErrorCode.BAD_REQUEST)
        now = self._clock()
        if not req.cursor:
            if req.page:
                raise TosmError("ask page 0 without a cursor first: it takes the snapshot and names its cursor",
                                ErrorCode.BAD_REQUEST)
            revision, site, graphs = self._take()  # outside the lock: another cursor's pages go on meanwhile
            pages = list(itertools.chain.from_iterable(
                [(g, part) for part in (pages_of(text, self.page_bytes) or [b""])] for g, text in graphs))
            cursor = self._ids()
            with self._lock:
                self.taken += 1
                self._expire(now)
                self._open[cursor] = _Cursor(revision=revision, site=site, pages=pages, used=now)
                while len(self._open) > self.keep:  # the oldest asked goes first
                    del self._open[min(self._open, key=lambda c: self._open[c].used)]
            return self._answer(cursor, 0, now)
        return self._answer(req.cursor, req.page, now)

    def _answer(self, cursor: str, k: int, now: float) -> SnapshotPage:
        with self._lock:
            self._expire(now)
            c = self._open.get(cursor)
            if c is None:
                raise TosmError(f"no snapshot {cursor!r} is open (done, unasked for {self.idle_s:g} s, or more "
                                f"than {self.keep} were open): ask page 0 without a cursor", ErrorCode.NOT_FOUND)
            if k >= len(c.pages):
                raise TosmError(f"snapshot {cursor} has pages 0 to {len(c.pages) - 1}, not {k}", ErrorCode.BAD_REQUEST)
            c.used = now
            graph, text = c.pages[k]
            c.done = c.done or k == len(c.pages) - 1  # the replica has it all (a lost reply is asked again soon)
        return SnapshotPage(cursor=cursor, revision=c.revision, site=c.site, page=k, pages=len(c.pages), graph=graph,
                            ntriples=text)

    def _expire(self, now: float) -> None:
        for cursor in [c for c, cur in self._open.items() if now - cur.used > (self.done_s if cur.done else self.idle_s)]:
            del self._open[cursor]

    @property
    def open(self) -> int:
        with self._lock:
            return len(self._open)
