"""A knowledge read replica's core: a map loaded from the primary's snapshot that follows the
primary's revision log (its MapChanged deltas), without a bus (replica_adapter.py is the Zenoh side).

A delta is replayed through the same reasoning as on the primary (`KnowledgeCore.apply`), so the
replica's revision after it is the primary's. What a delta cannot carry is caught up from a new
snapshot instead: a gap in the revisions (a missed delta), a revision made by a SPARQL update (its
MapChanged has no typed changes), a delta that does not apply here, or a primary found ahead with
no delta arriving. Reads go on at the old revision while a snapshot loads; the swap is atomic.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable

from schemas import ErrorCode, MapChanged, MapUpdate, OnDemandDatabase, OnDemandDelta, TosmError
from schemas.replica import SnapshotPage, SnapshotRequest

from . import vocab as v
from .core import KnowledgeCore
from .reader_worker import Commit
from .store import QueryResult

__all__ = ["Snapshot", "Follower", "read_graph", "read_snapshot", "PAGE"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Snapshot:
    """The primary's map at one revision: its T-box and asserted graphs as N-Triples."""

    revision: int
    site: str
    tbox: str
    asserted: str


PAGE = 100_000  # triples per CONSTRUCT page of a snapshot (~10 MB: under the primary's result limit)
_PAGE = "CONSTRUCT {{ ?s ?p ?o }} WHERE {{ GRAPH <{g}> {{ ?s ?p ?o }} }} ORDER BY ?s ?p ?o LIMIT {n} OFFSET {k}"


def read_graph(run: Callable[[str], bytes], graph: str, page: int = PAGE) -> str:
    """A named graph of the primary as N-Triples, in ordered pages of `page` triples, so that a
    campus map (40 MB at 100x) stays under the primary's result size limit; `run` sends one query.
    For a primary without `<ns>/knowledge/snapshot` (`read_snapshot`): each page sorts the graph, and
    each runs at the map's revision of its moment."""
    parts: list[str] = []
    offset = 0
    while True:
        body = run(_PAGE.format(g=graph, n=page, k=offset)).decode("utf-8")
        got = sum(1 for line in body.splitlines() if line.strip())
        parts.append(body)
        if got < page:
            return "\n".join(parts)
        offset += page


def read_snapshot(ask: Callable[[SnapshotRequest], SnapshotPage]) -> Snapshot:
    """The primary's map from `<ns>/knowledge/snapshot`: every page of one cursor, all at its revision
    (one snapshot of the primary's store, however many changes are made meanwhile)."""
    first = ask(SnapshotRequest())
    pages = [first]
    for k in range(1, first.pages):
        page = ask(SnapshotRequest(cursor=first.cursor, page=k))
        if (page.cursor, page.revision, page.page) != (first.cursor, first.revision, k):
            raise TosmError(f"snapshot page {k} of {first.cursor} came back as page {page.page} of {page.cursor} at "
                            f"revision {page.revision}", ErrorCode.INTERNAL)
        pages.append(page)
    text: dict[str, list[bytes]] = {}
    for page in pages:
        text.setdefault(page.graph, []).append(page.ntriples)
    unknown = set(text) - {v.G_TBOX, v.G_ASSERTED}
    if unknown:
        raise TosmError(f"the primary's snapshot has graphs this replica does not know: {sorted(unknown)}",
                        ErrorCode.INTERNAL)
    return Snapshot(revision=first.revision, site=first.site,
                    tbox=b"".join(text.get(v.G_TBOX, [])).decode("utf-8"),
                    asserted=b"".join(text.get(v.G_ASSERTED, [])).decode("utf-8"))


def _load(snap: Snapshot) -> KnowledgeCore:
    core = KnowledgeCore(snap.asserted, site_name=snap.site, tbox=snap.tbox)  # in memory: the primary is durable
    core.revision = snap.revision
    core.store.commit(revision=snap.revision)  # a reader process started from its dump states it too
    return core


