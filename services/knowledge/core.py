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
from schemas.codec import RowCache
from schemas.ondemand import diff

from . import factcache, gcpolicy, recordcache
from . import vocab as v
from .acks import AckMemory, digest_of
from .facts import FactIndex
from .lazy_reasoner import LazyReasoner
from .literals import LiteralError, Literals
from .ondemand import SCOPE_PREDICATES, InfoCache, build_ondemand, objects_only
from .published import Published
from .reader_worker import Commit
from .reasoner import ENGINE_MARK, Reasoner
from .store import QueryResult, TripleStore, scratch_update
from .terms import Lit, Triple
from .updates import UpdateError, plan_changes

__all__ = ["KnowledgeCore", "tbox_turtle", "TBOX_PATH", "UpdateEvaluator"]

UpdateEvaluator = Callable[[set[Triple], str], tuple[list[Triple], list[Triple]]]

TBOX_PATH = Path(__file__).parent / "ontology" / "tosm.ttl"
#: the predicates whose inferred facts' derivations an on-demand database names (`rule_of`)
WHY_PREDICATES = frozenset({v.CAN_NOT_GO_THROUGH})


def tbox_turtle() -> str:
    return TBOX_PATH.read_text(encoding="utf-8")


def _in_memory_forms(stored: list[Triple], raw: list[Triple], asserted: list[Triple],
                     tbox: list[Triple]) -> list[Triple] | None:
    """The stored inferred facts with the literals the engine holds. An inferred literal is a copy
    of an asserted or T-box one (rules compare values, axioms copy them); the store keeps values,
    so each asserted literal's stored form names its in-memory form. None when one stored form
    stands for two in-memory literals (then the map is reasoned again)."""
    forms: dict[Lit, Lit] = {o: o for _s, _p, o in tbox if isinstance(o, Lit)}  # the engine reads these as stored
    for (_s, _p, o), (_s2, _p2, c) in zip(raw, asserted if len(asserted) == len(raw) else (), strict=False):
        if isinstance(o, Lit) and isinstance(c, Lit) and forms.setdefault(o, c) != c:
            return None
    if len(asserted) != len(raw):
        return None  # two stored facts became one in-memory fact: pair them no further
    return [(s, p, forms.get(o, o)) if isinstance(o, Lit) else (s, p, o) for s, p, o in stored]


def _interned(triples: Iterable[Triple], terms: dict[object, object]) -> list[Triple]:
    """The triples with each equal term one object (the store gives a new string per occurrence)."""
    get = terms.setdefault
    return [(get(s, s), get(p, p), get(o, o)) for s, p, o in triples]  # type: ignore[misc]


