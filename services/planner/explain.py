"""Why there is no route between two places for a robot: a reason a person can act on and the
same obstacles as values (`PlanObstacle`), naming the cut that matters.

When lifting one restriction (a restricted place, a cut connection) would open a route, each such
restriction is named; otherwise the fewest on one route (Dijkstra on the number of restrictions
crossed).
"""

from __future__ import annotations

import heapq
from collections import deque

from schemas.messages import ObstacleKind, PlanObstacle

from .model import PlanningModel, pair

__all__ = ["explain_no_route", "no_route"]

Key = str | tuple[str, str]  # a restricted place, or a cut connection


def no_route(model: PlanningModel, source: str, target: str, limit: int = 6) -> tuple[str, tuple[PlanObstacle, ...]]:
    """(reason, obstacles) of a missing route from `source` to `target`."""
    head = f"no route from {source} to {target} for {model.robot}"
    if target in model.restricted:
        return f"{head}: {model.restricted[target]}", _obstacles(model, [target])
    near, far = _spread(model, source), _spread(model, target)
    singles = sorted(_single_obstacles(model, near, far), key=str)
    if singles:
        phrases = [_phrase(model, k) for k in singles]
        if len(phrases) == 1:
            return f"{head}: {phrases[0]}", _obstacles(model, singles)
        shown = "; ".join(phrases[:limit]) + (f"; and {len(phrases) - limit} more" if len(phrases) > limit else "")
        return f"{head}: lifting any one of these would open a way: {shown}", _obstacles(model, singles)
    lift = _fewest_obstacles(model, source, target)
    nowhere = (PlanObstacle(kind=ObstacleKind.NO_WAY, places=(source, target)),)
    if lift is None:
        return f"{head}: none of the {len(near)} places reachable from {source} connects towards {target}", nowhere
    if not lift:
        return (f"{head}: the places connect, but no behavior passes between them on the way (the PDDL "
                "domain has no action for that step, e.g. from one doorway straight into another)"), nowhere
    phrases = [_phrase(model, k) for k in lift]
    shown = "; ".join(phrases[:limit]) + (f"; and {len(phrases) - limit} more" if len(phrases) > limit else "")
    return (f"{head}: every way is closed by at least {len(phrases)} obstacles; the fewest, on one way: {shown}",
            _obstacles(model, lift))


def explain_no_route(model: PlanningModel, source: str, target: str, limit: int = 6) -> str:
    """The reason alone (see `no_route`)."""
    return no_route(model, source, target, limit)[0]


def _obstacles(model: PlanningModel, keys: list[Key]) -> tuple[PlanObstacle, ...]:
    out: list[PlanObstacle] = []
    for k in keys:
        if isinstance(k, tuple):
            out.append(PlanObstacle(kind=ObstacleKind.CUT, places=k))
        else:
            out.extend(model.obstacles.get(k, ()))
    return tuple(out)


def _phrase(model: PlanningModel, k: Key) -> str:
    return f"the way between {k[0]} and {k[1]} is cut" if isinstance(k, tuple) else model.restricted[k]


def _spread(model: PlanningModel, source: str) -> set[str]:
    """Places reachable from `source` over usable places and connections that are not cut."""
    seen = {source}
    todo = deque([source])
    while todo:
        u = todo.popleft()
        for w in model.links.get(u, ()):
            if w not in seen and model.usable(w) and pair(u, w) not in model.cut:
                seen.add(w)
                todo.append(w)
    return seen


def _single_obstacles(model: PlanningModel, near: set[str], far: set[str]) -> set[Key]:
    """Restrictions between the two reachable sets: lifting any one of them joins them."""
    out: set[Key] = set()
    for u in near:
        for w in model.links.get(u, ()):
            if pair(u, w) in model.cut and w in far:
                out.add(pair(u, w))
            elif w in model.restricted and any(x in far for x in model.links.get(w, ())):
                out.add(w)
    return out


def _fewest_obstacles(model: PlanningModel, source: str, target: str) -> list[Key] | None:
    """The obstacles on a route from `source` to `target` that crosses as few of them as possible
    (ties: the fewest places), in route order; None when no route exists even with every
    restriction lifted. Dijkstra on (obstacles, hops): entering a restricted place or crossing a
    cut connection costs one obstacle."""
    best: dict[str, tuple[int, int]] = {source: (0, 0)}
    prev: dict[str, str] = {}
    heap: list[tuple[int, int, str]] = [(0, 0, source)]
    while heap:
        n_obs, hops, u = heapq.heappop(heap)
        if (n_obs, hops) != best.get(u):
            continue
        if u == target:
            break
        for w in model.links.get(u, ()):
            step = int(w in model.restricted and w != target) + int(pair(u, w) in model.cut)
            if w not in model.restricted and not model.usable(w) and w != target:
                continue  # not a place a route can use at all (not a leaf of the planning graph)
            cost = (n_obs + step, hops + 1)
            if cost < best.get(w, (1 << 30, 0)):
                best[w] = cost
                prev[w] = u
                heapq.heappush(heap, (cost[0], cost[1], w))
    if target not in best:
        return None
    route = [target]
    while route[-1] != source:
        route.append(prev[route[-1]])
    route.reverse()
    out: list[Key] = []
    for u, w in zip(route, route[1:], strict=False):
        if pair(u, w) in model.cut:
            out.append(pair(u, w))
        if w in model.restricted and w != target:
            out.append(w)
    return out
