"""Our task planner ("tosm"): optimal plans on the behavior graph of the generated problem.

- guidance: Dijkstra start -> goal (optimal);
- delivery: shortest(start -> pickup) + get_stuff + shortest(pickup -> goal) + give_stuff
  (optimal: the two legs are independent);
- surveillance: chained shortest paths, inspect_place at each place in order, then home if asked
  (optimal for a fixed order);
- patrol: a tour over the shortest-path metric closure of the start and the places to check
  (`tsp.solve_tour`: exact up to `exact_limit` places, else heuristic with a 1-tree lower
  bound); `check` at the first arrival at each place. Expected waits (`waits.py`) make legs
  one-way: the exact tour is then Held-Karp over the directed costs (`_directed_tour`). The
  places' shortest paths are kept on the graph (one revision's), the tour by its cost matrix on
  the graphs derived from it, so a re-plan or a map change elsewhere does not solve it again.

Every cost is duration + expected waits when the request has waits (the graph carries them).
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Any

import numpy as np

from schemas.messages import PlanStatus, TaskKind

from .graph import BehaviorGraph, Edge
from .pddl import Domain, PddlProblem
from .tasks import TaskSpec
from .tsp import Tour, held_karp, solve_tour

__all__ = ["EngineResult", "solve", "KEEP_PLACES"]

KEEP_PLACES = 200  # patrols of up to this many places keep their legs and tour (`_patrol`)


@dataclass(frozen=True)
class EngineResult:
    status: PlanStatus
    behaviors: tuple[tuple[str, ...], ...] = ()
    cost: float = 0.0
    lower_bound: float | None = None
    unreachable: tuple[str, str] | None = None  # the leg that has no route
    note: str = ""


def _fixed(domain: Domain, action: str) -> float:
    d = domain.actions[action].fixed_duration()
    assert d is not None, f"{action} must have a fixed duration in domain.pddl"
    return d


def solve(spec: TaskSpec, problem: PddlProblem, domain: Domain, rng: random.Random,
          exact_limit: int = 13, graph: BehaviorGraph | None = None) -> EngineResult:
    """`graph` may be given when the caller caches it: it depends only on the problem's static facts
    (connections, distances, velocity), which come from the planning model."""
    g = graph if graph is not None else BehaviorGraph.from_problem(problem, domain)
    r = spec.robot
    out: list[tuple[str, ...]] = []
    cost = 0.0

    def leg(a: str, b: str) -> bool:
        nonlocal cost
        if a == b:
            return True
        found = g.path(a, b)
        if found is None:
            return False
        c, edges = found
        cost += c
        out.extend(e.behavior for e in edges)
        return True

    def act(name: str, *args: str) -> None:
        nonlocal cost
        cost += _fixed(domain, name)
        out.append((name, r, *args))

    if spec.kind is TaskKind.GUIDANCE:
        assert spec.goal is not None
        if not leg(spec.start, spec.goal):
            return EngineResult(PlanStatus.UNSOLVABLE, unreachable=(spec.start, spec.goal))
    elif spec.kind is TaskKind.DELIVERY:
        assert spec.goal and spec.stuff
        legs = (((spec.start, spec.pickup, "get_stuff"), (spec.pickup, spec.goal, "give_stuff")) if spec.pickup
                else ((spec.start, spec.goal, "give_stuff"),))  # no pickup: the robot carries the stuff
        for a, b, action in legs:
            if not leg(a, b):
                return EngineResult(PlanStatus.UNSOLVABLE, unreachable=(a, b))
            act(action, spec.stuff)
    elif spec.kind is TaskKind.SURVEILLANCE:
        here = spec.start
        for p in spec.places:
            if not leg(here, p):
                return EngineResult(PlanStatus.UNSOLVABLE, unreachable=(here, p))
            act("inspect_place", p)
            here = p
        if spec.return_home and not leg(here, spec.home_place):
            return EngineResult(PlanStatus.UNSOLVABLE, unreachable=(here, spec.home_place))
    else:
        return _patrol(spec, g, domain, rng, exact_limit)
    return EngineResult(PlanStatus.SOLVED_OPTIMAL, tuple(out), round(cost, 9), round(cost, 9), note=spec.note)


def _open_at_home(tour: Any, h: int, real: float, mat: list[list[float]]) -> Any:
    """A closed tour over a matrix whose start-home edge was made free -> the path start .. home.

    If the tour uses the free edge, dropping it leaves the optimal path (for an exact tour); if it
    does not, the path is the tour's order from the start with the real leg to home appended: valid,
    with the closed tour's cost still a lower bound, so it is reported as not optimal."""
    order = list(tour.order)
    if order and order[-1] == h:
        return type(tour)(tuple(order), tour.cost, tour.lower_bound, tour.optimal)
    if len(order) > 1 and order[1] == h:
        rest = order[1:][::-1]
        return type(tour)((0, *rest[:-1], h) if rest[-1] == h else (0, *rest), tour.cost, tour.lower_bound,
                          tour.optimal)
    path = [i for i in order if i != h] + [h]
    cost = sum(mat[a][b] for a, b in zip(path, path[1:], strict=False))
    return type(tour)(tuple(path), cost, tour.lower_bound, False)


def _directed_tour(mat: list[list[float]], h: int, closed: bool) -> Tour:
    """The exact tour over one-way costs (waits at the places entered): Held-Karp takes each leg in
    its direction. An open path to home `h` is a closed tour whose only way back to the start is from
    `h`, for free."""
    d = np.array(mat, dtype=float)
    if h:
        d[1:, 0] = float(d.sum()) + 1.0
        d[h, 0] = 0.0
        closed = True
    order, cost = held_karp(d, closed)
    return Tour(order, round(cost, 9), round(cost, 9), True)


