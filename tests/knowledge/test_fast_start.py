"""A restart from the store takes the stored closure when this engine wrote it, and reasons again
(repairing the inferred graph) when it did not."""

from __future__ import annotations

from pathlib import Path

from schemas import ChangeKind, DoorState, MapChange, MapUpdate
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
