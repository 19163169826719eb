"""The knowledge core: site + rules -> materialised map, SPARQL, typed updates, on-demand databases.

No bus here. The adapter calls the handlers in `handlers.py`, which call this; replay checks call
the same. State changes only through `apply()`, which is atomic: validate, reason, check consistency,
commit to the store in one transaction, then update the in-memory index.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from pathlib import Path

from schemas import (
    ChangeKind,
    ErrorCode,
    MapChange,
    MapChanged,
    MapUpdate,
    OnDemandDatabase,
    OnDemandDelta,
    TosmError,
    UpdateAck,
)
from schemas.ondemand import diff

from . import vocab as v
from .acks import AckMemory, digest_of
from .facts import FactIndex
from .ondemand import SCOPE_PREDICATES, InfoCache, build_ondemand
from .reader_worker import Commit
from .reasoner import Reasoner
from .store import QueryResult, TripleStore, scratch_update
from .terms import Triple
from .updates import UpdateError, plan_changes

__all__ = ["KnowledgeCore", "tbox_turtle", "TBOX_PATH", "UpdateEvaluator"]

UpdateEvaluator = Callable[[set[Triple], str], tuple[list[Triple], list[Triple]]]

TBOX_PATH = Path(__file__).parent / "ontology" / "tosm.ttl"


def tbox_turtle() -> str:
    return TBOX_PATH.read_text(encoding="utf-8")


class KnowledgeCore:
    def __init__(self, site_turtle: str, *, site_name: str = "", store_path: Path | None = None,
                 tbox: str | None = None) -> None:
        self._lock = threading.RLock()
        self.store = TripleStore(store_path)
        self.site_name = site_name
        if self.store.is_initialised():
            stored = self.store.site()
            if site_name and stored and stored != site_name:
                raise TosmError(f"store {store_path} holds site {stored!r}, not {site_name!r}; "
                                "use another --store or the same --site", ErrorCode.BAD_REQUEST)
            self.site_name = stored or site_name
            tbox_triples = list(self.store.triples(v.G_TBOX))
            asserted = list(self.store.triples(v.G_ASSERTED))
            self.revision = self.store.revision() or 0
            fresh = False
        else:
            self.store.load_turtle(tbox if tbox is not None else tbox_turtle(), v.G_TBOX)
            self.store.load_turtle(site_turtle, v.G_ASSERTED)
            tbox_triples = list(self.store.triples(v.G_TBOX))
            asserted = list(self.store.triples(v.G_ASSERTED))
            self.revision = 0
            fresh = True
        self._tbox = frozenset(tbox_triples)
        self.reasoner = Reasoner([*tbox_triples, *asserted])
        inferred = self.reasoner.inferred()
        if fresh:
            self.store.commit(revision=0, site=self.site_name, inferred_add=inferred, replace_inferred=True)
        else:
            stored_inf = set(self.store.triples(v.G_INFERRED))
            if stored_inf != set(inferred):
                self.store.commit(revision=self.revision, inferred_add=inferred, replace_inferred=True)
        self.store.flush()
        self.facts = FactIndex([*tbox_triples, *asserted], inferred)
        self._ondemand_cache: dict[str, OnDemandDatabase] = {}
        self._infos = InfoCache()
        self.on_commit: Callable[[Commit], None] = lambda _c: None  # readers follow the writer through it
        self._acks = AckMemory(self.store.acks())

    # ------------------------------------------------------------------ queries
    def query(self, text: str, accept: str = "", max_result_bytes: int | None = None) -> QueryResult:
        with self._lock:
            return self.store.query(text, accept=accept, max_result_bytes=max_result_bytes)

    def ondemand(self, robot: str, assigned_at: float | None = None) -> OnDemandDatabase:
        """The robot's on-demand database; `assigned_at` first records the task time (Rules 2–3)."""
        with self._lock:
            if assigned_at is not None:
                current = self.facts.value(v.iri(robot), v.ASSIGNED_TASK_AT)
                if current != assigned_at:
                    self.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.TASK_ASSIGNED, subject=robot,
                                                            value=assigned_at),), source="planner"))
            cached = self._ondemand_cache.get(robot)
            if cached is not None and cached.revision == self.revision:
                return cached
            db = build_ondemand(self.facts, robot, self.revision, self._infos)
            self._ondemand_cache[robot] = db  # kept after updates too: the base of the next delta
            return db

    def ondemand_since(self, robot: str, since: int, assigned_at: float | None = None,
                       ) -> OnDemandDatabase | OnDemandDelta:
        """The robot's database as the change from revision `since` when the last one built for it
        has that revision (the asker holds it), else the whole database."""
        with self._lock:
            base = self._ondemand_cache.get(robot)
            db = self.ondemand(robot, assigned_at)
            if base is not None and base.revision == since:
                return diff(base, db)
            return db

    def robots(self) -> list[str]:
        return sorted(v.local(r) for r in self.facts.instances(v.ROBOT))

    # ------------------------------------------------------------------ updates
    def apply_once(self, update: MapUpdate) -> tuple[UpdateAck, MapChanged | None]:
        """`apply`, except that a batch whose `request_id` was applied before (its ack lost, the
        client retrying) is not applied again: the answer is its original ack, and no event."""
        with self._lock:
            known = self._acks.recall(update.request_id, digest_of(update.changes))
            if known is not None:
                return known, None
            return self.apply(update)

    def apply(self, update: MapUpdate) -> tuple[UpdateAck, MapChanged]:
        with self._lock:
            if not update.changes:
                raise UpdateError("a map update needs at least one change")
            if len(update.changes) > 10_000:
                raise UpdateError(f"{len(update.changes)} changes in one update; the limit is 10000",
                                  ErrorCode.TOO_LARGE)
            cs = plan_changes(self.facts, update.changes)
            both = set(cs.add) & set(cs.remove)  # a value replaced by itself (an object moved within its place)
            add = list(dict.fromkeys(t for t in cs.add if t not in both and not self.facts.is_asserted(t)))
            remove = list(dict.fromkeys(t for t in cs.remove if t not in both and self.facts.is_asserted(t)))
            return self._commit(add, remove, update)

    def _commit(self, add: list[Triple], remove: list[Triple], update: MapUpdate,
                digest: str = "", applied: int | None = None) -> tuple[UpdateAck, MapChanged]:
        self._acks.check_id(update.request_id)
        delta = self.reasoner.apply(add=add, remove=remove)
        if delta.conflicts:
            raise UpdateError("the update would make the map inconsistent: "
                              + "; ".join(str(c) for c in delta.conflicts), ErrorCode.INCONSISTENT)
        revision = self.revision + 1
        ack = UpdateAck(revision=revision, applied=len(update.changes) if applied is None else applied,
                        inferred_added=len(delta.added), inferred_removed=len(delta.removed),
                        request_id=update.request_id)
        ack_add, ack_remove = self._acks.plan(ack, digest or digest_of(update.changes))
        try:
            self.store.commit(revision=revision, asserted_add=add, asserted_remove=remove,
                              inferred_add=delta.added, inferred_remove=delta.removed,
                              ack_add=ack_add, ack_remove=ack_remove)
        except Exception:
            # The store refused: undo the reasoner so memory and disk agree.
            self.reasoner.apply(add=remove, remove=add)
            raise
        self.revision = revision
        self._acks.remember(ack_add, ack_remove)
        self.on_commit(Commit(revision=revision, asserted_add=tuple(add), asserted_remove=tuple(remove),
                              inferred_add=tuple(delta.added), inferred_remove=tuple(delta.removed),
                              ack_add=tuple(ack_add), ack_remove=tuple(ack_remove)))
        self.facts.change(remove=[*remove, *delta.removed], add_asserted=add, add_inferred=delta.added)
        touched = {t[0] for t in (*add, *remove, *delta.added, *delta.removed)}
        touched |= {t[2] for t in (*add, *remove) if isinstance(t[2], str)}  # the other end of an edge
        self._infos.invalidate(touched)
        if any(t[1] in SCOPE_PREDICATES for t in (*add, *remove, *delta.added, *delta.removed)):
            self._infos.drop_scopes()
        return ack, MapChanged(revision=revision, changes=update.changes, source=update.source)

    def sparql_update(self, text: str, changes: UpdateEvaluator | None = None, request_id: str = "",
                      ) -> tuple[UpdateAck, MapChanged | None]:
        """An administrator's SPARQL Update on the asserted graph, run on a scratch copy first so the
        rules and consistency checks see its effect before anything is committed. `changes` runs it
        elsewhere (a reader process, with a time limit) on the graph at this revision. With a
        `request_id`, a retry of an applied update gets its original ack and no event."""
        with self._lock:
            digest = digest_of(text)
            known = self._acks.recall(request_id, digest)
            if known is not None:
                return known, None
            self._acks.check_id(request_id)
            before = set(self.reasoner.asserted() - self._tbox)
            add_, remove_ = (changes or scratch_update)(before, text)
            add = sorted(set(add_) - before, key=repr)
            remove = sorted(set(remove_) & before, key=repr)
            if not add and not remove:
                return UpdateAck(revision=self.revision, applied=0, request_id=request_id), None
            return self._commit(add, remove, MapUpdate(changes=(), source="sparql-update", request_id=request_id),
                                digest=digest, applied=len(add) + len(remove))

    def snapshot(self) -> bytes:
        """All graphs as N-Quads at one revision (a reader process starts from it)."""
        return self.store.dump()

    def inferred(self) -> frozenset[Triple]:
        return self.reasoner.inferred()

    def asserted(self) -> frozenset[Triple]:
        return self.reasoner.asserted()

    def triples_of(self, graph: str) -> Iterable[Triple]:
        return self.store.triples(graph)
