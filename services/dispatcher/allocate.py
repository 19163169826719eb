"""Share a batch of tasks out among robots: an order per robot.

Objective (lexicographic, smaller is better): the number of tasks finishing after their deadline,
then the makespan (the latest finish), then the total (the sum of the finish times). A robot runs
higher priorities first: on each robot the priorities never increase along its order.

The cost of a task depends on where the robot starts it, which is where its previous task ended,
so an assignment and an order are searched together:

- `exact`: branch and bound, building robot 0's whole order, then robot 1's, ...; every schedule
  is visited at most once. The bound gives each unassigned task the earliest finish any open robot
  could give it (its free time plus the task's shortest duration from any place the robot can be
  in, `lower_bounds`); it never over-estimates, so the answer is optimal. The regret answer is the
  first incumbent. Used up to `EXACT_TASKS` tasks and `EXACT_ROBOTS` robots.
- `regret`: regret-based insertion. Each round, every unassigned task's best insertion (robot
  and position) is compared with its best on another robot; the task that would lose most by
  waiting (largest regret; a task only one robot can do first) is inserted at its best place.
  Then `relocate` moves single tasks to their best place elsewhere while that improves the
  objective (a local search; still no optimality proof).

Both work on an abstract `LegFn(robot, start place, task) -> (duration, end place) | None`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

__all__ = ["Job", "Free", "Schedule", "LegFn", "Value", "evaluate", "exact", "regret", "relocate", "lower_bounds",
           "EXACT_TASKS", "EXACT_ROBOTS", "INF"]

LegFn = Callable[[str, str, int], tuple[float, str] | None]
Value = tuple[int, float, float]  # (missed deadlines, makespan, total)
INF: Value = (1 << 30, math.inf, math.inf)
EXACT_TASKS = 8
EXACT_ROBOTS = 4
_EPS = 1e-9


@dataclass(frozen=True)
class Job:
    key: str
    priority: int = 0
    deadline: float | None = None


@dataclass(frozen=True)
class Free:
    """A robot as the batch finds it: free from `available` on, at `place`."""

    robot: str
    available: float
    place: str
    priority_cap: float = math.inf  # the lowest priority already ahead in its queue


@dataclass(frozen=True)
class Timed:
    job: int
    start: float
    finish: float
    duration: float
    from_place: str
    to_place: str


@dataclass(frozen=True)
class Schedule:
    orders: dict[str, tuple[Timed, ...]]
    value: Value

    def robot_of(self, job: int) -> str | None:
        for r, slots in self.orders.items():
            if any(s.job == job for s in slots):
                return r
        return None


def _late(job: Job, finish: float) -> bool:
    return job.deadline is not None and finish > job.deadline + _EPS


def _run(free: Free, seq: Sequence[int], jobs: Sequence[Job], leg: LegFn) -> tuple[Timed, ...] | None:
    t, place, cap = free.available, free.place, free.priority_cap
    out = []
    for j in seq:
        if jobs[j].priority > cap:
            return None
        got = leg(free.robot, place, j)
        if got is None:
            return None
        d, end = got
        out.append(Timed(job=j, start=t, finish=t + d, duration=d, from_place=place, to_place=end))
        t, place, cap = t + d, end, jobs[j].priority
    return tuple(out)


def evaluate(robots: Sequence[Free], jobs: Sequence[Job], leg: LegFn,
             orders: Mapping[str, Sequence[int]]) -> Schedule | None:
    """The schedule of given orders (None: a robot cannot do its order, or the priorities rise)."""
    out: dict[str, tuple[Timed, ...]] = {}
    for f in robots:
        timed = _run(f, orders.get(f.robot, ()), jobs, leg)
        if timed is None:
            return None
        out[f.robot] = timed
    return Schedule(orders=out, value=_value(out, jobs))


def _value(orders: Mapping[str, Sequence[Timed]], jobs: Sequence[Job]) -> Value:
    slots = [s for seq in orders.values() for s in seq]
    return (sum(_late(jobs[s.job], s.finish) for s in slots), max((s.finish for s in slots), default=0.0),
            sum(s.finish for s in slots))


def lower_bounds(robots: Sequence[Free], n: int, leg: LegFn) -> list[list[float]]:
    """lb[r][j]: the shortest duration of task j on robot r from any place r can start it in.

    The places a robot can be in are its own place and every place one of its tasks can end at,
    from any of those places (a fixpoint: patrol ends depend on where they start)."""
    out = []
    for f in robots:
        starts, frontier = {f.place}, [f.place]
        best = [math.inf] * n
        while frontier:
            s = frontier.pop()
            for j in range(n):
                got = leg(f.robot, s, j)
                if got is None:
                    continue
                best[j] = min(best[j], got[0])
                if got[1] not in starts:
                    starts.add(got[1])
                    frontier.append(got[1])
        out.append(best)
    return out


def regret(robots: Sequence[Free], jobs: Sequence[Job], leg: LegFn,
           todo: Sequence[int] | None = None) -> tuple[Schedule, list[int]]:
    """Regret-based insertion. Returns the schedule and the tasks no robot could take."""
    orders: dict[str, list[int]] = {f.robot: [] for f in robots}
    runs: dict[str, tuple[Timed, ...]] = {f.robot: () for f in robots}
    left = list(range(len(jobs)) if todo is None else todo)
    stuck: list[int] = []
    while left:
        pick: tuple[tuple[float, ...], int, str, list[int], tuple[Timed, ...]] | None = None
        for j in left:
            per_robot: list[tuple[Value, str, list[int], tuple[Timed, ...]]] = []
            for f in robots:
                seq = orders[f.robot]
                best_here: tuple[Value, str, list[int], tuple[Timed, ...]] | None = None
                for pos in range(len(seq) + 1):
                    cand = seq[:pos] + [j] + seq[pos:]
                    timed = _run(f, cand, jobs, leg)
                    if timed is None:
                        continue
                    val = _value({**runs, f.robot: timed}, jobs)
                    if best_here is None or val < best_here[0]:
                        best_here = (val, f.robot, cand, timed)
                if best_here is not None:
                    per_robot.append(best_here)
            if not per_robot:
                continue
            per_robot.sort(key=lambda x: x[0])
            b = per_robot[0][0]
            if len(per_robot) == 1:
                gap: tuple[float, ...] = (math.inf,)
            else:
                s = per_robot[1][0]
                gap = (s[0] - b[0], s[1] - b[1], s[2] - b[2])
            key = (*gap, jobs[j].priority, -j)
            if pick is None or key > pick[0]:
                pick = (key, j, per_robot[0][1], per_robot[0][2], per_robot[0][3])
        if pick is None:
            stuck.extend(left)
            break
        _key, j, robot, seq, timed = pick
        orders[robot], runs[robot] = seq, timed
        left.remove(j)
    return Schedule(orders=dict(runs), value=_value(runs, jobs)), sorted(stuck)


def relocate(robots: Sequence[Free], jobs: Sequence[Job], leg: LegFn, sched: Schedule, rounds: int = 4) -> Schedule:
    """Move one task at a time to the best place on any robot while the objective improves."""
    by_robot = {f.robot: f for f in robots}
    orders = {r: [s.job for s in seq] for r, seq in sched.orders.items()}
    runs = dict(sched.orders)
    value = sched.value
    for _ in range(rounds):
        better = False
        for j in sorted(x for seq in orders.values() for x in seq):
            home = next(r for r, seq in orders.items() if j in seq)
            base = {**orders, home: [x for x in orders[home] if x != j]}
            base_run = _run(by_robot[home], base[home], jobs, leg)
            if base_run is None:
                continue
            for r in orders:
                for pos in range(len(base[r]) + 1):
                    cand = base[r][:pos] + [j] + base[r][pos:]
                    timed = _run(by_robot[r], cand, jobs, leg)
                    if timed is None:
                        continue
                    trial = {**runs, home: base_run, r: timed}
                    val = _value(trial, jobs)
                    if val < value and not all(math.isclose(a, b) for a, b in zip(val, value, strict=True)):
                        orders, runs, value, better = {**base, r: cand}, trial, val, True
                        break
                else:
                    continue
                break
        if not better:
            break
    return Schedule(orders=runs, value=value)


def exact(robots: Sequence[Free], jobs: Sequence[Job], leg: LegFn, todo: Sequence[int] | None = None,
          incumbent: Schedule | None = None) -> Schedule | None:
    """The optimal schedule of the tasks `todo` (default: all), or None when some task fits no robot."""
    n, m = len(jobs), len(robots)
    todo = list(range(n)) if todo is None else list(todo)
    lb = lower_bounds(robots, n, leg)
    if any(all(lb[r][j] == math.inf for r in range(m)) for j in todo):
        return None
    best_val: list[Value] = [incumbent.value if incumbent is not None else INF]
    best_orders: list[dict[str, tuple[Timed, ...]] | None] = [dict(incumbent.orders) if incumbent else None]
    orders: dict[str, list[Timed]] = {f.robot: [] for f in robots}

    def bound(k: int, t: float, left: list[int], misses: int, mk: float, total: float) -> Value:
        for j in left:
            ef = t + lb[k][j]
            for r in range(k + 1, m):
                ef = min(ef, robots[r].available + lb[r][j])
            if ef == math.inf:
                return INF
            mk = max(mk, ef)
            total += ef
            misses += _late(jobs[j], ef)
        return (misses, mk, total)

    def rec(k: int, t: float, place: str, cap: float, left: list[int], misses: int, mk: float, total: float) -> None:
        if not left:
            if (misses, mk, total) < best_val[0]:
                best_val[0] = (misses, mk, total)
                best_orders[0] = {r: tuple(s) for r, s in orders.items()}
            return
        if bound(k, t, left, misses, mk, total) >= best_val[0]:
            return
        f = robots[k]
        kids = []
        for j in left:
            if jobs[j].priority > cap:
                continue
            got = leg(f.robot, place, j)
            if got is not None:
                kids.append((got[0], j, got[1]))
        kids.sort()
        for d, j, end in kids:
            fin = t + d
            orders[f.robot].append(Timed(job=j, start=t, finish=fin, duration=d, from_place=place, to_place=end))
            rec(k, fin, end, jobs[j].priority, [x for x in left if x != j], misses + _late(jobs[j], fin),
                max(mk, fin), total + fin)
            orders[f.robot].pop()
        if k + 1 < m:
            nxt = robots[k + 1]
            rec(k + 1, nxt.available, nxt.place, nxt.priority_cap, left, misses, mk, total)

    if m:
        rec(0, robots[0].available, robots[0].place, robots[0].priority_cap, todo, 0, 0.0, 0.0)
    if best_orders[0] is None:
        return None
    full = {f.robot: best_orders[0].get(f.robot, ()) for f in robots}
    return Schedule(orders=full, value=best_val[0])
