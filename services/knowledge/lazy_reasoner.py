"""The knowledge core's reasoner, built when first needed after a start from the facts file.

A start from the facts file (`factcache.py`) has the closure already: reads (SPARQL, on-demand
databases) need no reasoner, only updates do. Building it is 1 s of the 100x site's start, and its
support counts 1.8 s more, so they wait for the first update or for `prepare()`, which the service
runs once it is live, without the core's lock: reads and database builds go on meanwhile, and an
update that comes first waits for that build instead of making a second. Until it exists, the one
thing a read asks of it, which rule derived an inferred canNotGoThrough, is answered from labels the
facts file keeps (the map is the file's until the first update, which builds the reasoner).
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from . import gcpolicy
from .reasoner import Reasoner
from .terms import Triple

__all__ = ["LazyReasoner"]


class LazyReasoner:
    def __init__(self, lock: threading.RLock, *, built: Reasoner | None = None,
                 build: Callable[[], Reasoner] | None = None, why: dict[Triple, str] | None = None,
                 why_predicates: frozenset[str] = frozenset(), inferred_n: int = 0, freeze: bool = False) -> None:
        """`built`, or `build` with the labels `why` of the facts of `why_predicates` and the count
        of inferred facts it will have. `lock`: the core's (held by every update)."""
        if (built is None) == (build is None):
            raise ValueError("a LazyReasoner needs either a built reasoner or a way to build one")
        self._lock = lock
        self._reasoner = built
        self._build = build
        self._why = why if built is None else None
        self._why_predicates = why_predicates
        self._inferred_n = inferred_n
        self._freeze = freeze
        self._preparing: threading.Event | None = None  # set once prepare() has built one (or failed)
        self._prepared: Reasoner | None = None

    @property
    def built(self) -> bool:
        return self._reasoner is not None

    def get(self) -> Reasoner:
        r = self._reasoner
        if r is None:
            with self._lock:
                if self._reasoner is None:
                    if self._preparing is not None:
                        self._preparing.wait()  # set without the lock: no deadlock with prepare()
                    self._install(self._prepared or self._make())
                r = self._reasoner
                assert r is not None
        return r

    def for_update(self) -> Reasoner:
        """The engine with what an update needs (its support counts) built, with the collector
        paused and frozen: built lazily by the engine, the 1.8 s of the 100x site's counts and the
        million-entry dict they fill would be walked by the next young collections (110-220 ms)."""
        r = self.get()
        if r._support is None:  # noqa: SLF001
            with self._lock, gcpolicy.paused(freeze=self._freeze):
                r._ensure_support()  # noqa: SLF001
        return r

    def rule_of(self, t: Triple) -> str | None:
        """The label of the rule or axiom that derived an inferred fact (None: asserted or absent)."""
        why = self._why
        if why is not None and t[1] in self._why_predicates:
            return why.get(t)
        d = self.get().why(t)
        return d[0] if d is not None else None

    def inferred_count(self) -> int:
        return self._inferred_n if self._reasoner is None else self._reasoner.inferred_count()

    def prepare(self) -> None:
        """Build what the first update would (the reasoner when deferred, its support counts), with
        the collector paused and the result frozen (no collection walks their million entries)."""
        with self._lock:
            built = self._reasoner
            if built is None:
                self._preparing = event = threading.Event()
        if built is not None:
            with self._lock, gcpolicy.paused(freeze=self._freeze):
                built._ensure_support()  # noqa: SLF001 - the engine builds them lazily
            return
        try:
            r = self._make()
            with gcpolicy.paused(freeze=self._freeze):
                r._ensure_support()  # noqa: SLF001
            self._prepared = r
        finally:
            event.set()
        with self._lock:
            self._install(r)
            self._prepared = self._preparing = None

    def _make(self) -> Reasoner:
        assert self._build is not None
        with gcpolicy.paused(freeze=self._freeze):  # a million-odd index entries kept for good
            return self._build()

    def _install(self, r: Reasoner) -> None:
        if self._reasoner is None:
            self._reasoner, self._build, self._why = r, None, None
