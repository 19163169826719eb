"""The planner's cache of planning models and behavior graphs, shared by concurrent queries.

A model and its graph are pure functions of a robot's database and the request's restrictions
(blocked places and why, cut connections, the time of assignment), so a re-plan or the next task
at the same revision reuses them; at a new revision the model (with its PDDL statics) is derived
from the newest one of the same robot and restrictions when only some places or objects changed
(a door's state, perception's boxes coming and going: at the 100x site a re-plan after a box was
added took 25 ms, against 615 ms when an added or removed object built the model anew), and its
graph from that model's graph when it is first needed. One lock guards both tables.

Expected waits (`PlanRequest.waits`) change edge costs, not the model: the model's line leaves
them out (a new wait every few seconds must not rebuild the model), and the graph is keyed by
them instead: each entry keeps its plain graph and a few weighted ones, by the positive waits at
its places, each weighed from the plain graph around the waited places (`BehaviorGraph.weigh`).
"""

from __future__ import annotations

import threading
from collections.abc import Hashable
from dataclasses import dataclass, field

from schemas.messages import OnDemandDatabase, PlanRequest

from .graph import BehaviorGraph
from .model import PlanningModel, build_model, derive_model
from .pddl import PddlProblem, derive_statics, load_domain

__all__ = ["CachedModel", "ModelCache"]


@dataclass
class CachedModel:
    """One database's planning model under one request's restrictions, and its behavior graph."""

    db: OnDemandDatabase
    model: PlanningModel
    graph: BehaviorGraph | None = None  # built when a query first needs it
    # the graph of the model this one was derived from, and the places that differ: the graph is
    # derived from it rather than built (None: built from the problem)
    derive_from: BehaviorGraph | None = None
    redo: frozenset[str] = frozenset()
    # relevant waits (`waits.relevant`) -> the graph with those waits, the most recent last
    weighted: dict[tuple[tuple[str, float], ...], BehaviorGraph] = field(default_factory=dict)


WEIGHTED = 8  # weighted graphs kept per model (waits change as robots come and go)


def _line(request: PlanRequest) -> tuple[Hashable, ...]:
    """What a model depends on besides the database: the robot and the request's restrictions (not
    the waits: they weigh the graph, `ModelCache.graph`)."""
    return (request.robot, request.blocked, request.blocked_why, request.cut, request.assigned_at)


class ModelCache:
    def __init__(self, recent: int = 16, lines: int = 64) -> None:
        self._recent_size, self._lines_size = recent, lines
        self._lock = threading.Lock()
        # (line, revision) -> the model of that database; a hit must hold the very same database
        self._recent: dict[tuple[Hashable, ...], CachedModel] = {}
        # line -> the newest model of that robot and restrictions, whatever the revision
        self._lines: dict[tuple[Hashable, ...], CachedModel] = {}

    def model(self, db: OnDemandDatabase, request: PlanRequest) -> CachedModel:
        """The planning model of `db` under `request`'s restrictions (found, derived, or built)."""
        line = _line(request)
        key = (*line, db.revision)
        with self._lock:
            hit = self._recent.get(key)
            if hit is not None and hit.db is db:
                return hit
            prev = self._lines.get(line)
            if prev is not None and prev.db is db:
                entry = prev
            else:
                derived = derive_model(prev.model, prev.db, db, request) if prev is not None else None
                if prev is not None and derived is not None:
                    model, redo = derived
                    derive_statics(prev.model, model, redo)
                    entry = CachedModel(db=db, model=model, derive_from=prev.graph, redo=redo)
                else:
                    entry = CachedModel(db=db, model=build_model(db, request))
            _put(self._recent, key, entry, self._recent_size)
            _put(self._lines, line, entry, self._lines_size)
            return entry

    def retain(self, robots: frozenset[str]) -> int:
        """Drop the models of every robot not in `robots` (a replica keeps only those it owns);
        how many entries went."""
        with self._lock:
            gone = 0
            for table in (self._recent, self._lines):
                for key in [k for k in table if k[0] not in robots]:
                    del table[key]
                    gone += 1
            return gone

    def robots(self) -> frozenset[str]:
        """The robots that have a model here."""
        with self._lock:
            return frozenset(str(k[0]) for k in self._lines)

    def graph(self, entry: CachedModel, problem: PddlProblem,
              waits: tuple[tuple[str, float], ...] = ()) -> BehaviorGraph:
        """The behavior graph of `entry`'s model (`problem` is one of its problems), its behaviors
        costing their expected waits too when `waits` (relevant ones, `waits.relevant`) are given."""
        with self._lock:
            if entry.graph is None:
                base, entry.derive_from = entry.derive_from, None
                entry.graph = (base.derive(problem, load_domain(), entry.redo) if base is not None
                               else BehaviorGraph.from_problem(problem, load_domain()))
            if not waits:
                return entry.graph
            hit = entry.weighted.pop(waits, None)
            if hit is None:
                hit = entry.graph.weigh(problem, load_domain(), dict(waits))
            entry.weighted[waits] = hit
            while len(entry.weighted) > WEIGHTED:
                entry.weighted.pop(next(iter(entry.weighted)))
            return hit


def _put(table: dict[tuple[Hashable, ...], CachedModel], key: tuple[Hashable, ...], entry: CachedModel,
         size: int) -> None:
    table.pop(key, None)
    table[key] = entry
    while len(table) > size:
        table.pop(next(iter(table)))
