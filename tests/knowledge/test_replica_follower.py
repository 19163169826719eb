"""A read replica's core against a primary core in the same process: the snapshot and the replayed
deltas give the primary's facts at the primary's revision, and what a delta cannot carry (a gap,
a SPARQL update) is named as the reason to catch up from a new snapshot."""

from __future__ import annotations

from functools import cache

from schemas import ChangeKind, MapChange, MapChanged, MapUpdate
from schemas.replica import SnapshotPage, SnapshotRequest
from services.knowledge import vocab as v
from services.knowledge.core import KnowledgeCore
from services.knowledge.replica import Follower, Snapshot, read_graph
from services.knowledge.sites import resolve_site

_GRAPH = "CONSTRUCT { ?s ?p ?o } WHERE { GRAPH <%s> { ?s ?p ?o } }"


@cache
def _site() -> str:
    return resolve_site("paper").turtle


def _graph(core: KnowledgeCore, graph: str) -> list[str]:
    """The graph's triples as N-Triples lines, sorted, without blank nodes (their labels differ)."""
    body = core.query(_GRAPH % graph).body.decode()
    return sorted(line for line in body.splitlines() if line.strip() and "_:" not in line)


def _facts(core: KnowledgeCore) -> tuple[list[str], list[str]]:
    return _graph(core, v.G_ASSERTED), _graph(core, v.G_INFERRED)


class Primary:
    """A primary core, its MapChanged log, and the snapshots the replica took of it."""

    def __init__(self) -> None:
        self.core = KnowledgeCore(_site(), site_name="paper")
        self.log: list[MapChanged] = []
        self.snapshots = 0

    def snapshot(self) -> Snapshot:
        self.snapshots += 1
        return Snapshot(revision=self.core.revision, site=self.core.site_name,
                        tbox=self.core.query(_GRAPH % v.G_TBOX).body.decode(),
                        asserted=self.core.query(_GRAPH % v.G_ASSERTED).body.decode())

    def box(self, name: str, x: float) -> MapChanged:
        _ack, event = self.core.apply(MapUpdate(changes=(MapChange(
            kind=ChangeKind.OBJECT_ADDED, subject=name, object_class="Box", place="road1", x=x, y=0.0, z=0.0),),
            source="test"))
        self.log.append(event)
        return event


def test_deltas_replayed_give_the_primary_facts_at_its_revision() -> None:
    p = Primary()
    p.box("box0", 0.1)
    r = Follower(p.snapshot)
    assert r.revision == 1 and _facts(r.core) == _facts(p.core)
    for i in range(1, 4):
        assert r.follow(p.box(f"box{i}", 0.1 * i)) is None
    door = p.core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor11"),)))[1]
    assert r.follow(door) is None
    assert r.revision == p.core.revision == 5 and r.applied == 4
    assert _facts(r.core) == _facts(p.core)
    assert r.follow(p.log[0]) is None and r.revision == 5  # an old delta (in the snapshot) is skipped
    result, rev = r.query("ASK { GRAPH ?g { <https://w3id.org/tosmnav/tosm#box3> ?p ?o } }")
    assert rev == 5 and b"true" in result.body
    db = r.ondemand("kirobot1", None, None, 5)
    assert db.revision == 5


def test_a_missed_delta_is_named_and_a_snapshot_catches_up() -> None:
    p = Primary()
    r = Follower(p.snapshot)
    p.box("box1", 0.1)
    reason = r.follow(p.box("box2", 0.2))  # revision 1 never reached the replica
    assert reason is not None and "missed delta" in reason and r.revision == 0
    assert r.catch_up(reason) == (0, 2)
    assert (r.catch_ups, r.last_catch_up, p.snapshots) == (1, reason, 2)
    assert _facts(r.core) == _facts(p.core)


def test_a_sparql_update_revision_is_caught_up_from_a_snapshot() -> None:
    p = Primary()
    r = Follower(p.snapshot)
    _ack, event = p.core.sparql_update(
        'INSERT DATA { <https://w3id.org/tosmnav/tosm#corridor11> <https://w3id.org/tosmnav/tosm#hasName> "c11" }')
    assert event is not None and event.changes == ()
    reason = r.follow(event)
    assert reason is not None and "SPARQL update" in reason
    r.catch_up(reason)
    assert r.revision == 1 and _facts(r.core) == _facts(p.core)


def test_behind_only_when_the_primary_is_ahead() -> None:
    p = Primary()
    r = Follower(p.snapshot)
    assert r.behind(0) is None
    assert "behind" in (r.behind(3) or "")
    assert r.behind(3, quiet=False) is None  # deltas are coming in: they get it there, not a snapshot
    p.box("box1", 0.1)
    r.catch_up("test")
    assert "older than the replica" in (r.behind(0) or "")  # a primary that restarted without its store
    assert "older than the replica" in (r.behind(0, quiet=False) or "")  # its deltas would all be skipped


def test_wait_for_is_bounded() -> None:
    p = Primary()
    r = Follower(p.snapshot)
    assert r.wait_for(0, 0.0)
    assert not r.wait_for(1, 0.01)


def test_a_graph_read_in_pages_is_the_whole_graph() -> None:
    p = Primary()
    p.box("box1", 0.1)
    queries: list[str] = []

    def run(text: str) -> bytes:
        queries.append(text)
        return p.core.query(text).body

    whole = _graph(p.core, v.G_ASSERTED)
    paged = read_graph(run, v.G_ASSERTED, page=97)
    assert sorted(ln for ln in paged.splitlines() if ln.strip() and "_:" not in ln) == whole
    assert len(queries) == len(whole) // 97 + 1 and "OFFSET 97" in queries[1]
    snap = Snapshot(revision=1, site="paper", tbox=read_graph(run, v.G_TBOX, page=50), asserted=paged)
    assert _facts(Follower(lambda: snap).core) == _facts(p.core)


def test_a_snapshot_read_in_pages_while_the_map_changes_is_the_map_at_its_revision() -> None:
    """`<ns>/knowledge/snapshot`'s pages (small here: dozens of them) are asked while the primary
    applies an update between every two: the copy is the map at the first page's revision, and
    the replica that loads it and replays the deltas after it ends at the primary's facts."""
    from services.knowledge.replica import read_snapshot
    from services.knowledge.snapshots import SnapshotPages, store_graphs

    p = Primary()
    p.box("box0", 0.1)
    pages = SnapshotPages(lambda: store_graphs(p.core.store, p.core.site_name, p.core.revision), page_bytes=4096)
    at_start = _facts(p.core)
    asked: list[int] = []

    def ask(req: SnapshotRequest) -> SnapshotPage:
        page = pages.page(req)
        asked.append(page.page)
        p.box(f"moved{len(asked)}", 0.01 * len(asked))  # the map changes between every two pages
        return page

    snap = read_snapshot(ask)
    assert snap.revision == 1 and len(asked) > 20 and asked == list(range(len(asked)))
    assert p.core.revision == 1 + len(asked)
    r = Follower(lambda: snap)
    assert r.revision == 1 and _facts(r.core) == at_start  # none of the boxes added meanwhile
    for event in p.log[1:]:
        assert r.follow(event) is None
    assert r.revision == p.core.revision and _facts(r.core) == _facts(p.core)
