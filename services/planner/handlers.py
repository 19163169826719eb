"""Request -> Reply functions of the planner (bus-free; the adapter and replay call them).

With replicas, `plan` (the key every client uses) first offers the request to `forward`, which
hands it to the robot's owning replica and returns its reply, or None when this replica should
serve it (it owns the robot, or the owner is gone mid-change); `plan_owned` (the owner's
`plan/<robot>`) always serves, so a request makes at most one hop and is answered once.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from schemas import BehaviorSequence, Keys, PlanReply, PlanRequest, decode, encode
from services.common.bus import Reply, Request, msgpack_encoding

from .core import PlannerCore

__all__ = ["PlannerHandlers", "Forward"]

# (robot, the request as received) -> the owner's reply, or None: serve it here
Forward = Callable[[str, Request], "Reply | None"]


class PlannerHandlers:
    def __init__(self, core: PlannerCore, keys: Keys,
                 on_intent: Callable[[str, BehaviorSequence], None] = lambda _k, _m: None,
                 forward: Forward | None = None) -> None:
        self.core = core
        self.keys = keys
        self.on_intent = on_intent
        self.forward = forward
        self._revisions: dict[str, int] = {}
        self._lock = threading.Lock()

    @classmethod
    def local(cls, knowledge: Any, keys: Keys) -> PlannerHandlers:
        """Handlers over an in-process knowledge core (replay checks, the CLI, tests)."""
        return cls(PlannerCore(ondemand=knowledge.ondemand, lookup=knowledge.describe), keys)

    def routes(self) -> dict[str, Callable[[Request], Reply]]:
        return {self.keys.plan: self.plan, self.keys.plan_robot("*"): self.plan_owned}

    def plan(self, req: Request) -> Reply:
        """The shared key: the owner's reply when another replica owns the robot, else served here."""
        request = decode(req.payload, PlanRequest)
        if self.forward is not None:
            owned = self.forward(request.robot, req)
            if owned is not None:
                return owned
        return self._serve(request)

    def plan_owned(self, req: Request) -> Reply:
        """`plan/<robot>` of an owned robot: always served here (never forwarded again)."""
        return self._serve(decode(req.payload, PlanRequest))

    def _serve(self, request: PlanRequest) -> Reply:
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