class KnowledgeCore:
    def __init__(self, site_turtle: str | Callable[[], str], *, site_name: str = "", store_path: Path | None = None,
                 tbox: str | None = None, freeze: bool = False,
                 on_store: Callable[[TripleStore], None] | None = None) -> None:
        """`site_turtle` may be a callable: a store that already holds the map does not need the
        site's text (generating the 100x site's 11 MB of Turtle takes seconds). `freeze`: the
        service's collector policy (gcpolicy.py), the loaded map out of the collector's reach.
        `on_store`: called with the store as soon as it is known to stay as it is through the load
        (it has the facts file of its state): the service starts its SPARQL readers from it then,
        beside the load, rather than after it."""
        self._on_store = on_store
        # a million-odd acyclic objects: collections during the load find nothing
        self._freeze = freeze
        with gcpolicy.paused(freeze=freeze):
            self._load(site_turtle, site_name, store_path, tbox)

    def _load(self, site_turtle: str | Callable[[], str], site_name: str, store_path: Path | None,
              tbox: str | None) -> None:
        self._lock = threading.RLock()
        self.store = TripleStore(store_path)
        self.site_name = site_name
        if self.store.is_initialised():
            stored = self.store.site()
            if site_name and stored and stored != site_name:
                raise TosmError(f"store {store_path} holds site {stored!r}, not {site_name!r}; "
                                "use another --store or the same --site", ErrorCode.BAD_REQUEST)
            self.site_name = stored or site_name
            tbox_triples: list[Triple] = list(self.store.triples(v.G_TBOX))
            self.revision = self.store.revision() or 0
            fresh = False
        else:
            self.store.load_turtle(tbox if tbox is not None else tbox_turtle(), v.G_TBOX)
            self.store.load_turtle(site_turtle() if callable(site_turtle) else site_turtle, v.G_ASSERTED)
            tbox_triples = list(self.store.triples(v.G_TBOX))
            self.revision = 0
            fresh = True
        # The facts file written at this very state (factcache.py): no store reads, no literal work.
        cached = None if fresh else factcache.read(self.store, ENGINE_MARK)
        closure: list[Triple] | None = None
        stored_inf: list[Triple] | None = None
        if cached is not None:
            tbox_triples, asserted, closure = cached.tbox, cached.asserted, cached.inferred
            if self._on_store is not None:
                self._on_store(self.store)  # nothing below commits: the store is the map's state
        self._literals = literals = Literals(tbox_triples)
        self._tbox = frozenset(tbox_triples)
        self.started_from_cache = cached is not None
        if cached is None:
            terms: dict[object, object] = {}  # one object per term: a third of the memory of a copy per fact
            tbox_triples = _interned(tbox_triples, terms)
            # The store keeps values (it writes "5" for "5.0"^^xsd:double); in memory each value is one
            # literal in the canonical form of its property's range, the form typed updates write too.
            try:
                raw = list(self.store.triples(v.G_ASSERTED))
                asserted = _interned(dict.fromkeys(literals.all(raw)), terms)
            except LiteralError as exc:
                raise TosmError(f"the site {self.site_name} cannot be loaded: {exc.message}", exc.code) from None
            # A store whose inferred graph this engine's code wrote (same mark) starts from it without
            # materialising again; under another mark (or none) the map is reasoned and the graph repaired.
            stored_inf = None if fresh else list(literals.all(self.store.triples(v.G_INFERRED)))
            closure = (_in_memory_forms(stored_inf, raw, asserted, tbox_triples)
                       if stored_inf is not None and self.store.closure_mark() == ENGINE_MARK else None)
            if closure is not None:
                closure = _interned(closure, terms)
            del raw, terms
        self.started_from_closure = closure is not None
        # Started from the facts file, the reasoner is built when first needed (lazy_reasoner.py)
        if cached is not None and closure is not None:
            facts, closed = [*tbox_triples, *asserted], closure
            self._engine = LazyReasoner(self._lock, build=lambda: Reasoner(facts, closure=closed), why=cached.why,
                                        why_predicates=WHY_PREDICATES, inferred_n=len(closure), freeze=self._freeze)
            inferred: Iterable[Triple] = closure
        else:
            built = Reasoner([*tbox_triples, *asserted], closure=closure)
            # the same collector policy: the first update's support counts (a million entries at the
            # 100x site) frozen as they are built, not walked by the next collections (110-144 ms)
            self._engine = LazyReasoner(self._lock, built=built, freeze=self._freeze)
            inferred = closure if closure is not None else built.inferred()
        if fresh:
            self.store.commit(revision=0, site=self.site_name, inferred_add=inferred, replace_inferred=True,
                              closure=ENGINE_MARK)
        elif not self.started_from_closure:
            same = stored_inf is not None and set(stored_inf) == set(inferred)
            self.store.commit(revision=self.revision, inferred_add=() if same else inferred,
                              replace_inferred=not same, closure=ENGINE_MARK)
        self.facts = FactIndex([*tbox_triples, *asserted], inferred)
        if cached is None:
            factcache.write(self.store, ENGINE_MARK, tbox_triples, asserted, inferred, self._labels())
        self.store.flush()
        self._ondemand_cache: dict[str, OnDemandDatabase] = {}
        self._ondemand_prev: dict[str, OnDemandDatabase] = {}  # robot -> the database built before its cached one
        # databases for a hypothetical task time (OnDemandRequest.assigned_at), by (robot, revision,
        # time), and the last one sent per (robot, time): the base of its next delta
        self._what_if: dict[tuple[str, int, float], OnDemandDatabase] = {}
        self._what_if_base: dict[tuple[str, float], OnDemandDatabase] = {}
        self._infos = InfoCache()
        # each place and object record packed once, whichever robots' databases it is sent in (the
        # service's encoder keeps them: KnowledgeHandlers.rows); the records file fills it too
        self.packed_rows = RowCache()
        # the records file of this facts file (recordcache.py), read with the store at the start
        self._records = (self.revision, self.store.facts_token()) if self.started_from_cache else None
        self._published = Published(revision=self.revision, dbs={}, bases={})
        self.on_commit: Callable[[Commit], None] = lambda _c: None  # readers follow the writer through it
        self._acks = AckMemory(self.store.acks())
        # read now, with the rest of the store (and frozen with it): a restarted service's first
        # database, whichever robot's, makes and packs none of the 28k records of the 100x site
        self._read_records()

    # ------------------------------------------------------------------ queries
    def query(self, text: str, accept: str = "", max_result_bytes: int | None = None) -> QueryResult:
        with self._lock:
            return self.store.query(text, accept=accept, max_result_bytes=max_result_bytes)

    def query_at(self, text: str, accept: str = "", max_result_bytes: int | None = None) -> tuple[QueryResult, int]:
        """A query's result and the revision it was answered at (a read replica states it)."""
        with self._lock:
            return self.store.query(text, accept=accept, max_result_bytes=max_result_bytes), self.revision

    def ondemand(self, robot: str, assigned_at: float | None = None,
                 min_revision: int | None = None) -> OnDemandDatabase:
        """The robot's on-demand database at the current revision. With `assigned_at` (hours of the
        day) it is the database the robot would have if its task were assigned then (Rules 2-3): a
        read, so nothing is written and the revision does not move; recording a task's time is the
        explicit update `task_assigned`. `min_revision` refuses (STALE) to answer from a map older
        than a revision the asker has seen acknowledged."""
        with self._lock:
            self._check_revision(min_revision)
            self._read_records()
            if assigned_at is not None and self.facts.value(v.iri(robot), v.ASSIGNED_TASK_AT) != assigned_at:
                return self._ondemand_at(robot, assigned_at)
            cached = self._ondemand_cache.get(robot)
            if cached is not None and cached.revision == self.revision:
                return cached
            db = build_ondemand(self.facts, robot, self.revision, self._infos, self.rule_of)
            if cached is not None:  # the one built before: the base of a delta to whoever still holds it
                self._ondemand_prev[robot] = cached
            self._ondemand_cache[robot] = db  # kept after updates too: the base of the next delta
            if self._published.revision == self.revision:
                self._published = self._published.built(robot, db)
            return db

    def _read_records(self) -> None:
        """The records file of the facts file the service started from (recordcache.py), read once:
        before the first database, or before the first commit (after it the file no longer
        mirrors the store; records read before it are dropped for what it touches, as records
        made then would be), so a database asked after an early update does not make them all."""
        if self._records is None:
            return
        (at, token), self._records = self._records, None
        if at == self.revision:  # no commit since the start: the file's records are this map's
            recordcache.preload(self.store, token, self._infos, self.packed_rows)

    def ondemand_read(self, robot: str, since: int | None = None, min_revision: int | None = None,
                      numbered: int | None = None) -> OnDemandDatabase | OnDemandDelta | None:
        """A robot's database (or the change from `since`) answered without the writer's lock, from
        the last committed state, while an update or another robot's build runs; None when that
        state has no database for the robot, is older than `min_revision`, or is not `numbered`
        (the last revision whose commit the service has numbered for replay: a later one would
        be answered before its own number): then `ondemand_since` answers, after the writer. An update's ack is sent after its state is published here, so
        a read asked after an ack sees it (read-your-writes)."""
        # the state is at least `numbered`: a commit is published before it is numbered
        return self._published.read(robot, since, min_revision, numbered)

    @property
    def reasoner(self) -> Reasoner:
        """The engine (built on first use when the start deferred it: lazy_reasoner.py)."""
        return self._engine.get()

    @property
    def reasoner_built(self) -> bool:
        return self._engine.built

    def prepare_updates(self) -> None:
        """What the first update would build, built now (the service calls it once live): reads
        and on-demand builds go on meanwhile (lazy_reasoner.py)."""
        self._engine.prepare()

    def rule_of(self, t: Triple) -> str | None:
        """The label of the rule or axiom that derived an inferred fact (None: asserted or absent)."""
        return self._engine.rule_of(t)

    def _labels(self) -> dict[Triple, str]:
        """The labels `rule_of` gives for the inferred facts of WHY_PREDICATES, for the facts file."""
        r = self.reasoner
        f = self.facts
        return {t: d[0] for p in WHY_PREDICATES for s in f.subjects_with(p) for o in f.iris(s, p)
                if (d := r.why(t := (s, p, o))) is not None}

    def _check_revision(self, min_revision: int | None) -> None:
        if min_revision is not None and min_revision > self.revision:
            raise TosmError(f"the map is at revision {self.revision}; revision {min_revision} was asked for, "
                            "which this knowledge service has not acknowledged", ErrorCode.STALE)

    def _ondemand_at(self, robot: str, assigned_at: float) -> OnDemandDatabase:
        """The database with assignedTaskAt(robot) = `assigned_at`, reasoned on the in-memory map and
        undone before returning (under the lock, so no other request sees the hypothetical state)."""
        key = (robot, self.revision, assigned_at)
        hit = self._what_if.get(key)
        if hit is not None:
            return hit
        cs = plan_changes(self.facts, (MapChange(kind=ChangeKind.TASK_ASSIGNED, subject=robot, value=assigned_at),))
        add = [t for t in dict.fromkeys(cs.add) if not self.facts.is_asserted(t)]
        remove = [t for t in dict.fromkeys(cs.remove) if self.facts.is_asserted(t) and t not in add]
        delta = self._engine.for_update().apply(add=add, remove=remove)
        if delta.conflicts:
            raise UpdateError(f"a task for {robot} at {assigned_at} h would make the map inconsistent: "
                              + "; ".join(str(c) for c in delta.conflicts), ErrorCode.INCONSISTENT)
        touched = {t[0] for t in (*add, *remove, *delta.added, *delta.removed)}
        try:
            self.facts.change(remove=[*remove, *delta.removed], add_asserted=add, add_inferred=delta.added)
            self._infos.invalidate(touched)
            db = build_ondemand(self.facts, robot, self.revision, self._infos, self.rule_of)
        finally:
            undo = self._engine.for_update().apply(add=remove, remove=add)
            self.facts.change(remove=[*add, *undo.removed], add_asserted=remove, add_inferred=undo.added)
            self._infos.invalidate(touched | {t[0] for t in (*undo.added, *undo.removed)})
        if len(self._what_if) >= 64:
            self._what_if.pop(next(iter(self._what_if)))
        self._what_if[key] = db
        return db

    def ondemand_since(self, robot: str, since: int, assigned_at: float | None = None,
                       min_revision: int | None = None) -> OnDemandDatabase | OnDemandDelta:
        """The robot's database as the change from revision `since` when the last one built for it
        (for the same `assigned_at`), or the one built before that, has that revision (the asker
        holds it), else the whole database: the same answer as the published state gives
        (`ondemand_read`), so a recording replays whichever of the two answered.
        Asked at the current revision, the answer is an empty delta: one cheap round trip tells a
        planner that what it holds is current (read-your-writes)."""
        with self._lock:
            self._check_revision(min_revision)
            at = assigned_at if self.facts.value(v.iri(robot), v.ASSIGNED_TASK_AT) != assigned_at else None
            base = self._ondemand_cache.get(robot) if at is None else self._what_if_base.get((robot, at))
            db = self.ondemand(robot, assigned_at)
            if at is not None:
                self._what_if_base[(robot, at)] = db
                if len(self._what_if_base) > 256:
                    self._what_if_base.pop(next(iter(self._what_if_base)))
            if base is not None and base.revision == since:
                return diff(base, db)
            prev = self._ondemand_prev.get(robot) if at is None else None
            if prev is not None and prev.revision == since:  # a second asker that held the one before
                return diff(prev, db)  # (as the published state answers it: `Published.read`)
            return db

    def describe(self, name: str) -> str | None:
        """What a name is in the whole map: "place", "robot" or "object", or None (not in the map).
        The planner uses it to tell a place outside a robot's area from a misspelt one."""
        with self._lock:
            s = v.iri(name)
            for cls, word in ((v.PLACE, "place"), (v.ROBOT, "robot"), (v.OBJECT, "object")):
                if self.facts.has_type(s, cls):
                    return word
            return None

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
            try:
                cs.add = self._literals.all(cs.add)
            except LiteralError as exc:
                raise UpdateError(exc.message) from None
            both = set(cs.add) & set(cs.remove)  # a value replaced by itself (an object moved within its place)
            add = list(dict.fromkeys(t for t in cs.add if t not in both and not self.facts.is_asserted(t)))
            remove = list(dict.fromkeys(t for t in cs.remove if t not in both and self.facts.is_asserted(t)))
            return self._commit(add, remove, update)

    def _commit(self, add: list[Triple], remove: list[Triple], update: MapUpdate,
                digest: str = "", applied: int | None = None) -> tuple[UpdateAck, MapChanged]:
        self._acks.check_id(update.request_id)
        self._read_records()  # while the store still holds the facts file's token
        delta = self._engine.for_update().apply(add=add, remove=remove)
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
            self._engine.for_update().apply(add=remove, remove=add)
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
        scoped = [t for t in (*add, *remove, *delta.added, *delta.removed) if t[1] in SCOPE_PREDICATES]
        if scoped:
            moved = objects_only(self.facts, scoped, (*remove, *delta.removed))
            if moved is None:
                self._infos.drop_scopes()
            else:  # objects added, moved or removed: each kept scope checks them again
                self._infos.objects_moved(moved, self.facts.subjects_pointing_to(moved, v.RDF_TYPE))
        self._published = self._published.committed(revision)  # last: reads see all of it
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
            try:  # one literal per value: "11" and "11.0" of an xsd:double property are one fact
                add = sorted({self._literals.canonical(t) for t in add_} - before, key=repr)
                remove = sorted({self._literals.canonical(t) for t in remove_} & before, key=repr)
            except LiteralError as exc:
                raise UpdateError(f"the update writes a literal the ontology's range refuses: {exc.message}",
                                  ErrorCode.BAD_REQUEST) from None
            if not add and not remove:
                return UpdateAck(revision=self.revision, applied=0, request_id=request_id), None
            return self._commit(add, remove, MapUpdate(changes=(), source="sparql-update", request_id=request_id),
                                digest=digest, applied=len(add) + len(remove))

    def flush(self) -> None:
        """Write the store to disk and the facts file of this state (the next start reads it)."""
        with self._lock:
            if self.store.facts_token() is None:
                # the asserted graph: the reasoner's A-box and the schema triples a site may add (its SWRL rules)
                site_schema = self.reasoner.tbox() - self._tbox
                factcache.write(self.store, ENGINE_MARK, self._tbox, (*self.reasoner.asserted_facts(), *site_schema),
                                self.reasoner.inferred_facts(), self._labels())
            recordcache.write(self.store, self.facts, self._infos)  # the next start's first databases
            self.store.flush()

    def snapshot(self) -> bytes:
        """All graphs as N-Quads at one revision."""
        return self.store.dump()

    def reader_snapshot(self) -> bytes | Path:
        """What a new reader process starts from: a checkpoint of the on-disk store (its directory,
        which the reader pool removes), else N-Quads of the in-memory one."""
        return self.store.checkpoint() or self.store.dump()

    def inferred(self) -> frozenset[Triple]:
        return self.reasoner.inferred()

    def inferred_count(self) -> int:
        """len(inferred()) without building that frozenset (0.4 M facts at the 100x site), nor
        the reasoner when the start deferred it."""
        return self._engine.inferred_count()

    def asserted(self) -> frozenset[Triple]:
        return self.reasoner.asserted()

    def triples_of(self, graph: str) -> Iterable[Triple]:
        return self.store.triples(graph)
