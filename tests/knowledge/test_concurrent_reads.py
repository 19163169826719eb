"""On-demand reads answered from the last committed state while the writer works, never older than
an acknowledged update (read-your-writes)."""

from __future__ import annotations

import threading
from functools import cache

from schemas import ChangeKind, DoorState, MapChange, MapUpdate, OnDemandDatabase, OnDemandDelta, UpdateAck
from schemas.ondemand import patch
from services.knowledge.core import KnowledgeCore
from services.knowledge.ondemand import build_ondemand
from services.knowledge.reader_worker import Commit
from services.knowledge.sites import resolve_site

ROBOT = "kirobot1"


@cache
def _site() -> str:
    return resolve_site("paper").turtle


def _door(i: int) -> MapUpdate:
    state = DoorState.CLOSED if i % 2 == 0 else DoorState.OPEN
    return MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor114", state=state),))


def test_a_read_completes_while_an_update_is_held_in_progress() -> None:
    core = KnowledgeCore(_site(), site_name="paper")
    db0 = core.ondemand(ROBOT)
    r0 = core.revision
    held, release = threading.Event(), threading.Event()

    def hold(_c: Commit) -> None:  # called inside the update's commit, with the writer's lock held
        held.set()
        assert release.wait(30)

    core.on_commit = hold
    acks: list[UpdateAck] = []
    writer = threading.Thread(target=lambda: acks.append(core.apply(_door(0))[0]))
    writer.start()
    try:
        assert held.wait(30)
        now = core.ondemand_read(ROBOT, since=r0)  # the writer holds its lock: answered without it
        assert isinstance(now, OnDemandDelta) and now.revision == r0 and not now.places
        assert core.ondemand_read(ROBOT) is db0
        # what the writer has not committed is not answered from the old state
        assert core.ondemand_read(ROBOT, since=r0, min_revision=r0 + 1) is None
        assert writer.is_alive() and not acks
    finally:
        release.set()
        writer.join(30)
    core.on_commit = lambda _c: None
    (ack,) = acks
    assert ack.revision == r0 + 1
    # after the ack the old state is gone: nothing built at the new revision yet, so the writer answers
    assert core.ondemand_read(ROBOT, since=r0, min_revision=ack.revision) is None
    assert core.ondemand_read(ROBOT, since=r0) is None
    delta = core.ondemand_since(ROBOT, r0, min_revision=ack.revision)
    assert isinstance(delta, OnDemandDelta) and delta.revision == ack.revision
    fresh = build_ondemand(core.facts, ROBOT, core.revision, why=core.rule_of)
    assert patch(db0, delta) == fresh
    # now published: another asker holding r0 gets the same delta without the writer, one at r0+1 an empty one
    again = core.ondemand_read(ROBOT, since=r0)
    assert isinstance(again, OnDemandDelta) and patch(db0, again) == fresh
    same = core.ondemand_read(ROBOT, since=ack.revision)
    assert isinstance(same, OnDemandDelta) and same.revision == ack.revision and not same.places
    # a read numbered before this revision's commit is not answered from it (replay order)
    assert core.ondemand_read(ROBOT, numbered=r0) is None


def test_every_read_sees_every_acknowledged_update() -> None:
    """A reader asks in a loop (without the writer when it can, else after it) while updates are
    acknowledged one after another: no answer is older than the last ack seen before asking."""
    core = KnowledgeCore(_site(), site_name="paper")
    core.ondemand(ROBOT)
    last_ack = [core.revision]
    done = threading.Event()
    seen: list[tuple[int, int, bool]] = []  # (last ack before asking, revision answered, without the writer)
    errors: list[BaseException] = []

    def reader() -> None:
        held = core.ondemand(ROBOT)
        try:
            while not done.is_set() or held.revision < last_ack[0]:
                floor = last_ack[0]
                got = core.ondemand_read(ROBOT, since=held.revision, min_revision=floor)
                fast = got is not None
                if got is None:
                    got = core.ondemand_since(ROBOT, held.revision, min_revision=floor)
                held = patch(held, got) if isinstance(got, OnDemandDelta) else got
                assert isinstance(held, OnDemandDatabase)
                seen.append((floor, held.revision, fast))
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test's thread
            errors.append(exc)

    t = threading.Thread(target=reader)
    t.start()
    try:
        for i in range(40):
            ack, _event = core.apply(_door(i))
            last_ack[0] = ack.revision
    finally:
        done.set()
        t.join(60)
    assert not errors, errors
    assert all(rev >= floor for floor, rev, _fast in seen)
    assert seen[-1][1] == core.revision
    assert any(fast for _f, _r, fast in seen)  # some were answered without the writer
    assert core.ondemand(ROBOT) == build_ondemand(core.facts, ROBOT, core.revision, why=core.rule_of)


def test_the_writer_answers_every_asker_as_the_published_state_does() -> None:
    """Two askers hold a robot's database at revision 0 and ask after an update: the first gets
    the writer's answer, the second the published state's (live) or the writer's (replay); both
    must be the same delta, or a recording would not replay."""
    live, replay = KnowledgeCore(_site(), site_name="paper"), KnowledgeCore(_site(), site_name="paper")
    change = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor35"),))
    for core in (live, replay):
        core.ondemand("kirobot1")
        core.apply(change)
    first = live.ondemand_since("kirobot1", 0)
    second_live = live.ondemand_read("kirobot1", 0)
    assert replay.ondemand_since("kirobot1", 0) == first
    second_replay = replay.ondemand_since("kirobot1", 0)
    assert isinstance(first, OnDemandDelta) and second_live == second_replay == first
    for core in (live, replay):  # and one that holds the current database gets the empty delta
        current = core.ondemand_since("kirobot1", 1)
        assert isinstance(current, OnDemandDelta) and not current.places and current == live.ondemand_read("kirobot1", 1)
