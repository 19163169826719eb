"""The dispatcher core's table: idempotency, priorities, execution, cancel, robot loss and failure."""

from __future__ import annotations

import pytest

from schemas import TaskKind, TosmError
from schemas.fleet import (
    AllocateRequest,
    FleetCancelRequest,
    FleetTaskState,
    Obstacle,
    SubmitRequest,
    SubmitStatus,
    TasksRequest,
)
from schemas.robot import EventStatus, TaskEvent, TaskEventKind, TaskOutcome, TaskResult
from services.dispatcher.core import DispatcherCore
from services.dispatcher.table import Effects
from tests.dispatcher.synthetic import TablePlanner

S = FleetTaskState
PLACES = ("a", "b", "c", "d")


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _planner(barred: dict[str, frozenset[str]] | None = None) -> TablePlanner:
    # r1 is twice as slow as r0; both start at a; travel between distinct places: 10 s (r0)
    travel = {(r, x, y): (0.0 if x == y else 10.0 * k) for r, k in (("r0", 1), ("r1", 2)) for x in PLACES
              for y in PLACES}
    return TablePlanner(robots={"r0": "a", "r1": "a"}, travel=travel, barred=barred or {})


def _core(barred: dict[str, frozenset[str]] | None = None, live: tuple[str, ...] = ("r0", "r1")
          ) -> tuple[DispatcherCore, Clock]:
    clock = Clock()
    core = DispatcherCore(_planner(barred), clock=clock, places={p: ("Room",) for p in PLACES})
    core.know_robots(["r0", "r1"])
    for r in live:
        core.robot_seen(r, "a")
    return core, clock


def _go(goal: str, **kw: object) -> SubmitRequest:
    return SubmitRequest(task=TaskKind.GUIDANCE, goal=goal, **kw)  # type: ignore[arg-type]


def _final(robot: str, task_id: str, outcome: TaskOutcome, place: str, reason: str = "") -> TaskEvent:
    return TaskEvent(robot=robot, task_id=task_id, seq=9, kind=TaskEventKind.FINISHED, final=True,
                     status=EventStatus(outcome.value), result=TaskResult(robot=robot, task_id=task_id, outcome=outcome,
                                                             place=place, reason=reason))


def _states(eff: Effects) -> list[tuple[str, S]]:
    return [(e.task_id, e.state) for e in eff.events]


def test_submit_picks_the_soonest_finish_and_starts_it() -> None:
    core, _ = _core()
    rep, eff = core.submit(_go("b"))
    assert (rep.status, rep.robot, rep.estimate_start, rep.estimate_finish) == (SubmitStatus.ASSIGNED, "r0", 0.0, 10.0)
    assert "r0 finishes soonest" in rep.reason and "r1 at 20 s" in rep.reason
    assert eff.starts == [("r0", rep.task_id)] and _states(eff) == [(rep.task_id, S.ASSIGNED)]
    req = core.start_request(rep.task_id)
    assert (req.robot, req.goal, req.request_id, req.start) == ("r0", "b", rep.task_id, None)
    # the next task: r0 is busy until 10 s and then at b (10 s more); r1 from a takes 20 s: a tie broken by delay/name
    rep2, _ = core.submit(_go("c"))
    assert rep2.robot == "r0" and rep2.estimate_start == 10.0 and rep2.estimate_finish == 20.0
    rep3, _ = core.submit(_go("d"))
    assert rep3.robot == "r1" and rep3.estimate_finish == 20.0  # r0 would finish at 30 s


def test_idempotent_submit_by_client_id() -> None:
    core, _ = _core()
    a, eff_a = core.submit(_go("b", id="order-1"))
    b, eff_b = core.submit(_go("b", id="order-1"))
    assert b.task_id == a.task_id and b.duplicate and not a.duplicate and eff_b == Effects()
    assert len(core.tasks(TasksRequest()).tasks) == 1
    with pytest.raises(TosmError) as ei:
        core.submit(_go("c", id="order-1"))
    assert "order-1" in ei.value.message


def test_priorities_go_ahead_in_the_queue_and_move_estimates() -> None:
    core, _ = _core(live=("r0",))
    first, _ = core.submit(_go("b"))  # executing on r0
    low, _ = core.submit(_go("c", priority=0))
    high, eff = core.submit(_go("d", priority=5))
    assert core.robots["r0"].queue == [high.task_id, low.task_id]
    moved = [e for e in eff.events if e.task_id == low.task_id]
    assert moved and moved[0].state is S.ASSIGNED and "goes ahead" in moved[0].reason
    assert moved[0].estimate_start == high.estimate_finish
    assert first.task_id not in core.robots["r0"].queue


def test_execution_follows_the_robot_events() -> None:
    core, clock = _core()
    rep, eff = core.submit(_go("b"))
    nxt, _ = core.submit(_go("c"))
    assert nxt.robot == "r0"
    eff = core.start_answer("r0", rep.task_id, True)
    assert _states(eff) == [(rep.task_id, S.EXECUTING)]
    clock.t = 12.0
    eff = core.robot_event(_final("r0", rep.task_id, TaskOutcome.SUCCEEDED, "b"))
    assert (rep.task_id, S.SUCCEEDED) in _states(eff) and eff.events[0].final
    assert eff.starts == [("r0", nxt.task_id)]
    # the queued task's estimate follows the real end (12 s, not 10 s)
    assert core.table.get(nxt.task_id).estimate_start == 12.0
    # events of tasks that are not the robot's current one are ignored
    assert core.robot_event(_final("r0", rep.task_id, TaskOutcome.SUCCEEDED, "b")) == Effects()
    hist = [h.state for h in core.tasks(TasksRequest(task_ids=(rep.task_id,))).tasks[0].history]
    assert hist == [S.ASSIGNED, S.EXECUTING, S.SUCCEEDED]


