"""Request -> Reply functions of the dispatcher (bus-free; the adapter calls them).

Every call into the core holds one lock (the queryables and the robot event callbacks run on
different threads), and the effects it returns are handed to `run` while still holding it, so
that the events of one task are put in the order the core made them.

A submission is placed in rounds (`DispatcherCore.try_submit`): under the lock, a round places
the task with the plans made so far, or lists the ones it lacks; those are made outside the lock,
`width` at a time through `map` (a thread pool's, in the service: the plans go over the bus to the
planner replicas), and the next round checks that they still hold on the state of its moment.
After `rounds` rounds more than a fleet of its size needs (4 plans a robot), the last one makes
what it still lacks under the lock (a fleet whose state changes faster than it can be planned
still gets its tasks placed).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable

from schemas import Keys, Message, decode, encode
from schemas.fleet import (
    AllocateRequest,
    FleetCancelRequest,
    SubmitRequest,
    TasksRequest,
    fleet_key,
)
from schemas.messages import PlanRequest
from services.common.bus import Reply, Request, msgpack_encoding

from .core import DispatcherCore
from .costs import Planned, Prefetch
from .table import Effects

__all__ = ["DispatcherHandlers", "PlanMap"]

#: how a round's lacking plans are made: `map(plan, requests)` (a thread pool's, or the built-in)
PlanMap = Callable[[Callable[[PlanRequest], Planned], list[PlanRequest]], Iterable[Planned]]


def _reply(msg: Message) -> Reply:
    return Reply(ok=True, payload=encode(msg), encoding=msgpack_encoding(msg.TYPE))


class DispatcherHandlers:
    def __init__(self, core: DispatcherCore, keys: Keys, run: Callable[[Effects], None] = lambda _e: None,
                 before: Callable[[], None] = lambda: None, plans: PlanMap = map, width: int = 8,
                 rounds: int = 64) -> None:
        self.core = core
        self.keys = keys
        self.run = run
        self.before = before  # refreshes what the core knows of the site (outside the lock)
        self.lock = threading.RLock()
        self.plans, self.width, self.rounds = plans, width, rounds
        self.last: Prefetch | None = None  # the last submission's rounds (what they planned, what went stale)
        # over every submission: rounds, plans made between them, plans found stale, last rounds that planned
        self.totals = dict.fromkeys(("submits", "rounds", "round_plans", "stale_plans", "planned_under_lock"), 0)

    def routes(self) -> dict[str, Callable[[Request], Reply]]:
        ns = self.keys.namespace
        return {fleet_key(ns, "submit"): self.submit, fleet_key(ns, "allocate"): self.allocate,
                fleet_key(ns, "tasks"): self.tasks, fleet_key(ns, "cancel"): self.cancel}

    def apply(self, fn: Callable[[], Effects]) -> None:
        """Run a core call that only has effects (robot events, liveliness) under the lock."""
        with self.lock:
            self.run(fn())

    def submit(self, req: Request) -> Reply:
        msg = decode(req.payload, SubmitRequest)
        self.before()
        pre = Prefetch(width=self.width)
        for _ in range(self.rounds + 4 * len(self.core.robots) // self.width):  # a bound, not the usual count
            with self.lock:
                got = self.core.try_submit(msg, pre)
                if got is not None:
                    self.run(got[1])
                    self._count(pre, False)
                    break
                wanted = pre.wanted
            pre.add(wanted, list(self.plans(self.core.checked, wanted)))  # outside the lock
        else:
            with self.lock:
                got = self.core.submit(msg, pre)
                self.run(got[1])
                self._count(pre, True)
        return _reply(got[0])

    def _count(self, pre: Prefetch, under_lock: bool) -> None:
        self.last = pre
        t = self.totals
        t["submits"] += 1
        t["rounds"] += pre.rounds
        t["round_plans"] += pre.planned
        t["stale_plans"] += pre.stale
        t["planned_under_lock"] += under_lock

    def allocate(self, req: Request) -> Reply:
        msg = decode(req.payload, AllocateRequest)
        self.before()
        with self.lock:
            return _reply(self.core.allocate(msg))

    def tasks(self, req: Request) -> Reply:
        msg = decode(req.payload, TasksRequest) if req.payload else TasksRequest()
        with self.lock:
            return _reply(self.core.tasks(msg))

    def cancel(self, req: Request) -> Reply:
        msg = decode(req.payload, FleetCancelRequest)
        with self.lock:
            reply, eff = self.core.cancel(msg)
            self.run(eff)
        return _reply(reply)
