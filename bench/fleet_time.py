"""Where a fleet run's robot time went, and a bound on its makespan that knows who can do what.

`breakdown`: from the events a run heard (stamped on the dispatcher's clock), each robot's time
between the first submit and the last finish, split into executing (moving and acting), waiting
for a reservation, idle with work queued for it (a task assigned, not yet started: the time from
one task's end to the next one's start), and idle with an empty queue.

`capable_bound`: the bound "plans run, summed over the robots, divided by their number" assumes
any robot can take any task. Robots differ (areas, stairs, widths, elevators): the tasks only
some robots can do must be done by those. For every set S of robots, the tasks whose capable
robots all lie in S take at least their plans' sum divided by |S|; the bound is the largest of
these and of the longest plan. It is the makespan if no robot ever waited or stood idle *and*
the work could be balanced within each group of capable robots; like the plain bound it takes
each task's plan as run (from where its robot was), so it is a yardstick, not a proof.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

__all__ = ["Mark", "breakdown", "capable_bound", "STATES"]

STATES = ("executing", "waiting", "idle_queued", "idle_empty")


@dataclass(frozen=True)
class Mark:
    """At `at` (dispatcher seconds) `robot` changed what it does: `what` is one of
    `start` (a task begins executing), `end` (it ended), `wait` (it waits for a reservation),
    `go` (the wait is over), `queued` / `dequeued` (a task joined or left its queue)."""

    at: float
    robot: str
    what: str
    task: str = ""


def breakdown(marks: Iterable[Mark], t0: float, t1: float, robots: Iterable[str] = ()) -> dict[str, dict[str, float]]:
    """robot -> state -> seconds within [t0, t1] (the states of `STATES`); `robots` that never
    appear in `marks` (no task came their way) stood idle with an empty queue throughout."""
    out: dict[str, dict[str, float]] = {}
    state: dict[str, tuple[str, float]] = {r: ("idle_empty", t0) for r in robots}
    queue: dict[str, set[str]] = {}

    def switch(robot: str, new: str, at: float) -> None:
        old, since = state.get(robot, ("idle_empty", t0))
        spent = out.setdefault(robot, dict.fromkeys(STATES, 0.0))
        spent[old] += max(0.0, min(at, t1) - max(since, t0))
        state[robot] = (new, at)

    for m in sorted(marks, key=lambda m: m.at):
        q = queue.setdefault(m.robot, set())
        cur = state.get(m.robot, ("idle_empty", t0))[0]
        if m.what == "queued":
            q.add(m.task)
            if cur == "idle_empty":
                switch(m.robot, "idle_queued", m.at)
        elif m.what == "dequeued":
            q.discard(m.task)
            if cur == "idle_queued" and not q:
                switch(m.robot, "idle_empty", m.at)
        elif m.what == "start":
            q.discard(m.task)
            switch(m.robot, "executing", m.at)
        elif m.what == "wait" and cur == "executing":
            switch(m.robot, "waiting", m.at)
        elif m.what == "go" and cur == "waiting":
            switch(m.robot, "executing", m.at)
        elif m.what == "end":
            switch(m.robot, "idle_queued" if q else "idle_empty", m.at)
    for r in list(state):
        switch(r, state[r][0], t1)
    return out


def capable_bound(plans: Mapping[str, float], capable: Mapping[str, frozenset[str]], robots: int,
                  max_groups: int = 14) -> float:
    """The makespan bound over groups of capable robots (see the module docstring). `plans`: task ->
    its plan's duration; `capable`: task -> the robots that can do it (a task without an entry,
    or with none, may go to any of the `robots`)."""
    if not plans:
        return 0.0
    groups = sorted({capable[t] for t in plans if capable.get(t)}, key=sorted)
    best = max(max(plans.values()), sum(plans.values()) / max(1, robots))
    sets: Iterable[tuple[frozenset[str], ...]]
    if len(groups) <= max_groups:
        sets = itertools.chain.from_iterable(itertools.combinations(groups, k) for k in range(1, len(groups) + 1))
    else:  # too many groups to try every union: each group alone
        sets = ((g,) for g in groups)
    for combo in sets:
        union = frozenset().union(*combo)
        work = sum(d for t, d in plans.items() if capable.get(t) and capable[t] <= union)
        best = max(best, work / len(union))
    return best
