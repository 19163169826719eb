"""The behavior graph of a problem, and Dijkstra over it.

Nodes are the problem's `leafplace` objects; an edge is one movement behavior whose cost is the
duration the domain gives it, computed with the same arithmetic as the PDDL expressions:
- `goto_place r a b` when a isConnectedTo b: distance(a, b) / velocity;
- `goto_place_through_doorway r a b dw` when a-dw-b: (distance(a, dw) + distance(dw, b)) / velocity;
- `goto_place_through_doorways r a b dw1 dw2` when a-dw1-dw2-b (two doorways in a row): the sum of
  the three distances / velocity;
- `move_floor_using_elevator r a b dwa dwb ev` when a-dwa-ev-dwb-b (dwa != dwb): the domain's 60 s.
Between two nodes only the cheapest behavior is kept (ties: the smaller behavior tuple), and
Dijkstra breaks ties by node name, so paths are deterministic. With expected waits at shared places
(`waits.py`) a behavior costs its duration plus its wait, and the cheapest is chosen on that sum
(two elevators between the same floors: the free one wins).
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .memo import Memo
from .pddl import Domain, PddlProblem
from .waits import Waits, behavior_wait

__all__ = ["Edge", "BehaviorGraph"]

PATROL_TOURS = 16  # patrols kept per graph (a few regions and place lists, with and without waits)
#: A graph of up to TREE_NODES nodes keeps the shortest-path trees of up to TREES sources (a patrol's
#: places): a patrol of other places among them finds its legs there (at most ~1 M entries a graph).
TREE_NODES = 4000
TREES = 256


@dataclass(frozen=True)
class Edge:
    to: str
    cost: float
    behavior: tuple[str, ...]


class _Rows:
    """Each node's cheapest movement behaviors to its neighbours (one row of the graph)."""

    def __init__(self, problem: PddlProblem, domain: Domain, waits: Waits | None = None) -> None:
        self.waits = waits or {}
        self.kind = problem.objects
        first = next(iter(problem.objects), "")
        if problem.objects.get(first) == "robot":  # build_problem puts the robot first: no scan of the map
            self.robot = first
        else:
            (self.robot,) = problem.objects_of("robot")
        self.v = problem.fluents[("velocity", self.robot)]
        self.dist = problem.fluents
        if problem.adjacency is not None:
            self.nbrs: Mapping[str, Sequence[str]] = problem.adjacency
        else:
            nbrs: dict[str, list[str]] = {}
            for fact in problem.init:
                if fact[0] == "isConnectedTo":
                    nbrs.setdefault(fact[1], []).append(fact[2])
            for lst in nbrs.values():
                lst.sort()
            self.nbrs = nbrs
        self.elevator = domain.actions["move_floor_using_elevator"].fixed_duration()

    def row(self, a: str) -> list[Edge]:
        kind, dist, v, robot, nbrs, elevator = self.kind, self.dist, self.v, self.robot, self.nbrs, self.elevator
        best: dict[str, Edge] = {}

        waits = self.waits

        def offer(e: Edge) -> None:
            if waits:
                w = behavior_wait(e.behavior, waits)
                if w:
                    e = Edge(e.to, e.cost + w, e.behavior)
            old = best.get(e.to)
            if old is None or (e.cost, e.behavior) < (old.cost, old.behavior):
                best[e.to] = e

        for b in nbrs.get(a, ()):
            kb = kind.get(b)
            if kb == "leafplace" and ("distance", a, b) in dist:
                offer(Edge(b, dist[("distance", a, b)] / v, ("goto_place", robot, a, b)))
            elif kb == "doorway":
                for c in nbrs.get(b, ()):
                    if c != a and kind.get(c) == "leafplace" and ("distance", a, b) in dist \
                            and ("distance", b, c) in dist:
                        cost = (dist[("distance", a, b)] + dist[("distance", b, c)]) / v
                        offer(Edge(c, cost, ("goto_place_through_doorway", robot, a, c, b)))
                    elif kind.get(c) == "doorway" and c != b and ("distance", a, b) in dist \
                            and ("distance", b, c) in dist:
                        for t in nbrs.get(c, ()):
                            if t != a and kind.get(t) == "leafplace" and ("distance", c, t) in dist:
                                cost = (dist[("distance", a, b)] + (dist[("distance", b, c)]
                                                                    + dist[("distance", c, t)])) / v
                                offer(Edge(t, cost, ("goto_place_through_doorways", robot, a, t, b, c)))
                    elif kind.get(c) == "elevator" and elevator is not None:
                        for dwb in nbrs.get(c, ()):
                            if dwb == b or kind.get(dwb) != "doorway":
                                continue
                            for t in nbrs.get(dwb, ()):
                                if t != a and kind.get(t) == "leafplace":
                                    offer(Edge(t, elevator, ("move_floor_using_elevator", robot, a, t, b, dwb, c)))
        return sorted(best.values(), key=lambda e: e.to)


