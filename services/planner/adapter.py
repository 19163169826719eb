"""Zenoh adapter of the planner service.

Declares `<ns>/planner/plan` and `<ns>/info/planner/<instance>` (queryables), puts
`<ns>/planner/intent/<robot>` (each robot's current behavior sequence, a new revision per plan),
and gets `<ns>/knowledge/ondemand/<robot>` from the knowledge service on every request (the change
since the revision it holds: read-your-writes, see services/common/client.KnowledgeClient).
"""

from __future__ import annotations

from typing import Any

from schemas import BehaviorSequence, Keys
from services.common.bus import Publisher, serve, serve_info
from services.common.client import KnowledgeClient

from .core import PlannerCore
from .handlers import PlannerHandlers

__all__ = ["planner_setup"]


def planner_setup(keys: Keys, service: str = "planner") -> Any:
    def setup(session: Any, instance: str) -> list[Any]:
        pub = Publisher(session)
        source = KnowledgeClient(session, keys)

        def on_intent(key: str, msg: BehaviorSequence) -> None:
            if key:
                pub.put(key, msg)

        handlers = PlannerHandlers(PlannerCore(ondemand=source, lookup=source.describe), keys, on_intent=on_intent)
        out: list[Any] = [serve(session, keys, key, fn, service=service, instance=instance)
                for key, fn in handlers.routes().items()]
        out.append(serve_info(session, keys, service, instance))
        return out

    return setup