def test_a_lost_robot_gives_its_tasks_to_the_others() -> None:
    core, clock = _core()
    a, _ = core.submit(_go("b"))
    b, _ = core.submit(_go("c"))
    assert a.robot == b.robot == "r0"
    core.start_answer("r0", a.task_id, True)
    clock.t = 3.0
    eff = core.robot_lost("r0", "left the bus (liveliness token gone)")
    assert eff.cancels == [("r0", a.task_id)]
    moved = {e.task_id: e for e in eff.events}
    for tid in (a.task_id, b.task_id):
        assert moved[tid].state is S.ASSIGNED and moved[tid].robot == "r1" and moved[tid].previous_robot == "r0"
        assert "r0 left the bus" in moved[tid].reason
    assert eff.starts == [("r1", a.task_id)]
    assert core.robots["r1"].queue == [b.task_id]


def test_queued_while_only_an_offline_robot_can_then_assigned_when_it_joins() -> None:
    core, _ = _core(barred={"r0": frozenset({"d"})}, live=("r0",))
    rep, eff = core.submit(_go("d"))
    assert rep.status is SubmitStatus.QUEUED and rep.robot == ""
    r0 = next(c for c in rep.candidates if c.robot == "r0")
    r1 = next(c for c in rep.candidates if c.robot == "r1")
    assert r0.obstacle is Obstacle.AREA and r0.subject == "d"
    assert r1.obstacle is Obstacle.ROBOT and r1.duration == 20.0
    eff = core.robot_seen("r1", "a")
    assert _states(eff) == [(rep.task_id, S.ASSIGNED)] and eff.starts == [("r1", rep.task_id)]


def test_refused_names_every_robot() -> None:
    core, _ = _core(barred={"r0": frozenset({"d"}), "r1": frozenset({"d"})})
    rep, eff = core.submit(_go("d"))
    assert rep.status is SubmitStatus.REFUSED
    assert "r0: area d" in rep.reason and "r1: area d" in rep.reason
    assert _states(eff) == [(rep.task_id, S.FAILED)] and eff.events[0].final


def test_failure_and_refusal_move_the_task_then_give_up() -> None:
    core, _ = _core()
    rep, _ = core.submit(_go("b"))
    eff = core.start_answer("r0", rep.task_id, False, "r0 is busy with task x")
    assert eff.events[-1].robot == "r1" and "r0 refused it" in eff.events[-1].reason
    core.start_answer("r1", rep.task_id, True)
    eff = core.robot_event(_final("r1", rep.task_id, TaskOutcome.FAILED, "a", reason="stuck"))
    # both robots have failed or refused it: nobody is left
    assert eff.events[-1].state is S.FAILED and "r1 could not finish it (failed: stuck)" in eff.events[-1].reason


def test_cancel_queued_and_running() -> None:
    core, _ = _core(live=("r0",))
    run, _ = core.submit(_go("b"))
    wait, _ = core.submit(_go("c"))
    rep, eff = core.cancel(FleetCancelRequest(task_id=wait.task_id))
    assert rep.cancelled and _states(eff) == [(wait.task_id, S.CANCELLED)] and core.robots["r0"].queue == []
    rep, eff = core.cancel(FleetCancelRequest(task_id=run.task_id))
    assert rep.cancelled and eff.cancels == [("r0", run.task_id)] and not eff.events
    eff = core.robot_event(_final("r0", run.task_id, TaskOutcome.CANCELLED, "a"))
    assert _states(eff) == [(run.task_id, S.CANCELLED)] and eff.events[0].reason == "cancelled by request"
    rep, _ = core.cancel(FleetCancelRequest(task_id=run.task_id))
    assert not rep.cancelled and "already cancelled" in rep.reason
    with pytest.raises(TosmError):
        core.cancel(FleetCancelRequest(task_id="t-99"))


def test_allocate_is_a_dry_run() -> None:
    core, _ = _core()
    before = core.tasks(TasksRequest())
    reply = core.allocate(AllocateRequest(tasks=(_go("b", id="x"), _go("c", id="y"), _go("d", id="z"))))
    assert core.tasks(TasksRequest()) == before and all(not v.queue for v in core.robots.values())
    slots = {s.task: (o.robot, s) for o in reply.orders for s in o.slots}
    assert set(slots) == {"x", "y", "z"}
    # optimal: r0 does two (10 + 10 s), r1 one (20 s): makespan 20 s
    assert reply.makespan == 20.0 and reply.method.value == "exact"


def test_a_task_is_given_up_after_max_attempts() -> None:
    clock = Clock()
    core = DispatcherCore(_planner(), clock=clock, places={p: ("Room",) for p in PLACES}, max_attempts=1)
    core.know_robots(["r0", "r1"])
    core.robot_seen("r0", "a")
    core.robot_seen("r1", "a")
    rep, _ = core.submit(_go("b"))
    core.start_answer("r0", rep.task_id, True)
    eff = core.robot_event(_final("r0", rep.task_id, TaskOutcome.FAILED, "a", reason="stuck"))
    # r1 could take it, but the one attempt allowed is used up
    assert _states(eff) == [(rep.task_id, S.FAILED)] and "given up after 1 attempts" in eff.events[0].reason
    assert eff.events[0].final and not eff.starts
