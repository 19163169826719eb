"""Request -> Reply functions of the planner (bus-free; the adapter and replay call them)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from schemas import BehaviorSequence, Keys, PlanReply, PlanRequest, decode, encode
from services.common.bus import Reply, Request, msgpack_encoding

from .core import PlannerCore

__all__ = ["PlannerHandlers"]




class PlannerHandlers:
    def __init__(self, core: PlannerCore, keys: Keys,
                 on_intent: Callable[[str, BehaviorSequence], None] = lambda _k, _m: None) -> None:
        self.core = core
        self.keys = keys
        self.on_intent = on_intent
        self._revisions: dict[str, int] = {}
        self._lock = threading.Lock()

    @classmethod
    def local(cls, knowledge: Any, keys: Keys) -> PlannerHandlers:
        """Handlers over an in-process knowledge core (replay checks, the CLI, tests)."""
        return cls(PlannerCore(ondemand=knowledge.ondemand, lookup=knowledge.describe), keys)

    def routes(self) -> dict[str, Callable[[Request], Reply]]:
        return {self.keys.plan: self.plan}

    def plan(self, req: Request) -> Reply:
        request = decode(req.payload, PlanRequest)
        reply: PlanReply = self.core.plan(request)
        with self._lock:
            rev = self._revisions.get(request.robot, 0) + 1
            self._revisions[request.robot] = rev
        self.on_intent(self.keys.intent(request.robot) if _chunk(request.robot) else "",
                       BehaviorSequence(robot=request.robot, revision=rev, status=reply.status,
                                        behaviors=reply.behaviors, duration=reply.duration, reason=reply.reason,
                                        task=request.task))
        return Reply(ok=True, payload=encode(reply), encoding=msgpack_encoding(reply.TYPE))


def _chunk(name: str) -> bool:
    from schemas.keys import valid_chunk

    return valid_chunk(name)
