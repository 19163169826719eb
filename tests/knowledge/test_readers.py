"""Reader processes: reads follow the writer's commits in order, overrun queries are stopped and
their process replaced, a crashed reader costs only its query, SPARQL updates run there too."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from schemas import ChangeKind, DoorState, ErrorCode, MapChange, MapUpdate, TosmError
from services.knowledge.core import KnowledgeCore
from services.knowledge.reader_worker import Commit
from services.knowledge.readers import ReaderPool
from services.knowledge.sites import resolve_site
from services.knowledge.store import TripleStore

P = "PREFIX tosm: <https://w3id.org/tosmnav/tosm#>\n"
# three copies of the map joined: 10^11 rows and more, so it runs into every time limit on any machine
CARTESIAN = "SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }"
DOOR = P + "SELECT ?s WHERE { tosm:hingeddoor102 tosm:doorState ?s }"


@cache
def _site() -> str:
    return resolve_site("paper").turtle


@pytest.fixture
def world() -> Iterator[tuple[KnowledgeCore, ReaderPool, list[Commit]]]:
    core = KnowledgeCore(_site(), site_name="paper")
    pending: list[Commit] = []
    core.on_commit = pending.append
    pool = ReaderPool(core.snapshot, size=2)
    pool.start(core.revision)
    assert pool.wait_ready(2, 60)
    try:
        yield core, pool, pending
    finally:
        pool.close()


def _door(core_or_pool: ReaderPool) -> bytes:
    return core_or_pool.query(DOOR, timeout=20)[0].body


def test_reads_see_exactly_the_changes_numbered_before_them(world) -> None:
    core, pool, pending = world
    before, seq0 = pool.query(DOOR, timeout=20)
    for state in (DoorState.CLOSED, DoorState.OPEN, DoorState.CLOSED):
        core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor102", state=state),)))
        seq = pool.commit(list(pending))
        pending.clear()
        got, rseq = pool.query(DOOR, timeout=20)
        assert rseq > seq > seq0
        assert f'"value":"{state}"'.encode() in got.body, got.body
        assert got.body == core.query(DOOR).body  # the reader and the writer's own store agree
    assert before.body != got.body or b"closed" in before.body


def test_a_new_reader_answers_like_the_store_it_copies(world) -> None:
    core, pool, _ = world
    dump = "CONSTRUCT { ?s ?p ?o } WHERE { { ?s ?p ?o } UNION { GRAPH ?g { ?s ?p ?o } } }"
    first = pool.query(dump, timeout=30)[0].body
    assert b"_:" in first  # the T-box has blank nodes (OWL lists): their labels must survive the copy
    old = pool.pids()
    for pid in old:
        os.kill(pid, signal.SIGKILL)
    assert pool.wait_ready(2, 60, exclude=old)
    assert pool.query(dump, timeout=30)[0].body == first == core.query(dump).body


def test_an_overrun_query_is_stopped_and_its_reader_replaced(world) -> None:
    core, pool, _ = world
    pids = set(pool.pids())
    t0 = time.perf_counter()
    with pytest.raises(TosmError) as exc:
        pool.query(CARTESIAN, timeout=0.5)
    assert time.perf_counter() - t0 < 3
    assert exc.value.code is ErrorCode.TIMEOUT and "time limit of 0.5 s" in exc.value.message
    assert pool.wait_ready(2, 60) and set(pool.pids()) != pids and pool.replaced == 1
    assert b"bindings" in pool.query(DOOR, timeout=20)[0].body
    assert core.revision == 0


def test_a_slow_read_delays_neither_another_read_nor_a_write(world) -> None:
    core, pool, pending = world
    slow_err: list[TosmError] = []

    def slow() -> None:
        try:
            pool.query(CARTESIAN, timeout=8)
        except TosmError as e:
            slow_err.append(e)

    th = threading.Thread(target=slow)
    th.start()
    assert pool.wait_busy(20)
    t0 = time.perf_counter()
    core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor102", state=DoorState.CLOSED),)))
    pool.commit(list(pending))
    got, _ = pool.query(DOOR, timeout=20)
    assert b"closed" in got.body and time.perf_counter() - t0 < 2.0
    th.join(30)
    assert slow_err and slow_err[0].code is ErrorCode.TIMEOUT


def test_a_crashed_reader_costs_only_its_query(world) -> None:
    core, pool, _ = world
    errors: list[TosmError] = []

    def slow() -> None:
        try:
            pool.query(CARTESIAN, timeout=30)
        except TosmError as e:
            errors.append(e)

    th = threading.Thread(target=slow)
    th.start()
    (busy,) = pool.wait_busy(20)
    os.kill(busy, signal.SIGSEGV)  # what a parser stack overflow does
    th.join(30)
    assert errors and errors[0].code is ErrorCode.UNAVAILABLE and "signal 11" in errors[0].message
    assert pool.wait_ready(2, 60) and busy not in pool.pids()
    assert b"bindings" in pool.query(DOOR, timeout=20)[0].body


def test_sparql_updates_are_evaluated_by_a_reader_with_the_same_result(world) -> None:
    core, pool, pending = world
    text = P + ('DELETE { tosm:hingeddoor102 tosm:doorState ?s } INSERT { tosm:hingeddoor102 tosm:doorState "closed" } '
                "WHERE { tosm:hingeddoor102 tosm:doorState ?s }")
    twin = KnowledgeCore(_site(), site_name="paper")
    ack, _ = core.sparql_update(text, lambda _before, t: pool.update_changes(t, 20))
    ack2, _ = twin.sparql_update(text)
    assert ack == ack2 and ack.revision == 1 and ack.applied == 2
    pool.commit(list(pending))
    with pytest.raises(TosmError) as exc:
        pool.update_changes("INSERT { ?a ?b ?c } WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }", 0.5)
    assert exc.value.code is ErrorCode.TIMEOUT and "--sparql-update-timeout" in exc.value.message
    assert core.revision == 1


def test_an_allowed_service_that_never_answers_is_stopped_at_the_time_limit(world) -> None:
    from bench.abuse_cases import SilentHost

    core, pool, _ = world
    host = SilentHost()
    try:
        t0 = time.perf_counter()
        with pytest.raises(TosmError) as exc:
            pool.query(f"SELECT * WHERE {{ SERVICE <http://127.0.0.1:{host.port}/sparql> {{ ?s ?p ?o }} }}",
                       timeout=1.0)
        assert exc.value.code is ErrorCode.TIMEOUT and time.perf_counter() - t0 < 4
        assert host.accepted  # it did call (the site allowed it): and was stopped all the same
    finally:
        host.close()


def test_readers_of_an_on_disk_store_start_from_checkpoints_and_remove_them(tmp_path) -> None:
    core = KnowledgeCore(_site(), site_name="paper", store_path=tmp_path / "store")
    pending: list[Commit] = []
    core.on_commit = pending.append
    copies = tmp_path / "store" / ".readers"
    pool = ReaderPool(core.reader_snapshot, size=2)
    pool.start(core.revision)
    try:
        assert pool.wait_ready(2, 60)
        assert len(list(copies.iterdir())) == 2  # one checkpoint per reader, not an N-Quads copy
        core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor102",
                                                state=DoorState.CLOSED),)))
        pool.commit(list(pending))
        pending.clear()
        got = pool.query(DOOR, timeout=20)[0].body
        assert b"closed" in got and got == core.query(DOOR).body
        old = pool.pids()
        os.kill(old[0], signal.SIGKILL)
        assert pool.wait_ready(2, 60, exclude=old[:1])
        # the replacement's checkpoint holds the committed change; the dead one's copy is gone
        assert all(pool.query(DOOR, timeout=20)[0].body == got for _ in range(4))
        assert len(list(copies.iterdir())) == 2
    finally:
        pool.close()
    assert not any(copies.iterdir())
    # a copy left by a killed service is removed when its store is opened again
    (tmp_path / "other" / ".readers" / "stale").mkdir(parents=True)
    TripleStore(tmp_path / "other")
    assert not (tmp_path / "other" / ".readers").exists()


def test_a_reader_on_a_checkpoint_hands_over_to_its_copy_in_memory_with_every_commit(tmp_path: Path) -> None:
    """Commits that reach a reader while it copies its checkpoint into memory are in the copy that
    takes over: the answers before, during and after the hand-over are those of the store at each
    commit."""
    import queue as q

    from services.knowledge import reader_worker
    from services.knowledge.vocab import G_ASSERTED

    disk = TripleStore(tmp_path / "store")
    bulk = [(f"urn:b{i}", "urn:q", f"urn:c{i}") for i in range(60_000)]  # a copy that takes a while
    disk.commit(revision=1, asserted_add=[("urn:s0", "urn:p", "urn:o0"), *bulk])
    checkpoint = disk.checkpoint()
    assert checkpoint is not None

    class Conn:
        def __init__(self) -> None:
            self.inbox: q.SimpleQueue[object] = q.SimpleQueue()
            self.outbox: q.SimpleQueue[Any] = q.SimpleQueue()

        def recv(self) -> object:
            msg = self.inbox.get()
            if msg is None:
                raise EOFError
            return msg

        def send(self, msg: Any) -> None:
            self.outbox.put(msg)

    conn = Conn()
    t = threading.Thread(target=reader_worker._serve, args=(conn,), daemon=True)
    t.start()
    conn.inbox.put(("open", str(checkpoint)))
    assert conn.outbox.get(timeout=30) == ("ready", 1)
    ask = f"SELECT (COUNT(*) AS ?n) WHERE {{ GRAPH <{G_ASSERTED}> {{ ?s <urn:p> ?o }} }}"
    counts = []
    for i in range(1, 40):  # commits right away: the first ones reach the reader while it copies
        conn.inbox.put(("commit", Commit(revision=i + 1, asserted_add=((f"urn:s{i}", "urn:p", f"urn:o{i}"),))))
        if i % 5 == 0:
            conn.inbox.put(("query", i, ask, "text/csv", None))
            kind, job, (_media, body, _form) = conn.outbox.get(timeout=30)
            assert kind == "ok" and job == i
            counts.append(int(body.decode().split()[-1]))
    assert counts == [i + 1 for i in range(5, 40, 5)]  # every commit so far, on the checkpoint
    # on for a few seconds, past the copy's end (60,000 triples: under a second): the copy takes
    # over with the commits it missed, and the answers go on without a gap
    i, deadline = 40, time.monotonic() + 4.0
    while time.monotonic() < deadline:
        conn.inbox.put(("commit", Commit(revision=i + 1, asserted_add=((f"urn:s{i}", "urn:p", f"urn:o{i}"),))))
        conn.inbox.put(("query", i, ask, "text/csv", None))
        kind, job, (_media, body, _form) = conn.outbox.get(timeout=30)
        assert kind == "ok" and job == i and int(body.decode().split()[-1]) == i + 1, (i, body)
        i += 1
    conn.inbox.put(None)
    t.join(10)
