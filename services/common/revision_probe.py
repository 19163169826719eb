"""One revision check in flight for all of a client's callers (`<ns>/knowledge/revision`).

A planner must plan on a database that holds every update acknowledged before the request came
(read-your-writes for everyone). Asking each robot's `ondemand/<robot>` for the change since the
revision held does that, at one round trip to the knowledge service per plan. Under load, many
plans arrive while a check is on its way: a check that started after a caller came answers for it
as well, so callers join the next check rather than each sending their own. A caller never uses a
check that started before it came (it could predate an ack the caller's client already had).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable

__all__ = ["Revision", "RevisionProbe"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Revision:
    revision: int
    epoch: str


class RevisionProbe:
    """`current()` gives the knowledge service's revision as of a moment after the call began, or
    None when it cannot tell (the caller then asks the robot's database as it would without this).

    `ask` performs one check and may raise; `clock` is monotonic seconds. When the service has no
    revision key (`unsupported` says which errors mean that) checks stop for `backoff` seconds."""

    def __init__(self, ask: Callable[[], Revision], *, unsupported: Callable[[Exception], bool] = lambda _e: False,
                 backoff: float = 30.0, clock: Callable[[], float] = time.monotonic) -> None:
        self._ask, self._unsupported, self._backoff, self._clock = ask, unsupported, backoff, clock
        self._cond = threading.Condition()
        self._started = 0  # checks started so far; the one running, if any, is number `_started`
        self._done = 0  # the number of the last check that finished
        self._running = False
        self._last: Revision | None = None  # the last finished check's answer (None: it failed)
        self._off_until = float("-inf")
        self.sent = 0  # checks sent (a reader of the bench sees the coalescing)

    def last_epoch(self) -> str | None:
        """The epoch the last finished check saw (what a database fetched after it is tagged with)."""
        with self._cond:
            return self._last.epoch if self._last is not None else None

    def current(self) -> Revision | None:
        with self._cond:
            if self._clock() < self._off_until:
                return None
            need = self._started + 1  # the next check to start: it starts after we came
            while self._done < need:
                if not self._running:
                    self._running = True
                    self._started += 1
                    got: Revision | None = None
                    self._cond.release()
                    try:
                        got = self._run()
                    finally:  # even when interrupted: the waiters must not wait for a check that ended
                        self._cond.acquire()
                        self._last, self._done, self._running = got, self._started, False
                        self._cond.notify_all()
                else:
                    self._cond.wait()
            return self._last

    def _run(self) -> Revision | None:
        self.sent += 1
        try:
            return self._ask()
        except Exception as exc:  # noqa: BLE001 - a failed check only means "ask the database itself"
            if self._unsupported(exc):
                with self._cond:
                    self._off_until = self._clock() + self._backoff
            return None
