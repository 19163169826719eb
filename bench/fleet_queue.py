"""Robots queueing for one elevator, on the dispatcher's reservation table itself (no processes):
what keeping a timed-out robot's place in the queue (reservations.py, rule 3) changes.

Each of `robots` robots asks for the elevator (with a doorway of its own) at random times, a trip
every `every` simulated seconds on average, and holds it for `ride` s. A request that waits past
`timeout` is withdrawn; the robot re-plans and asks again `replan` s later for the same elevator
(the only one it can use). With `grace` < 0 the new request queues anew, behind every robot that
came after it (the table before rule 3); with the table's default it keeps its place. Each trip's
wait is from its first ask to its grant. The same seeded arrivals on both sides.
"""

from __future__ import annotations

import heapq
import random
from typing import Any

from services.dispatcher.reservations import ReservationTable

__all__ = ["elevator_queue", "spread"]


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def elevator_queue(robots: int, *, seed: int = 1, grace: float | None = None, ride: float = 100.0,
                   every: float = 300.0, timeout: float = 600.0, replan: float = 5.0,
                   horizon: float = 3600.0) -> dict[str, Any]:
    """Trips, timeouts and each trip's wait (s) of one simulated hour of asks (then the queue drains)."""
    rng, clock = random.Random(seed), _Clock()
    tab = ReservationTable(clock=clock) if grace is None else ReservationTable(clock=clock, reask_grace=grace)
    events: list[tuple[float, int, str, str]] = []
    n = 0
    first: dict[str, float] = {}
    waits: list[float] = []
    timeouts = trips = 0

    def push(at: float, kind: str, robot: str) -> None:
        nonlocal n
        n += 1
        heapq.heappush(events, (at, n, kind, robot))

    def granted(robot: str) -> None:
        waits.append(clock.t - first.pop(robot))
        push(clock.t + ride, "leave", robot)

    for i in range(robots):
        push(rng.expovariate(1 / every), "ask", f"r{i}")
    while events:
        clock.t, _, kind, robot = heapq.heappop(events)
        before = list(tab.waiting)
        for t in tab.expire():
            timeouts += 1
            push(clock.t + replan, "again", t.robot)
        for t in before:
            if t.granted_at is not None:
                granted(t.robot)
        if kind in ("ask", "again"):
            if kind == "ask":
                if clock.t > horizon:
                    continue
                first[robot] = clock.t
            t = tab.request(robot, {"elevator", f"doorway_{robot}"}, expected=ride, timeout=timeout)
            if t.granted_at is not None:
                granted(robot)
        elif kind == "leave":
            for t in tab.release(robot):
                granted(t.robot)
            trips += 1
            push(clock.t + rng.expovariate(1 / every), "ask", robot)
        if not events and tab.waiting:  # nothing else happens: the next deadline
            push(min(t.deadline for t in tab.waiting), "tick", "")
    return {"trips": trips, "timeouts": timeouts, "waits": waits}


def spread(waits: list[float]) -> dict[str, int]:
    """p50, p90 and max of waits (s)."""
    w = sorted(waits)
    if not w:
        return {"wait_p50_s": 0, "wait_p90_s": 0, "wait_max_s": 0}
    return {"wait_p50_s": round(w[len(w) // 2]), "wait_p90_s": round(w[int(0.9 * (len(w) - 1))]),
            "wait_max_s": round(w[-1])}
