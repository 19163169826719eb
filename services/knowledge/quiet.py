"""When a writer has been idle a while: the moment for work nobody is waiting for yet."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

__all__ = ["Quiet"]


class Quiet:
    """`busy()`/`done()` around each piece of work; `wait_quiet(q, latest)` returns once no work
    has run for `q` seconds since it was called (True), or after `latest` seconds in any case (False)."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._cond = threading.Condition()
        self._running = 0
        self._last = clock()

    def busy(self) -> None:
        with self._cond:
            self._running += 1

    def done(self) -> None:
        with self._cond:
            self._running -= 1
            self._last = self._clock()
            self._cond.notify_all()

    def wait_quiet(self, quiet_s: float, latest_s: float) -> bool:
        """Quiet counts from the call at the earliest: work that ended before it is not waited for."""
        start = self._clock()
        end = start + latest_s
        with self._cond:
            self._last = max(self._last, start)
            while True:
                now = self._clock()
                if self._running == 0 and now - self._last >= quiet_s:
                    return True
                if now >= end:
                    return False
                wait = end - now if self._running else min(end - now, quiet_s - (now - self._last))
                self._cond.wait(max(wait, 0.001))
