"""Which knowledge read replica a client reads from: the live replicas are followed through their
liveliness tokens (`<ns>/alive/knowledge-replica/<instance>`, with history), and each robot's
reads go to the replica that rendezvous hashing gives it, so reads spread over the replicas
while each robot's database stays warm on one. A replica killed with -9 drops out when its
token goes (the liveliness lease); one that starts is used once its token appears, which it
declares only after its snapshot is loaded. A replica that let a read time out (killed, its
token not gone yet) is passed over for `suspect_s` seconds, so no second read waits on a dead
one. With no replica live, reads go to the primary.

Freshness is the caller's (`KnowledgeClient`): every replica read carries a `min_revision`, so
a replica never answers from before what the client already saw or wrote.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from schemas import Keys
from schemas.replica import REPLICA_SERVICE, replica_key
from services.domain.rendezvous import owner

__all__ = ["ReplicaReads"]


class ReplicaReads:
    """The live read replicas of a namespace; `undeclare()` stops following them."""

    def __init__(self, session: Any, keys: Keys, *, suspect_s: float = 10.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        import zenoh

        self.keys = keys
        self.suspect_s = suspect_s
        self._clock = clock
        self._live: set[str] = set()
        self._suspect: dict[str, float] = {}  # instance -> until when it is passed over
        self._cond = threading.Condition()
        put = zenoh.SampleKind.PUT

        def on_token(sample: Any) -> None:
            instance = str(sample.key_expr).rsplit("/", 1)[-1]
            with self._cond:
                (self._live.add if sample.kind == put else self._live.discard)(instance)
                self._cond.notify_all()

        self._sub = session.liveliness().declare_subscriber(keys.alive(REPLICA_SERVICE, "*"), on_token,
                                                            history=True)

    def live(self) -> tuple[str, ...]:
        with self._cond:
            return tuple(sorted(self._live))

    def timed_out(self, instance: str) -> None:
        """`instance` let a read time out: pass it over for a while (dead, or too slow to ask)."""
        with self._cond:
            self._suspect[instance] = self._clock() + self.suspect_s

    def usable(self) -> tuple[str, ...]:
        """The live replicas not passed over."""
        now = self._clock()
        with self._cond:
            self._suspect = {i: t for i, t in self._suspect.items() if t > now and i in self._live}
            return tuple(sorted(self._live - set(self._suspect)))

    def wait(self, count: int, timeout: float) -> bool:
        """True once at least `count` replicas are live (tools and tests)."""
        with self._cond:
            return self._cond.wait_for(lambda: len(self._live) >= count, timeout)

    def choose(self, robot: str) -> str | None:
        """The replica that serves `robot`'s reads now, or None (no replica: ask the primary)."""
        return owner(robot, self.usable())

    def ondemand_key(self, instance: str, robot: str) -> str:
        return replica_key(self.keys.namespace, instance, f"ondemand/{robot}")

    def sparql_key(self, instance: str) -> str:
        return replica_key(self.keys.namespace, instance, "sparql")

    def undeclare(self) -> None:
        self._sub.undeclare()
