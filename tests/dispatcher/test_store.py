"""Task persistence: a restarted dispatcher (a new core over the same SQLite file) lists the same
tasks, a client id submitted again is still one task, finished tasks stay finished, and tasks that
were assigned or running go back to the pool with an event saying why (a running one is also
cancelled on its robot), then are placed again when the robots come back."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from schemas import TaskKind, TosmError
from schemas.fleet import FleetTaskState, SubmitRequest, SubmitStatus, TasksRequest
from schemas.robot import TaskOutcome
from services.dispatcher.core import DispatcherCore
from services.dispatcher.store import TaskStore
from services.dispatcher.table import Effects
from tests.dispatcher.test_core import PLACES, Clock, _final, _planner

S = FleetTaskState


def _core(store: TaskStore, clock: Clock) -> tuple[DispatcherCore, Effects]:
    """What the adapter does at start: a core, the site's robots, the stored tasks taken back."""
    core = DispatcherCore(_planner(), clock=clock, places={p: ("Room",) for p in PLACES})
    core.know_robots(["r0", "r1"])
    eff = core.restore(store.load())
    _run(core, store, eff)
    return core, eff


def _run(core: DispatcherCore, store: TaskStore, eff: Effects) -> Effects:
    """What the adapter does after each call: the changed tasks saved, and the core told so."""
    records = core.stored(eff)
    store.save(records)
    core.written(records)
    return eff


def _go(goal: str, **kw: object) -> SubmitRequest:
    return SubmitRequest(task=TaskKind.GUIDANCE, goal=goal, **kw)  # type: ignore[arg-type]


def test_a_restarted_dispatcher_has_the_same_tasks(tmp_path: Path) -> None:
    path = tmp_path / "fleet" / "tasks.sqlite"
    clock = Clock()
    store = TaskStore(path)
    core, _ = _core(store, clock)
    for r in ("r0", "r1"):
        _run(core, store, core.robot_seen(r, "a"))
    done, eff = core.submit(_go("b", id="order-1"))
    _run(core, store, eff)
    _run(core, store, core.start_answer("r0", done.task_id, True))
    clock.t = 10.0
    _run(core, store, core.robot_event(_final("r0", done.task_id, TaskOutcome.SUCCEEDED, "b")))
    running, eff = core.submit(_go("c", id="order-2"))
    _run(core, store, eff)
    _run(core, store, core.start_answer(running.robot, running.task_id, True))
    behind, eff = core.submit(_go("d", id="order-3"))
    _run(core, store, eff)
    before = core.tasks(TasksRequest())
    assert [t.state for t in before.tasks] == [S.SUCCEEDED, S.EXECUTING, S.ASSIGNED]
    store.undeclare()

    # the restart: a new store over the same file, a new core (no robot seen yet)
    clock2 = Clock()
    clock2.t = 11.0
    store2 = TaskStore(path)
    core2, eff = _core(store2, clock2)
    after = core2.tasks(TasksRequest())
    assert [t.task_id for t in after.tasks] == [t.task_id for t in before.tasks]
    assert [t.request for t in after.tasks] == [t.request for t in before.tasks]
    assert after.tasks[0] == before.tasks[0]  # finished: as it ended, history and all
    assert [t.state for t in after.tasks] == [S.SUCCEEDED, S.QUEUED, S.QUEUED]
    why = {e.task_id: e.reason for e in eff.events}
    assert set(why) == {running.task_id, behind.task_id}
    assert all(r.startswith("the dispatcher restarted") for r in why.values())
    assert f"executing on {running.robot}" in why[running.task_id]
    assert eff.cancels == [(running.robot, running.task_id)]  # the robot stops it: it is planned again
    # the same client id is still one task (the first reply again), a new one continues the numbering
    again, eff = core2.submit(_go("c", id="order-2"))
    assert again.duplicate and again.task_id == running.task_id and eff == Effects()
    new, eff = core2.submit(_go("b", id="order-4"))
    _run(core2, store2, eff)
    assert new.task_id == "t-4" and new.status is SubmitStatus.QUEUED  # no robot seen yet
    # the robots come back: the pool is placed again
    eff = _run(core2, store2, core2.robot_seen("r0", "a"))
    assert {running.task_id, behind.task_id, new.task_id} <= {e.task_id for e in eff.events
                                                               if e.state is S.ASSIGNED}
    store2.undeclare()
    # and a third start reads what the second wrote
    store3 = TaskStore(path)
    core3, _ = _core(store3, Clock())
    assert len(core3.tasks(TasksRequest()).tasks) == 4
    store3.undeclare()


