"""Zenoh adapter of the planner service.

Declares `<ns>/planner/plan` and `<ns>/info/planner/<instance>` (queryables), puts
`<ns>/planner/intent/<robot>` (each robot's current behavior sequence, a new revision per plan),
subscribes `<ns>/knowledge/events` (to know when cached on-demand databases are stale), and gets
`<ns>/knowledge/ondemand/<robot>` from the knowledge service.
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
        events = session.declare_subscriber(keys.events, source.on_event)

        def on_intent(key: str, msg: BehaviorSequence) -> None:
            if key:
                pub.put(key, msg)

        handlers = PlannerHandlers(PlannerCore(ondemand=source), keys, on_intent=on_intent)
        out: list[Any] = [events]
        out += [serve(session, keys, key, fn, service=service, instance=instance)
                for key, fn in handlers.routes().items()]
        out.append(serve_info(session, keys, service, instance))
        return out

    return setup
