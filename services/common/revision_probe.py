"""One revision check in flight for all of a client's callers (`<ns>/knowledge/revision`).

A planner must plan on a database that holds every update acknowledged before the request came
(read-your-writes for everyone). Asking each robot's `ondemand/<robot>` for the change since the
revision held does that, at one round trip to the knowledge service per plan. Under load, many
plans arrive while a check is on its way: a check that started after a caller came answers for it
as well, so callers join the next check rather than each sending their own. A caller never uses a
check that started before it came (it could predate an ack the caller's client already had).
A caller "came" when its request arrived (`ARRIVED`), not when it asks: a plan that waited behind
others in a busy replica's queue finds a check that started after it arrived already answered.
"""

from __future__ import annotations

import contextvars
import dataclasses
import threading
import time
from collections.abc import Callable

__all__ = ["Revision", "RevisionProbe", "ARRIVED"]

#: When the request being handled on this thread arrived (`time.monotonic()`, set by
#: services.common.bus.serve around each handler call; None outside one): a check that started
#: after it holds every update acknowledged before the request was sent.
ARRIVED: contextvars.ContextVar[float | None] = contextvars.ContextVar("tosmnav_request_arrived", default=None)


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
        self._running = False
        self._last: Revision | None = None  # the last finished check's answer (None: it failed)
        self._last_start = float("-inf")  # when the last finished check started (on `clock`)
        self._off_until = float("-inf")
        self.sent = 0  # checks sent (a reader of the bench sees the coalescing)

    def last_epoch(self) -> str | None:
        """The epoch the last finished check saw (what a database fetched after it is tagged with)."""
        with self._cond:
            return self._last.epoch if self._last is not None else None

    def current(self, since: float | None = None) -> Revision | None:
        """The answer of a check that started after `since` (on `clock`; None: now), starting
        one when none did. A planner passes the moment its request arrived (`ARRIVED`): a plan
        that waited in a queue is answered by a check that started after it came, with no new one."""
        with self._cond:
            if self._clock() < self._off_until:
                return None
            if since is None:
                since = self._clock()
            while True:
                if self._last_start > since:  # a finished check started after the caller came
                    return self._last
                if self._running:
                    self._cond.wait()
                    continue
                self._running = True
                start = self._clock()
                got: Revision | None = None
                self._cond.release()
                try:
                    got = self._run()
                finally:  # even when interrupted: the waiters must not wait for a check that ended
                    self._cond.acquire()
                    self._last, self._last_start, self._running = got, start, False
                    self._cond.notify_all()
                return got  # it started after the caller came (the caller's own)

    def _run(self) -> Revision | None:
        self.sent += 1
        try:
            return self._ask()
        except Exception as exc:  # noqa: BLE001 - a failed check only means "ask the database itself"
            if self._unsupported(exc):
                with self._cond:
                    self._off_until = self._clock() + self._backoff
            return None