def test_without_a_path_the_store_is_in_memory() -> None:
    store = TaskStore()
    core, _ = _core(store, Clock())
    _run(core, store, core.robot_seen("r0", "a"))
    rep, eff = core.submit(_go("b"))
    _run(core, store, eff)
    assert [s.task.task_id for s in store.load()] == [rep.task_id]
    store.undeclare()


def test_a_store_that_is_not_ours_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "tasks.sqlite"
    TaskStore(path).undeclare()
    with sqlite3.connect(path) as db:
        db.execute("INSERT INTO tasks (number, task_id, body) VALUES (1, 't-1', x'00ff')")
    with pytest.raises(TosmError) as ei:
        TaskStore(path).load()
    assert "t-1" in ei.value.message and str(path) in ei.value.message
    (tmp_path / "text").write_text("not a database at all " * 100)
    with pytest.raises(TosmError) as ei:
        TaskStore(tmp_path / "text")
    assert "--store" in ei.value.message


def test_a_call_that_changed_no_task_writes_nothing_and_one_that_did_writes_what_it_changed(tmp_path: Path) -> None:
    """Robots seen at new places (most of the dispatcher's calls in a busy fleet) change no task:
    nothing is written; the stored copy still equals the table after every call."""
    clock = Clock()
    store = TaskStore(tmp_path / "tasks.sqlite")
    core, _ = _core(store, clock)
    for r in ("r0", "r1"):
        _run(core, store, core.robot_seen(r, "a"))
    first, eff = core.submit(_go("b"))
    _run(core, store, eff)
    second, eff = core.submit(_go("c"))
    _run(core, store, eff)
    assert core.stored(core.robot_seen("r0", "b")) == []  # a live robot seen elsewhere: no task changed
    other = "r1" if first.robot == "r0" else "r0"
    assert core.stored(core.start_answer(other, first.task_id, True)) == []  # not its task: nothing happened
    started = core.start_answer(first.robot, first.task_id, True)
    written = {s.task.task_id for s in core.stored(started)}
    assert first.task_id in written  # its EXECUTING (and the new estimates)
    _run(core, store, started)
    assert core.stored(core.start_answer(first.robot, first.task_id, True)) == []  # heard twice: no change
    table = {e.task_id: e.stored() for e in core.table.entries.values()}
    assert {s.task.task_id: s for s in store.load()} == table


def test_a_busy_queue_writes_only_the_tasks_that_changed_and_the_store_stays_the_table(tmp_path: Path) -> None:
    """A dozen tasks queued behind two robots: each call writes the tasks it touched and those whose
    estimates moved, not every unfinished one, and after every call the store equals the table."""
    clock = Clock()
    store = TaskStore(tmp_path / "tasks.sqlite")
    core, _ = _core(store, clock)
    for r in ("r0", "r1"):
        _run(core, store, core.robot_seen(r, "a"))
    replies = []
    for i in range(12):
        rep, eff = core.submit(_go("bcd"[i % 3]))
        replies.append(rep)
        _run(core, store, eff)
    writes = []
    for step in range(12):
        running = [e for e in core.table.entries.values() if e.state in (S.ASSIGNED, S.EXECUTING)
                   and core.robots[e.robot].current == e.task_id]
        if not running:
            break
        e = running[0]
        if e.state is S.ASSIGNED:
            eff = core.start_answer(e.robot, e.task_id, True)
        else:
            clock.t += 5.0
            eff = core.robot_event(_final(e.robot, e.task_id, TaskOutcome.SUCCEEDED, e.request.goal or "a"))
        records = core.stored(eff)
        unfinished = sum(x.state not in (S.SUCCEEDED, S.FAILED, S.CANCELLED) for x in core.table.entries.values())
        writes.append((len(records), unfinished))
        store.save(records)
        core.written(records)
        assert {s.task.task_id: s for s in store.load()} == {x.task_id: x.stored() for x in core.table.entries.values()}, step
    assert len(writes) >= 8
    assert sum(w for w, _u in writes) < sum(u for _w, u in writes) / 2, writes  # far fewer than every unfinished one
