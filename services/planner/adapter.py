"""Zenoh adapter of the planner service.

Declares `<ns>/planner/plan` and `<ns>/info/planner/<instance>` (queryables), puts
`<ns>/planner/intent/<robot>` (each robot's current behavior sequence, a new revision per plan),
and gets `<ns>/knowledge/ondemand/<robot>` from the knowledge service on every request (the change
since the revision it holds: read-your-writes, see services/common/client.KnowledgeClient).

Replicas share the load by robot (services/planner/replicas.py): each declares
`<ns>/planner/replica/<instance>` (liveliness) and `<ns>/planner/plan/<robot>` for the robots it
owns; `plan` forwards a request for a robot owned elsewhere to its owner, once.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

from schemas import BehaviorSequence, Keys
from services.common.bus import Publisher, serve, serve_info
from services.common.client import KnowledgeClient

from .core import PlannerCore
from .handlers import PlannerHandlers
from .replicas import FORWARD_TIMEOUT, PlannerReplica

__all__ = ["planner_setup"]


class _Pool:
    """A thread pool as a handle the lifecycle undeclares (after the queryable that feeds it)."""

    def __init__(self, name: str, workers: int) -> None:
        self.executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix=name)

    def undeclare(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)


def planner_setup(keys: Keys, service: str = "planner", *, forward_timeout: float = FORWARD_TIMEOUT) -> Any:
    def setup(session: Any, instance: str) -> list[Any]:
        pub = Publisher(session)
        source = KnowledgeClient(session, keys)

        def on_intent(key: str, msg: BehaviorSequence) -> None:
            if key:
                pub.put(key, msg)

        core = PlannerCore(ondemand=source, lookup=source.describe)
        handlers = PlannerHandlers(core, keys, on_intent=on_intent)
        replica = PlannerReplica(session, keys, instance, handlers.plan_owned, robots=source.robots,
                                 service=service, forward_timeout=forward_timeout)
        handlers.forward = replica.forward
        # forwarding waits on another replica: off zenoh's callback threads, apart from owned work
        pool = _Pool("plan-shared", 8)
        out: list[Any] = [pool, serve(session, keys, keys.plan, handlers.plan, service=service, instance=instance,
                                      executor=pool.executor)]
        out.append(serve_info(session, keys, service, instance))
        out.append(replica.start())
        return out

    return setup
