"""A restart from the store takes the stored closure when this engine wrote it, and reasons again
(repairing the inferred graph) when it did not."""

from __future__ import annotations

from pathlib import Path

import pytest

from schemas import ChangeKind, DoorState, MapChange, MapUpdate
from services.knowledge import factcache
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site

SITE = resolve_site("paper").turtle
BLOCK = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),))


def _fresh_after(update: MapUpdate) -> KnowledgeCore:
    core = KnowledgeCore(SITE, site_name="paper")
    core.apply(update)
    return core


def test_a_restart_takes_the_stored_closure_and_reasons_on(tmp_path: Path) -> None:
    first = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    assert not first.started_from_closure
    first.apply(BLOCK)
    del first
    again = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    assert again.started_from_closure and again.revision == 1
    ref = _fresh_after(BLOCK)
    assert again.inferred() == ref.inferred() and again.asserted() == ref.asserted()
    door = MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor114", state=DoorState.OPEN),
                              MapChange(kind=ChangeKind.TASK_ASSIGNED, subject="nrlab04_1", value=23.5)))
    a, _ = again.apply(door)
    b, _ = ref.apply(door)
    assert (a.inferred_added, a.inferred_removed) == (b.inferred_added, b.inferred_removed)
    assert again.inferred() == ref.inferred()
    for robot in ref.robots():
        assert again.ondemand(robot).places == ref.ondemand(robot).places


def test_a_closure_of_another_engine_is_reasoned_again_and_repaired(tmp_path: Path) -> None:
    first = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    some = next(iter(first.inferred()))
    first.store.commit(revision=0, inferred_remove=[some], closure="another-engine")  # stale and damaged
    first.store.flush()
    del first
    again = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    assert not again.started_from_closure
    assert some in again.inferred()
    inferred = again.inferred()
    del again
    # the repaired graph, read back (the store writes doubles in its canonical form: "22.0" as "22")
    third = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    assert third.started_from_closure and some in third.inferred() and third.inferred() == inferred


DOOR = MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor114", state=DoorState.OPEN),
                          MapChange(kind=ChangeKind.TASK_ASSIGNED, subject="nrlab04_1", value=23.5)))
ASK = ("PREFIX tosm: <https://w3id.org/tosmnav/tosm#>\n"
       "SELECT ?r ?p WHERE { ?r tosm:canWorkingAt ?p } ORDER BY ?r ?p")


def _same_as_reasoned(core: KnowledgeCore, ref: KnowledgeCore) -> None:
    """The same closure, answers, on-demand databases and derivations as a core that reasoned."""
    assert core.revision == ref.revision
    assert [r.text for r in core.reasoner.rules] == [r.text for r in ref.reasoner.rules]  # the site's own too
    assert core.inferred() == ref.inferred() and core.asserted() == ref.asserted()
    assert core.query(ASK).body == ref.query(ASK).body
    for robot in ref.robots():
        a, b = core.ondemand(robot), ref.ondemand(robot)
        assert (a.places, a.objects, a.revision) == (b.places, b.objects, b.revision)
    assert all(core.rule_of(t) is not None for t in ref.inferred())  # each has a derivation (which one: set order)
    ack_a, _ = core.apply(DOOR)
    ack_b, _ = ref.apply(DOOR)
    assert (ack_a.revision, ack_a.inferred_added, ack_a.inferred_removed) == (
        ack_b.revision, ack_b.inferred_added, ack_b.inferred_removed)
    assert core.inferred() == ref.inferred()


def test_a_start_from_an_unchanged_store_reads_its_facts_file_and_answers_as_a_reasoned_one(tmp_path: Path) -> None:
    first = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    first.apply(BLOCK)
    first.flush()  # a clean stop: the store and the facts file of its state
    del first
    again = KnowledgeCore(lambda: pytest.fail("a store that holds the map needs no site text"),
                          site_name="paper", store_path=tmp_path / "s")
    assert again.started_from_cache and again.started_from_closure
    _same_as_reasoned(again, _fresh_after(BLOCK))


def test_a_facts_file_older_than_the_store_is_not_read(tmp_path: Path) -> None:
    first = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    first.flush()
    first.apply(BLOCK)  # committed after the file was written, then a kill -9: no second flush
    first.store.flush()
    del first
    again = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    assert not again.started_from_cache and again.started_from_closure and again.revision == 1
    _same_as_reasoned(again, _fresh_after(BLOCK))


def test_a_damaged_facts_file_is_not_read(tmp_path: Path) -> None:
    first = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    first.flush()
    del first
    path = tmp_path / "s" / factcache.FILE
    path.write_bytes(path.read_bytes()[:1000])
    again = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    assert not again.started_from_cache and again.started_from_closure
    _same_as_reasoned(again, KnowledgeCore(SITE, site_name="paper"))


def test_a_facts_file_is_not_read_over_an_inferred_graph_of_another_engine(tmp_path: Path) -> None:
    """A store whose inferred graph another engine's code rewrote at the same revision (and which
    kept the file's token: code that knows nothing of it) is reasoned again, not taken from the file."""
    first = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    first.flush()
    token = first.store.facts_token()
    some = next(iter(first.inferred()))
    first.store.commit(revision=0, inferred_remove=[some], closure="another-engine")
    first.store.set_facts_token(token or "")
    first.store.flush()
    del first
    again = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    assert not again.started_from_cache and not again.started_from_closure
    _same_as_reasoned(again, KnowledgeCore(SITE, site_name="paper"))


