"""Request -> Reply functions of the dispatcher (bus-free; the adapter calls them).

Every call into the core holds one lock (the queryables and the robot event callbacks run on
different threads), and the effects it returns are handed to `run` while still holding it, so
that the events of one task are put in the order the core made them.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from schemas import Keys, Message, decode, encode
from schemas.fleet import (
    AllocateRequest,
    FleetCancelRequest,
    SubmitRequest,
    TasksRequest,
    fleet_key,
)
from services.common.bus import Reply, Request, msgpack_encoding

from .core import DispatcherCore
from .table import Effects

__all__ = ["DispatcherHandlers"]


def _reply(msg: Message) -> Reply:
    return Reply(ok=True, payload=encode(msg), encoding=msgpack_encoding(msg.TYPE))


class DispatcherHandlers:
    def __init__(self, core: DispatcherCore, keys: Keys, run: Callable[[Effects], None] = lambda _e: None,
                 before: Callable[[], None] = lambda: None) -> None:
        self.core = core
        self.keys = keys
        self.run = run
        self.before = before  # refreshes what the core knows of the site (outside the lock)
        self.lock = threading.RLock()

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
        with self.lock:
            reply, eff = self.core.submit(msg)
            self.run(eff)
        return _reply(reply)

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
