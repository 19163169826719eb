"""A submission's candidates are planned concurrently and outside the dispatcher's lock, in rounds
(`DispatcherHandlers.submit`, `DispatcherCore.try_submit`): the plans are in flight together, the
lock is free while they are, the choice is the one planning each robot in turn makes, and what
changed while they were made (a robot taken by another submission, a reservation on the route) is
seen before the task is recorded."""

from __future__ import annotations

import random
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest

from bench.bench_fleet import fleet_site
from bench.fleet_tasks import random_tasks, task_places
from schemas import Keys, PlanReply, PlanRequest, PlanStatus, TaskKind, decode, encode
from schemas.fleet import ReserveRequest, ReserveStatus, SubmitReply, SubmitRequest, SubmitStatus
from services.common.bus import Request
from services.dispatcher.bounds import geometry_of
from services.dispatcher.core import DispatcherCore
from services.dispatcher.costs import Planned
from services.dispatcher.handlers import DispatcherHandlers
from services.dispatcher.sharing import ResourceService, planning_with_waits
from services.dispatcher.site import PLACES_QUERY, place_kinds, stuff_place, stuff_query
from services.planner.core import PlannerCore
from tests.dispatcher.synthetic import TablePlanner

PLACES = ("a", "b", "c", "d")


def _submit(h: DispatcherHandlers, req: SubmitRequest) -> SubmitReply:
    return decode(h.submit(Request(key="t/fleet/submit", payload=encode(req))).payload, SubmitReply)


def _table(speeds: dict[str, float]) -> TablePlanner:
    travel = {(r, x, y): (0.0 if x == y else k) for r, k in speeds.items() for x in PLACES for y in PLACES}
    return TablePlanner(robots=dict.fromkeys(speeds, "a"), travel=travel)


def _core(plan: Any, robots: list[str], **kw: Any) -> DispatcherCore:
    core = DispatcherCore(plan, clock=lambda: 0.0, places={p: ("Room",) for p in PLACES}, **kw)
    core.know_robots(robots)
    for r in robots:
        core.robot_seen(r, "a")
    return core


def test_the_candidates_are_in_flight_together_and_the_lock_is_free_meanwhile() -> None:
    n = 6
    table = _table({f"r{i}": 10.0 + i for i in range(n)})
    gate = threading.Barrier(n, timeout=10.0)  # passes only when n plans are in flight at once
    lock_free: list[bool] = []
    h: DispatcherHandlers

    def plan(req: PlanRequest) -> PlanReply:
        if table.calls < n:
            gate.wait()  # a serial dispatcher would break the barrier here, after 10 s
        got = h.lock.acquire(blocking=False)  # robot events and other submissions may go on
        if got:
            h.lock.release()
        lock_free.append(got)
        return table(req)

    core = _core(plan, sorted(table.robots))
    with ThreadPoolExecutor(n) as pool:
        h = DispatcherHandlers(core, Keys("t"), plans=pool.map, width=n)
        rep = _submit(h, SubmitRequest(task=TaskKind.GUIDANCE, goal="b"))
    assert rep.status is SubmitStatus.ASSIGNED and rep.robot == "r0" and rep.estimate_finish == 10.0
    assert not gate.broken and len(lock_free) == n and all(lock_free)
    assert h.last is not None and h.last.planned == n and h.last.rounds == 2


def test_two_concurrent_submissions_do_not_both_take_the_free_robot() -> None:
    """Both are planned on the same state (both robots free); the one recorded second sees the
    first on r0 and goes to r1, which finishes sooner than r0 after the first (15 s < 20 s)."""
    table = _table({"r0": 10.0, "r1": 15.0})
    gate = threading.Barrier(4, timeout=10.0)  # both submissions' first plans in flight together
    first = threading.Lock()

    def plan(req: PlanRequest) -> PlanReply:
        with first:
            early = table.calls < 4
            rep = table(req)
        if early:
            gate.wait()
        return rep

    core = _core(plan, ["r0", "r1"])
    with ThreadPoolExecutor(4) as pool:
        h = DispatcherHandlers(core, Keys("t"), plans=pool.map, width=2)
        with ThreadPoolExecutor(2) as clients:
            a, b = clients.map(lambda g: _submit(h, SubmitRequest(task=TaskKind.GUIDANCE, goal=g)), ["b", "c"])
    assert not gate.broken
    assert {a.robot, b.robot} == {"r0", "r1"}
    by_robot: dict[str, list[tuple[float, float]]] = {}
    for rep in (a, b):
        assert rep.status is SubmitStatus.ASSIGNED and rep.estimate_start == 0.0
        by_robot.setdefault(rep.robot, []).append((rep.estimate_start, rep.estimate_finish or 0.0))
    assert all(len(v) == 1 for v in by_robot.values())
    assert core.robots["r0"].current is not None and core.robots["r1"].current is not None
    assert sorted(e.task_id for e in core.table.entries.values()) == sorted([a.task_id, b.task_id])


