"""A batch allocation as a reply: the exact method when the batch is small, regret insertion above.

Tasks no robot can do from any place it can be in are taken out first and listed with each
robot's obstacle; the rest are allocated (`allocate.py` documents the objective).
"""

from __future__ import annotations

from collections.abc import Sequence

from schemas.fleet import (
    AllocateReply,
    AllocationMethod,
    Candidate,
    RobotOrder,
    Slot,
    SubmitRequest,
    Unassignable,
)

from .allocate import EXACT_ROBOTS, EXACT_TASKS, Free, Job, Schedule, exact, lower_bounds, regret, relocate
from .costs import Costs, NoLeg

__all__ = ["allocate_batch", "solve"]


def _name(task: SubmitRequest, j: int) -> str:
    return task.id or f"#{j}"


def solve(frees: Sequence[Free], jobs: Sequence[Job], costs: Costs, todo: list[int],
          force: AllocationMethod | None = None) -> tuple[Schedule, AllocationMethod, list[int]]:
    """The schedule of `todo`, the method used, and the tasks left out (regret found no place)."""
    small = len(todo) <= EXACT_TASKS and len(frees) <= EXACT_ROBOTS
    method = force or (AllocationMethod.EXACT if small else AllocationMethod.REGRET)
    first, stuck = regret(frees, jobs, costs.duration, todo)
    first = relocate(frees, jobs, costs.duration, first)
    if method is AllocationMethod.REGRET:
        return first, method, stuck
    best = exact(frees, jobs, costs.duration, todo, incumbent=None if stuck else first)
    if best is None:
        return first, AllocationMethod.REGRET, stuck
    return best, method, []


def allocate_batch(costs: Costs, tasks: Sequence[SubmitRequest], frees: Sequence[tuple[str, float, str]], *,
                   now: float, force: AllocationMethod | None = None) -> AllocateReply:
    robots = [Free(robot=r, available=t, place=p) for r, t, p in frees]
    jobs = [Job(key=_name(t, j), priority=t.priority, deadline=t.deadline) for j, t in enumerate(tasks)]
    lb = lower_bounds(robots, len(jobs), costs.duration) if robots else []
    todo, out = [], []
    for j, task in enumerate(tasks):
        if robots and any(lb[r][j] != float("inf") for r in range(len(robots))):
            todo.append(j)
            continue
        cands = []
        for f in robots:
            leg = costs.leg(f.robot, f.place, j)
            cands.append(leg.candidate(f.robot, f.place) if isinstance(leg, NoLeg)
                         else Candidate(robot=f.robot, feasible=False, from_place=f.place, reason="no place to start"))
        why = "no robot can do it: " + "; ".join(
            f"{c.robot}: {c.obstacle.value if c.obstacle else 'other'}"
            f"{' ' + c.subject if c.subject else ''} ({c.reason})" for c in cands) if cands else "no live robots"
        out.append(Unassignable(task=_name(task, j), reason=why, candidates=tuple(cands)))
    sched, method, stuck = solve(robots, jobs, costs, todo, force)
    for j in stuck:
        out.append(Unassignable(task=jobs[j].key, reason="no robot could take it after the tasks placed before it"))
    orders = []
    def late(j: int, finish: float) -> float:
        dl = jobs[j].deadline
        return max(0.0, finish - dl) if dl is not None else 0.0

    for f in robots:
        slots = tuple(Slot(task=jobs[s.job].key, start=s.start, finish=s.finish, duration=s.duration,
                           from_place=s.from_place, to_place=s.to_place, late=late(s.job, s.finish))
                      for s in sched.orders.get(f.robot, ()))
        orders.append(RobotOrder(robot=f.robot, slots=slots, available=f.available))
    misses, makespan, total = sched.value
    return AllocateReply(orders=tuple(orders), makespan=makespan, total=total, method=method, missed_deadlines=misses,
                         unassignable=tuple(out), now=now, plans=costs.plans)