def test_a_start_from_the_facts_file_answers_before_its_reasoner_is_built(tmp_path: Path) -> None:
    """The reasoner waits for the first update (or the service's prepare); the databases asked
    before it name the same derivations (canNotGoThrough's rule) from the file."""
    first = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    first.flush()
    ref = {r: first.ondemand(r) for r in first.robots()}
    count = first.inferred_count()
    del first
    again = KnowledgeCore(lambda: pytest.fail("no site text"), site_name="paper", store_path=tmp_path / "s")
    assert again.started_from_cache and not again.reasoner_built
    assert again.inferred_count() == count
    for robot, db in ref.items():
        got = again.ondemand(robot)
        assert got == db and got.can_not_go_through_why == db.can_not_go_through_why
    assert dict(ref["nrlab04_1"].can_not_go_through_why) == {"doorway115": "Rule 6", "elevator1": "Rule 5"}
    assert not again.reasoner_built  # reads did not build it
    ack, _ = again.apply(DOOR)
    assert again.reasoner_built and ack.revision == 1
    assert again.inferred_count() == len(again.inferred())


def test_prepare_builds_the_deferred_reasoner_and_a_restart_after_a_change_keeps_the_labels(tmp_path: Path) -> None:
    first = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    first.flush()
    del first
    again = KnowledgeCore(lambda: pytest.fail("no site text"), site_name="paper", store_path=tmp_path / "s")
    again.prepare_updates()
    assert again.reasoner_built
    again.apply(BLOCK)
    again.flush()  # the facts file of the changed map, with its labels, written from the reasoner
    want = again.ondemand("nrlab04_1").can_not_go_through_why
    del again
    third = KnowledgeCore(lambda: pytest.fail("no site text"), site_name="paper", store_path=tmp_path / "s")
    assert third.started_from_cache and not third.reasoner_built
    assert third.ondemand("nrlab04_1").can_not_go_through_why == want


def test_an_update_while_prepare_builds_waits_for_that_reasoner_and_reads_go_on(tmp_path: Path) -> None:
    import threading

    first = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    first.flush()
    del first
    again = KnowledgeCore(lambda: pytest.fail("no site text"), site_name="paper", store_path=tmp_path / "s")
    engine = again._engine  # noqa: SLF001 - the build is held open to order the race
    built, release = threading.Event(), threading.Event()
    make = engine._build  # noqa: SLF001
    assert make is not None
    calls: list[int] = []

    def held() -> object:
        calls.append(1)
        r = make()
        built.set()
        release.wait(30)
        return r

    engine._build = held  # type: ignore[assignment]  # noqa: SLF001
    prep = threading.Thread(target=again.prepare_updates)
    prep.start()
    assert built.wait(30)
    assert again.ondemand("nrlab04_1").places  # a read while the reasoner is being built: no lock held
    acks: list[int] = []
    upd = threading.Thread(target=lambda: acks.append(again.apply(DOOR)[0].revision))
    upd.start()
    upd.join(0.2)
    assert upd.is_alive() and not acks  # the update waits for the reasoner being built
    release.set()
    prep.join(30)
    upd.join(30)
    assert acks == [1] and calls == [1] and again.reasoner_built  # one build, used by the update


def test_an_update_before_prepare_builds_the_support_counts_out_of_the_collectors_reach(tmp_path: Path) -> None:
    """The first update after a deferred start builds the reasoner and its support counts itself:
    frozen, so the young collections after it do not walk their million entries (x100: 110-220 ms)."""
    import gc

    first = KnowledgeCore(SITE, site_name="paper", store_path=tmp_path / "s")
    first.flush()
    del first
    try:
        again = KnowledgeCore(lambda: pytest.fail("no site text"), site_name="paper", store_path=tmp_path / "s",
                              freeze=True)
        _assert_first_update_frozen(again)
    finally:
        gc.unfreeze()


def _assert_first_update_frozen(core: KnowledgeCore) -> None:
    """The first update builds the support counts, and they sit in no generation: frozen."""
    import gc

    core.apply(DOOR)
    support = core.reasoner._support  # noqa: SLF001
    assert support is not None
    assert not any(o is support for o in gc.get_objects())


@pytest.mark.parametrize("start", ["from_turtle", "store_without_facts_file"])
def test_a_reasoner_built_at_the_start_freezes_the_first_updates_support_counts_too(tmp_path: Path, start: str) -> None:
    """A start that builds the reasoner (no store yet, or a store whose facts file is gone: a stop
    that was not clean) keeps the same collector policy as a deferred one."""
    import gc

    store = tmp_path / "s"
    if start == "store_without_facts_file":
        first = KnowledgeCore(SITE, site_name="paper", store_path=store)
        first.flush()
        del first
        for f in store.glob("*facts*"):
            f.unlink()
    try:
        core = KnowledgeCore(SITE, site_name="paper", store_path=store, freeze=True)
        assert core.reasoner_built  # built at the start: not the deferred path
        _assert_first_update_frozen(core)
    finally:
        gc.unfreeze()