class Follower:
    """The replica's map and its place in the primary's log. `fetch` gets a snapshot (it may block,
    and raise a TosmError when the primary does not answer)."""

    def __init__(self, fetch: Callable[[], Snapshot], *, on_commit: Callable[[Commit], None] = lambda _c: None,
                 on_swap: Callable[[KnowledgeCore], None] = lambda _c: None) -> None:
        """`on_commit` gets each applied delta's triples before a waiter for its revision wakes (the
        reader processes follow through it); `on_swap` gets the new map after a catch-up."""
        self._fetch = fetch
        self._cond = threading.Condition()
        self._on_commit = on_commit
        self._on_swap = on_swap
        self.core = _load(fetch())
        self.core.on_commit = on_commit
        self.applied = 0
        self.catch_ups = 0
        self.last_catch_up = ""
        self.forwarded = 0
        self.served = 0  # reads answered here (SPARQL queries and on-demand databases)

    @property
    def revision(self) -> int:
        return self.core.revision

    @property
    def site(self) -> str:
        return self.core.site_name

    def follow(self, event: MapChanged) -> str | None:
        """Apply one delta of the log; None when done (or already held), else why a catch-up is due."""
        with self._cond:
            rev = self.core.revision
            if event.revision <= rev:
                return None  # in the snapshot already
            if event.revision > rev + 1:
                return f"missed delta: held revision {rev}, the next delta seen is {event.revision}"
            if not event.changes:
                return (f"revision {event.revision} ({event.source or 'no source'}) has no typed changes to replay "
                        "(a SPARQL update)")
            try:
                self.core.apply(MapUpdate(changes=event.changes, source=event.source))
            except TosmError as exc:
                return f"revision {event.revision} did not apply on the replica: {exc.message}"
            self.applied += 1
            self._cond.notify_all()
            return None

    def behind(self, primary_revision: int, *, quiet: bool = True) -> str | None:
        """Why a catch-up is due when the primary says it is at `primary_revision` (None: it is not).
        Ahead counts only when the log is `quiet` (no delta came for a while): while deltas come in,
        the primary is ahead by those in flight or waiting here, and a lost one shows as a gap in
        the next (`follow`); a snapshot of a map changing several times a second would never hold."""
        rev = self.core.revision
        if primary_revision > rev and quiet:
            return f"behind: the primary is at revision {primary_revision}, the replica at {rev} with no delta coming"
        if primary_revision < rev:  # its deltas would all look old here and be skipped
            return (f"the primary is at revision {primary_revision}, older than the replica's {rev} "
                    "(restarted without its store?)")
        return None

    def catch_up(self, reason: str) -> tuple[int, int]:
        """Load a new snapshot (reads go on meanwhile) and swap it in; (old, new) revision."""
        core = _load(self._fetch())
        with self._cond:
            old = self.core.revision
            core.on_commit = self._on_commit
            self.core = core  # the primary's map is the truth, also when it went back (a primary without a store)
            self.applied = 0
            self._on_swap(core)
            self.catch_ups += 1
            self.last_catch_up = reason
            self._cond.notify_all()
            return old, self.core.revision

    def wait_for(self, min_revision: int, timeout: float) -> bool:
        """True once the replica holds `min_revision` (at most `timeout` seconds)."""
        with self._cond:
            return self._cond.wait_for(lambda: self.core.revision >= min_revision, timeout)

    def count_forward(self) -> None:
        with self._cond:
            self.forwarded += 1

    def count_served(self) -> None:
        with self._cond:
            self.served += 1

    # ------------------------------------------------------------------ reads, each at a stated revision
    def query(self, text: str, accept: str = "", max_result_bytes: int | None = None) -> tuple[QueryResult, int]:
        return self.core.query_at(text, accept=accept, max_result_bytes=max_result_bytes)

    def ondemand(self, robot: str, assigned_at: float | None, since: int | None,
                 min_revision: int | None) -> OnDemandDatabase | OnDemandDelta:
        core = self.core
        if since is None:
            return core.ondemand(robot, assigned_at, min_revision)
        return core.ondemand_since(robot, since, assigned_at, min_revision)