class BehaviorGraph:
    def __init__(self, adj: dict[str, list[Edge]], tours: Memo[Any] | None = None) -> None:
        self.adj = adj
        # patrols over this graph (`engine._patrol`): the places' shortest-path matrix and paths,
        # by the places (this graph's own), and tours by their matrix, shared with the graphs
        # derived from this one (a change elsewhere leaves a patrol's matrix, so its tour, as it was)
        self.legs: Memo[Any] = Memo(PATROL_TOURS)
        self.tours: Memo[Any] = tours if tours is not None else Memo(PATROL_TOURS)
        self._trees: Memo[tuple[dict[str, float], dict[str, tuple[str, Edge]]]] | None = (
            Memo(TREES) if len(adj) <= TREE_NODES else None)

    @staticmethod
    def from_problem(problem: PddlProblem, domain: Domain, waits: Waits | None = None) -> BehaviorGraph:
        rows = _Rows(problem, domain, waits)
        return BehaviorGraph({a: rows.row(a) for a in problem.objects_of("leafplace")})

    def weigh(self, problem: PddlProblem, domain: Domain, waits: Waits) -> BehaviorGraph:
        """`from_problem(problem, domain, waits)` from this graph of the same problem without waits:
        only the rows of nodes with a behavior entering a waited place are redone. A car is entered
        from two steps away (node, doorway, car), a doorway from three (the far doorway of a car),
        a leaf place from four (node, doorway, car, doorway, it)."""
        rows = _Rows(problem, domain, waits)
        near: set[str] = set()
        for place in waits:
            radius = {"elevator": 2, "doorway": 3}.get(rows.kind.get(place, ""), 4)
            seen, frontier = {place}, {place}
            for _ in range(radius):
                nxt = {v for u in frontier for v in rows.nbrs.get(u, ())} - seen
                seen |= nxt
                frontier = nxt
            near |= seen
        return BehaviorGraph({a: rows.row(a) if a in near else row for a, row in self.adj.items()}, self.tours)

    def derive(self, problem: PddlProblem, domain: Domain, redo: Iterable[str]) -> BehaviorGraph:
        """`from_problem(problem, domain)` from this graph of an earlier problem of the same robot,
        when only the places in `redo` changed kind, neighbours or geometry: a node's edges reach
        at most four places out (node, doorway, elevator, doorway, node), so the rows of nodes
        within four steps of a changed place are redone."""
        rows = _Rows(problem, domain)
        near = set(redo)
        frontier = set(redo)
        # over the new connections suffice: on a path from a node to a changed place, the first
        # place in `redo` is reached through places whose connections did not change
        for _ in range(4):
            nxt: set[str] = set()
            for u in frontier:
                nxt.update(rows.nbrs.get(u, ()))
            nxt -= near
            near |= nxt
            frontier = nxt
        # only places in `redo` change kind: walk the old rows in their (sorted) order, and sort
        # again only when a place became a node
        objects = problem.objects
        adj = {}
        for a, row in self.adj.items():
            if a not in near:
                adj[a] = row
            elif objects.get(a) == "leafplace":
                adj[a] = rows.row(a)
        new = sorted(a for a in near if a not in self.adj and objects.get(a) == "leafplace")
        if new:
            adj.update((a, rows.row(a)) for a in new)
            adj = {a: adj[a] for a in sorted(adj)}
        return BehaviorGraph(adj, self.tours)

    def dijkstra(self, source: str, targets: Iterable[str] | None = None
                 ) -> tuple[dict[str, float], dict[str, tuple[str, Edge]]]:
        """Costs and predecessor edges from `source`; stops once every target is settled."""
        want = set(targets) if targets is not None else None
        dist = {source: 0.0}
        pred: dict[str, tuple[str, Edge]] = {}
        done: set[str] = set()
        heap = [(0.0, source)]
        while heap:
            d, u = heapq.heappop(heap)
            if u in done:
                continue
            done.add(u)
            if want is not None:
                want.discard(u)
                if not want:
                    break
            for e in self.adj.get(u, ()):
                nd = d + e.cost
                if e.to not in dist or nd < dist[e.to]:
                    dist[e.to] = nd
                    pred[e.to] = (u, e)
                    heapq.heappush(heap, (nd, e.to))
        return {k: v for k, v in dist.items() if k in done}, pred

    def tree(self, source: str, targets: Iterable[str]) -> tuple[dict[str, float], dict[str, tuple[str, Edge]]]:
        """`dijkstra(source, targets)` for the targets: on a graph small enough, the whole tree from
        `source`, kept. The same costs and paths to them: Dijkstra settles nodes in one order, and
        a settled node's cost and predecessor never change, so stopping early only cuts the tree."""
        if self._trees is None:
            return self.dijkstra(source, targets)
        return self._trees.get(source, lambda: self.dijkstra(source))

    @staticmethod
    def walk(pred: dict[str, tuple[str, Edge]], source: str, target: str) -> list[Edge]:
        out: list[Edge] = []
        n = target
        while n != source:
            prev, e = pred[n]
            out.append(e)
            n = prev
        out.reverse()
        return out

    def path(self, source: str, target: str) -> tuple[float, list[Edge]] | None:
        dist, pred = self.dijkstra(source, [target])
        if target not in dist:
            return None
        return dist[target], self.walk(pred, source, target)
