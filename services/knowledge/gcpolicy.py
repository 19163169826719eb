"""Keep the cyclic garbage collector's pauses independent of the map's size.

The materialised map is a million-odd acyclic tuples, sets and dicts that live as long as the
process. Left in the collector's oldest generation, every full collection walks all of them
(0.85–1.1 s at the generated 100x site) and finds nothing. `freeze_loaded()` moves them to the
permanent generation once they are built; `settle()` does the same after each state-changing
request for what that request kept (an on-demand database, the changed facts), after a
collection of the young generations so that garbage made by the request is not frozen with it.
A frozen object is still freed by reference counting when the last reference goes; only a
reference cycle among frozen objects would outlive its use, and the map's records hold none.
"""

from __future__ import annotations

import contextlib
import gc
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TypeVar

from schemas.collector import COLLECTOR_PAUSE

__all__ = ["freeze_loaded", "settle", "paused", "run_kept", "PauseMeter", "PauseStats"]

R = TypeVar("R")


@contextlib.contextmanager
def paused(*, freeze: bool = False) -> Iterator[None]:
    """No cyclic collection while a map loads (each full one walks everything built so far and
    frees nothing: 2 s of 5 at the 100x site, 7 s of 12 on a busy machine); the state is restored.
    With `freeze`, what was built is frozen before the collector is back: all of it sits in the
    youngest generation, and the first allocation after the pause would walk it all (0.4 s at
    the 100x site). Freezing keeps no garbage: a full collection after the 100x site's load
    found 0 unreachable objects."""
    with COLLECTOR_PAUSE:  # shared with every other pause in the process (schemas/collector.py)
        try:
            yield
        finally:
            if freeze:
                gc.freeze()


def freeze_loaded() -> None:
    """After loading: one full collection (what loading left behind), then freeze the rest."""
    gc.collect()
    gc.freeze()


def settle() -> None:
    """After a request that may have kept many new objects: collect the young generations (cheap:
    only what is not frozen), then freeze what survived. Not while another thread builds with the
    collector paused (the reasoner's build beside the writer): its young objects are all of the
    young generations then, and the collection would walk them (64 ms at the 100x site); what this
    request kept is frozen with them when that build ends, or at the next request's settle."""
    if COLLECTOR_PAUSE.active:
        return
    gc.collect(1)
    gc.freeze()


def run_kept(fn: Callable[[], R], keep: Callable[[R], bool]) -> R:
    """Run a request that keeps most of what it makes (a robot's first on-demand database at the
    100x site: 0.2 M new objects with its records) with the collector off, then freeze what it made
    when `keep(result)`. No collection walks them: not during the build (full collections of
    23-44 ms were measured there) nor after it (a young collection of all of them: 86 ms). A
    build leaves no cyclic garbage (0 unreachable objects after each robot's first database,
    tests/knowledge/test_gcpolicy.py), so nothing frozen outlives its use by more than its last
    reference; a failed request (an error: its traceback is a cycle) is left to the collector."""
    with COLLECTOR_PAUSE:
        out = fn()
        if keep(out):
            gc.freeze()
        return out


@dataclass
class PauseMeter:
    """The collector's pauses while installed (`with PauseMeter() as m:`), in ms per generation."""

    clock: Callable[[], float] = time.perf_counter
    pauses: list[tuple[int, float]] = field(default_factory=list)
    _start: float = 0.0

    def _callback(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._start = self.clock()
        else:
            self.pauses.append((info["generation"], (self.clock() - self._start) * 1e3))

    def __enter__(self) -> PauseMeter:
        gc.callbacks.append(self._callback)
        return self

    def __exit__(self, *_exc: object) -> None:
        gc.callbacks.remove(self._callback)

    def longest_ms(self) -> float:
        return max((ms for _g, ms in self.pauses), default=0.0)


@dataclass
class PauseStats:
    """A long-running service's collector pauses in bounded memory: the count, the longest, the
    full (generation 2) collections, and the pauses over `report_ms` not yet taken (`take_long`),
    so the service logs them after a request instead of inside the collector's callback."""

    report_ms: float = 20.0
    clock: Callable[[], float] = time.perf_counter
    cpu_clock: Callable[[], float] = time.thread_time
    wall: Callable[[], float] = time.time
    count: int = 0
    gen2: int = 0
    longest_ms: float = 0.0
    longest_cpu_ms: float = 0.0  # the same pauses in the collecting thread's CPU time: a busy machine does not inflate it
    total_ms: float = 0.0
    _long: list[tuple[int, float, float, float]] = field(default_factory=list)
    _start: float = 0.0
    _start_cpu: float = 0.0

    def _callback(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._start, self._start_cpu = self.clock(), self.cpu_clock()
            return
        ms = (self.clock() - self._start) * 1e3
        cpu_ms = (self.cpu_clock() - self._start_cpu) * 1e3
        self.longest_cpu_ms = max(self.longest_cpu_ms, cpu_ms)
        self.count += 1
        self.total_ms += ms
        self.gen2 += info["generation"] == 2
        self.longest_ms = max(self.longest_ms, ms)
        if ms > self.report_ms and len(self._long) < 1000:
            self._long.append((info["generation"], ms, cpu_ms, self.wall()))

    def install(self) -> PauseStats:
        gc.callbacks.append(self._callback)
        return self

    def remove(self) -> None:
        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)

    def take_long(self) -> list[tuple[int, float, float, float]]:
        """The pauses over `report_ms` since the last call: (generation, ms, CPU ms, wall time at its end)."""
        out, self._long = self._long, []
        return out

    def summary(self) -> dict[str, float | int]:
        return {"collections": self.count, "full_collections": self.gen2, "longest_ms": round(self.longest_ms, 2),
                "longest_cpu_ms": round(self.longest_cpu_ms, 2),
                "total_ms": round(self.total_ms, 1)}