@dataclass(frozen=True)
class _Legs:
    """A patrol's places (the start first, home last when it is another place), their
    shortest-path costs and each place's shortest-path tree (a leg's path is walked when the tour
    uses it: a tour uses n of the n^2 legs)."""

    nodes: tuple[str, ...]
    mat: tuple[tuple[float, ...], ...]
    preds: tuple[dict[str, tuple[str, Edge]], ...]
    h: int  # the index of home when it is not the start, else 0

    def path(self, i: int, j: int) -> list[Edge]:
        return BehaviorGraph.walk(self.preds[i], self.nodes[i], self.nodes[j])


def _legs(spec: TaskSpec, g: BehaviorGraph) -> _Legs | tuple[str, str]:
    """The places' shortest paths, or the leg that has no route."""
    home = spec.home_place if spec.return_home else spec.start
    nodes = [spec.start] + [p for p in spec.places if p not in (spec.start, home)]
    if home != spec.start:
        nodes.append(home)  # an open path start -> ... -> home: a tour with a free home-start edge
    n = len(nodes)
    mat = [[0.0] * n for _ in range(n)]
    preds = []
    for i, a in enumerate(nodes):
        dist, pred = g.tree(a, nodes)
        for j, b in enumerate(nodes):
            if b not in dist:
                return (a, b)
            mat[i][j] = dist[b]
        preds.append(pred)
    h = len(nodes) - 1 if home != spec.start else 0
    return _Legs(tuple(nodes), tuple(map(tuple, mat)), tuple(preds), h)


def _tour(mat_in: tuple[tuple[float, ...], ...], h: int, closed: bool, rng: random.Random, exact_limit: int) -> Tour:
    """The order over the places: a pure function of the costs (and the RNG's state)."""
    mat = [list(row) for row in mat_in]
    n = len(mat)
    one_way = any(abs(mat[i][j] - mat[j][i]) > 1e-6 * max(1.0, mat[i][j]) for i in range(n) for j in range(i))
    if one_way and n - 1 <= exact_limit:
        return _directed_tour(mat, h, closed)
    # symmetrise exact ties of floating sums (durations are symmetric by construction; waits at
    # places entered are not, and beyond the exact limit the smaller of the two directions makes
    # a lower bound: the tour is optimal only if its real cost meets it, checked by the caller)
    for i in range(n):
        for j in range(i + 1, n):
            mat[i][j] = mat[j][i] = min(mat[i][j], mat[j][i])
    free_return = None
    if h:
        free_return = mat[0][h]
        mat[0][h] = mat[h][0] = 0.0
    tour = solve_tour(mat, closed, rng, exact_limit=exact_limit)
    return _open_at_home(tour, h, free_return or 0.0, mat) if h else tour


def _patrol(spec: TaskSpec, g: BehaviorGraph, domain: Domain, rng: random.Random, exact_limit: int) -> EngineResult:
    # the legs are kept on this revision's graph by the places; the tour by the legs' costs, on the
    # graphs derived from this one too, so a patrol is solved again only when its costs change
    # (up to KEEP_PLACES places: a larger patrol's trees and matrix would hold too much memory)
    keep = len(spec.places) <= KEEP_PLACES
    legs = (g.legs.get(("patrol", spec.start, spec.places, spec.return_home, spec.home_place), lambda: _legs(spec, g))
            if keep else _legs(spec, g))
    if not isinstance(legs, _Legs):
        return EngineResult(PlanStatus.UNSOLVABLE, unreachable=legs)
    key = (legs.mat, legs.h, spec.return_home, exact_limit, hash(rng.getstate()))
    tour = (g.tours.get(key, lambda: _tour(legs.mat, legs.h, spec.return_home, rng, exact_limit))
            if keep else _tour(legs.mat, legs.h, spec.return_home, rng, exact_limit))
    nodes, h = legs.nodes, legs.h
    n = len(nodes)
    checks = set(spec.places)
    r = spec.robot
    check = _fixed(domain, "check")
    out: list[tuple[str, ...]] = []
    cost = 0.0
    order = list(tour.order) + ([0] if spec.return_home and n > 1 and not h else [])
    if spec.start in checks:
        out.append(("check", r, spec.start))
        cost += check
    for i, j in zip(order, order[1:], strict=False):
        for e in legs.path(i, j):
            out.append(e.behavior)
            cost += e.cost
        if nodes[j] in checks and j != 0:
            out.append(("check", r, nodes[j]))
            cost += check
    extra = check * len(checks)
    lb = tour.lower_bound + extra
    optimal = tour.optimal and cost <= lb + 1e-9 * max(1.0, lb)
    status = PlanStatus.SOLVED_OPTIMAL if optimal else PlanStatus.SOLVED_SATISFICING
    gap = (cost - lb) / lb * 100.0 if lb > 0 else 0.0
    note = spec.note
    if not optimal:
        what = (f"heuristic patrol order of {len(checks)} places, within {gap:.1f} % of the 1-tree lower bound"
                if not tour.optimal else
                f"patrol order of {len(checks)} places optimal with each leg's wait the smaller of its two "
                f"directions (one-way waits at single-robot places), within {gap:.1f} % of that lower bound")
        note = "; ".join(x for x in (note, what) if x)
    return EngineResult(status, tuple(out), round(cost, 9), round(min(lb, cost), 9), note=note)