def test_a_reservation_made_while_planning_is_seen_before_the_task_is_recorded() -> None:
    """r0's plan passes the car ev; r1's goes round it (30 s). While the plans were being made a
    robot took ev for 100 s: r0's plan no longer holds, is made again with the wait, and r1 wins."""
    clock = [0.0]
    sharing = ResourceService({"ev": "an elevator car"}, clock=lambda: clock[0])
    asked: list[PlanRequest] = []

    def plan(req: PlanRequest) -> PlanReply:
        asked.append(req)
        start = req.start or "a"
        if req.robot == "r0":
            return PlanReply(status=PlanStatus.SOLVED_OPTIMAL, robot="r0", task=req.task, duration=10.0,
                             behaviors=(("goto_place", "r0", start, "ev"), ("goto_place", "r0", "ev", req.goal or "")))
        return PlanReply(status=PlanStatus.SOLVED_OPTIMAL, robot="r1", task=req.task, duration=30.0,
                         behaviors=(("goto_place", "r1", start, req.goal or ""),))

    checked = planning_with_waits(plan, sharing)
    core = _core(lambda r: checked(r).reply, ["r0", "r1"], checked=checked)
    taken: list[ReserveStatus] = []

    def plans_then_a_reservation(fn: Any, reqs: list[PlanRequest]) -> list[Planned]:
        out = list(map(fn, reqs))
        if not taken:  # between the plans and the round that records the task
            taken.append(sharing.reserve(ReserveRequest(robot="r9", resources=("ev",), expected=100.0))[0].status)
        return out

    h = DispatcherHandlers(core, Keys("t"), plans=plans_then_a_reservation, width=2)
    rep = _submit(h, SubmitRequest(task=TaskKind.GUIDANCE, goal="b"))
    assert taken == [ReserveStatus.GRANTED]
    assert rep.robot == "r1" and rep.estimate_finish == 30.0, rep.reason
    r0 = next(c for c in rep.candidates if c.robot == "r0")
    assert r0.duration == 110.0  # made again, with the car's wait
    assert [r.robot for r in asked].count("r0") == 2 and asked[-1].waits == (("ev", 100.0),)
    assert h.last is not None and h.last.stale == 1


def _two_cores(site: str, robots: int) -> tuple[Any, DispatcherCore, DispatcherCore]:
    """The site's knowledge, and two dispatcher cores over one in-process planner (pruning by lower
    bounds, deliveries whose stuff the map places), every robot seen where it starts."""
    kc, starts = fleet_site(site, robots, seed=2)
    planner = PlannerCore(ondemand=kc.ondemand)
    places = place_kinds(kc.query(PLACES_QUERY).body)
    geometry = {r: geometry_of(kc.ondemand(r)) for r in kc.robots()}
    one = threading.Lock()  # the in-process knowledge core is asked by one plan at a time

    def plan(req: PlanRequest) -> PlanReply:
        with one:
            return planner.plan(req)

    def locate(stuff: str) -> str | None:
        q = stuff_query(stuff)
        return stuff_place(kc.query(q).body) if q else None

    cores = [DispatcherCore(plan, clock=lambda: 0.0, places=places, geometry=geometry.get, locate=locate)
             for _ in range(2)]
    for core in cores:
        for r in kc.robots():
            core.robot_seen(r, starts[r])
    return kc, cores[0], cores[1]


@pytest.mark.parametrize("width", [1, 3, 8])
def test_the_rounds_choose_what_planning_each_robot_in_turn_chooses(width: int) -> None:
    """On the paper site with 12 robots (pruning by lower bounds, queues ahead, homes, deliveries
    whose stuff lies elsewhere) every reply is the serial one, candidates and reasons included."""
    kc, serial, rounds = _two_cores("paper", 12)
    rounds_total = 0
    with ThreadPoolExecutor(width) as pool:
        h = DispatcherHandlers(rounds, Keys("t"), plans=pool.map, width=width)
        for req in random_tasks(task_places(kc), random.Random(5), 20):
            want, _eff = serial.submit(req)
            got = _submit(h, req)
            assert got == want, (req, got.reason, want.reason)
            assert h.last is not None
            rounds_total += h.last.rounds
    assert rounds_total > 20  # the plans were made between rounds, not under the lock
    assert [(e.task_id, e.robot, e.estimate_finish) for e in serial.table.entries.values()] == \
        [(e.task_id, e.robot, e.estimate_finish) for e in rounds.table.entries.values()]


@pytest.mark.parametrize(("site", "robots"), [("paper", 12), ("gen:buildings=2,floors=2,rooms=4,grid=3x3,seed=3", 16)])
def test_a_round_asks_the_most_promising_robots_first(site: str, robots: int) -> None:
    """With room for 8 plans a round, a round with no feasible plan yet asks only the robots whose
    bound is near the lowest (`placement.SPREAD`): at most 4 plans a task where asking 8 at once made
    8 or more, and every reply is the serial one."""
    kc, serial, rounds = _two_cores(site, robots)
    planned = tasks = 0
    with ThreadPoolExecutor(8) as pool:
        h = DispatcherHandlers(rounds, Keys("t"), plans=pool.map, width=8)
        for req in random_tasks(task_places(kc), random.Random(5), 20):
            want, _eff = serial.submit(req)
            assert _submit(h, req) == want, req
            assert h.last is not None
            planned += h.last.planned
            tasks += 1
    assert planned <= 4 * tasks, (planned, tasks)


def test_plans_that_never_hold_end_in_a_round_that_plans_under_the_lock() -> None:
    """A fleet whose state changes faster than it is planned (here: no plan ever holds) still gets
    its task placed: after a bounded number of rounds the last one plans what it lacks itself."""
    table = _table({"r0": 10.0, "r1": 15.0})
    core = _core(table, ["r0", "r1"], checked=lambda req: Planned(table(req), holds=lambda: False))
    h = DispatcherHandlers(core, Keys("t"), width=2, rounds=3)
    rep = _submit(h, SubmitRequest(task=TaskKind.GUIDANCE, goal="b"))
    assert rep.status is SubmitStatus.ASSIGNED and rep.robot == "r0" and rep.estimate_finish == 10.0
    assert h.last is not None and h.last.rounds == 3 + 4 * 2 // 2 and h.last.stale >= h.last.rounds - 1
