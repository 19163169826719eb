"""The exact allocation is optimal: it equals a brute-force enumeration on random instances."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import pytest

from schemas.fleet import AllocationMethod
from services.dispatcher.allocate import (
    INF,
    Free,
    Job,
    LegFn,
    Value,
    evaluate,
    exact,
    lower_bounds,
    regret,
    relocate,
)
from services.dispatcher.batch import allocate_batch
from services.dispatcher.costs import Costs
from tests.dispatcher.synthetic import instance


def _setup(seed: int, n: int, m: int, **kw: bool) -> tuple[list[Free], list[Job], Costs, LegFn]:
    planner, tasks = instance(seed, n, m, **kw)
    costs = Costs(planner, dict(enumerate(tasks)), places={}, homes={})
    frees = [Free(robot=r, available=float(i * 7), place=p) for i, (r, p) in enumerate(planner.robots.items())]
    jobs = [Job(key=t.id, priority=t.priority, deadline=t.deadline) for t in tasks]
    return frees, jobs, costs, costs.duration


def brute_force(frees: Sequence[Free], jobs: Sequence[Job], leg: LegFn, todo: Sequence[int]) -> Value:
    """Every assignment of tasks to robots and every order on each robot."""
    best = INF
    m = len(frees)
    for assign in itertools.product(range(m), repeat=len(todo)):
        groups = [[j for j, a in zip(todo, assign, strict=True) if a == r] for r in range(m)]
        for perms in itertools.product(*(itertools.permutations(g) for g in groups)):
            s = evaluate(frees, jobs, leg, {f.robot: p for f, p in zip(frees, perms, strict=True)})
            if s is not None and s.value < best:
                best = s.value
    return best


def _assignable(frees: Sequence[Free], jobs: Sequence[Job], leg: LegFn) -> list[int]:
    lb = lower_bounds(frees, len(jobs), leg)
    return [j for j in range(len(jobs)) if any(lb[r][j] < math.inf for r in range(len(frees)))]


@pytest.mark.parametrize("seed", range(40))
def test_exact_equals_brute_force(seed: int) -> None:
    n, m = 3 + seed % 4, 1 + seed % 3  # up to 6 tasks x 3 robots
    frees, jobs, _costs, leg = _setup(seed, n, m)
    todo = _assignable(frees, jobs, leg)
    got = exact(frees, jobs, leg, todo)
    want = brute_force(frees, jobs, leg, todo)
    if want == INF:
        assert got is None
        return
    assert got is not None
    assert got.value[0] == want[0] and got.value[1] == pytest.approx(want[1]) and got.value[2] == pytest.approx(want[2])
    # the schedule it returns has the value it claims, and does every task once
    again = evaluate(frees, jobs, leg, {r: [s.job for s in seq] for r, seq in got.orders.items()})
    assert again is not None and again.value == pytest.approx(got.value)
    assert sorted(s.job for seq in got.orders.values() for s in seq) == sorted(todo)


@pytest.mark.parametrize("seed", range(20))
def test_regret_is_feasible_and_never_better_than_exact(seed: int) -> None:
    frees, jobs, _costs, leg = _setup(100 + seed, 6, 3)
    todo = _assignable(frees, jobs, leg)
    heur, stuck = regret(frees, jobs, leg, todo)
    best = exact(frees, jobs, leg, todo)
    assert best is not None
    if not stuck:
        assert heur.value >= best.value or heur.value == pytest.approx(best.value)
        assert sorted(s.job for seq in heur.orders.values() for s in seq) == sorted(todo)
    for seq in heur.orders.values():  # priorities never rise along a robot's order
        prios = [jobs[s.job].priority for s in seq]
        assert prios == sorted(prios, reverse=True)
    moved = relocate(frees, jobs, leg, heur)  # the local search: never worse, never below the optimum
    assert moved.value <= heur.value and (moved.value >= best.value or moved.value == pytest.approx(best.value))
    assert sorted(s.job for seq in moved.orders.values() for s in seq) == sorted(
        s.job for seq in heur.orders.values() for s in seq)
    again = evaluate(frees, jobs, leg, {r: [s.job for s in seq] for r, seq in moved.orders.items()})
    assert again is not None and again.value == pytest.approx(moved.value)


def test_exact_respects_priorities_even_when_it_costs() -> None:
    # one robot, two tasks: the high-priority one is far, yet it goes first
    frees, jobs, _costs, leg = _setup(7, 2, 1, barred=False, deadlines=False)
    jobs = [Job(key="far", priority=5), Job(key="near", priority=0)]
    got = exact(frees, jobs, leg)
    assert got is not None
    assert [s.job for s in got.orders[frees[0].robot]] == [0, 1]


def test_costs_are_memoised_within_one_allocation() -> None:
    planner, tasks = instance(3, 6, 3)
    costs = Costs(planner, dict(enumerate(tasks)), places={}, homes={})
    frees = [(r, 0.0, p) for r, p in planner.robots.items()]
    reply = allocate_batch(costs, tasks, frees, now=0.0)
    assert reply.method is AllocationMethod.EXACT
    assert planner.calls == reply.plans == len(costs._memo)  # each (robot, start, task) asked once
    # the reply's numbers are those of its orders
    fins = [s.finish for o in reply.orders for s in o.slots]
    assert reply.makespan == pytest.approx(max(fins)) and reply.total == pytest.approx(sum(fins))
    placed = {s.task for o in reply.orders for s in o.slots} | {u.task for u in reply.unassignable}
    assert placed == {t.id for t in tasks}


def test_unassignable_tasks_name_each_robot() -> None:
    planner, tasks = instance(5, 3, 2, barred=False)
    planner.barred = {r: frozenset({tasks[0].goal or ""} | set(tasks[0].places)) for r in planner.robots}
    costs = Costs(planner, dict(enumerate(tasks)), places={p: ("Room",) for p in ("p0", "p1", "p2", "p3", "p4", "p5")},
                  homes={})
    reply = allocate_batch(costs, tasks, [(r, 0.0, p) for r, p in planner.robots.items()], now=0.0)
    assert tasks[0].id in {u.task for u in reply.unassignable}
    for u in reply.unassignable:  # each names every robot and its obstacle (the goal is barred to all)
        assert {c.robot for c in u.candidates} == set(planner.robots)
        assert all(c.obstacle is not None and c.obstacle.value == "area" and c.subject for c in u.candidates)
        assert all(f"{r}: area" in u.reason for r in planner.robots)


def test_regret_above_the_exact_limit() -> None:
    planner, tasks = instance(11, 14, 5)
    costs = Costs(planner, dict(enumerate(tasks)), places={}, homes={})
    reply = allocate_batch(costs, tasks, [(r, 0.0, p) for r, p in planner.robots.items()], now=0.0)
    assert reply.method is AllocationMethod.REGRET
    assert len([s for o in reply.orders for s in o.slots]) + len(reply.unassignable) == 14
