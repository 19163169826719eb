"""One process-wide pause of the cyclic garbage collector, shared by every part that pauses it.

Large acyclic builds (a decoded campus database, a materialised map, a reasoner's indexes) run
with the collector off: each collection would walk everything made so far and find nothing. Two
threads pausing it each on their own would break each other's pause: the first to finish turns
the collector on while the other still builds, and the next collection walks all that the other
made (73 ms at the 100x site, seen when an on-demand build ended during the reasoner's build).
Here pauses nest and overlap: the collector is off while any is held, and on again after the
last one ends, only if it was on before the first.
"""

from __future__ import annotations

import gc
import threading

__all__ = ["CollectorPause", "COLLECTOR_PAUSE"]


class CollectorPause:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._depth = 0
        self._was_on = False

    def __enter__(self) -> None:
        with self._lock:
            if self._depth == 0:
                self._was_on = gc.isenabled()
                gc.disable()
            self._depth += 1

    def __exit__(self, *_exc: object) -> None:
        with self._lock:
            self._depth -= 1
            if self._depth == 0 and self._was_on:
                gc.enable()

    @property
    def active(self) -> bool:
        """Whether a pause is held (by any thread): a collection now would walk its young objects."""
        return self._depth > 0


COLLECTOR_PAUSE = CollectorPause()
