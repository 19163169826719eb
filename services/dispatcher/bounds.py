"""A lower bound on what a task costs a robot, so that robots that cannot win need no plan.

The planner's durations (its PDDL domain) are path lengths over the map's connections divided by
the robot's velocity (each step a planar distance, a stair's longer), plus actions of fixed
duration (an elevator ride, picking up, inspecting). Two bounds never exceed the planner's
optimum, and the larger is used (tests check it against the real planner):

- along the connections: the shortest path over every connection of the robot's database (a
  superset of what it may use), each step its planar distance, steps between a place and an
  elevator's doorway counted 0 and each step into or out of a car half of the 60 s ride (at the
  robot's velocity): the planner's only way through a car is a ride, doorway - car - doorway, at
  the ride's fixed duration, so every ride is two such steps. Robots whose databases have the same
  connections and velocity share one graph (`Geometry.graph_key`), so a task costs one
  shortest-path search per graph and place it names, not one per robot;
- straight lines: by the triangle inequality no path is shorter, for a robot whose elevator rides
  all last at least the planar step they replace (`Geometry.safe`; for another robot this bound is 0).

Per task kind, with d the distance and a feasible plan (a partial plan does not do the task):
guidance start -> goal; delivery start -> pickup -> goal (without a pickup, start -> goal), plus
get and give; surveillance start -> each place in order (-> home), plus an inspection per place;
patrol of listed places: the shortest order start -> places (-> home) (up to 6 places; above, the
farthest place's start -> place (-> home)), plus a check per place; a region patrol: 0. A place off
the robot's graph (outside its area, unknown, or with no path) gives an infinite bound: no plan of
the robot does the task.
"""

from __future__ import annotations

import hashlib
import heapq
import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from schemas.fleet import Obstacle, SubmitRequest
from schemas.messages import OnDemandDatabase, TaskKind

__all__ = ["Geometry", "geometry_of", "lower_bound", "ride_waits", "islands", "shortest", "stops", "Distances",
           "FIXED_DURATIONS"]

#: metres from a source place to every place reachable along the connections
Distances = Mapping[str, float]


@dataclass(frozen=True)
class Geometry:
    velocity: float
    xy: Mapping[str, tuple[float, float]]
    safe: bool = True  # every elevator ride lasts at least the planar step it replaces
    # place -> ((neighbour, metres), ...): the connections, a step into or out of a car half a ride (module doc)
    graph: Mapping[str, tuple[tuple[str, float], ...]] = field(default_factory=dict, compare=False)
    graph_key: str = ""  # a digest of the graph: robots with equal keys share distances
    # leaf places of the database the robot may never use, and why: area, stairs or width
    barred: Mapping[str, Obstacle] = field(default_factory=dict, compare=False)
    # a barred place -> the usable places it connects (a barred doorway between two parts)
    barred_links: Mapping[str, tuple[str, ...]] = field(default_factory=dict, compare=False)
    cars: frozenset[str] = frozenset()  # the elevator cars of the graph (a ride goes doorway - car - doorway)


#: patrols of up to this many listed places are bounded by their best order (at most 720 orders)
_ORDERS = 6

#: The fixed durations (s) of the planner's PDDL domain actions the bound relies on. The dispatcher
#: meets the planner only over the bus, so they are stated here; tests/dispatcher/test_sites.py
#: fails if they differ from the planner's domain.
FIXED_DURATIONS: Mapping[str, float] = {"move_floor_using_elevator": 60.0, "get_stuff": 10.0, "give_stuff": 10.0,
                                        "inspect_place": 60.0, "check": 2.0}


def fixed_durations() -> Mapping[str, float]:
    return FIXED_DURATIONS


def geometry_of(db: OnDemandDatabase) -> Geometry:
    xy = {p.name: (float(p.x), float(p.y)) for p in db.places if p.x is not None and p.y is not None}
    links: dict[str, set[str]] = {}
    for a, b in db.connections:
        links.setdefault(a, set()).add(b)
        links.setdefault(b, set()).add(a)
    ride = fixed_durations().get("move_floor_using_elevator", 0.0) * db.velocity  # metres a ride stands for
    safe = True
    lift: set[str] = set()  # elevators and their doorways: steps there are part of a fixed-time ride
    cars: set[str] = set()
    for p in db.places:
        if not any(c.endswith("Elevator") for c in p.classes):
            continue
        lift.add(p.name)
        cars.add(p.name)
        lift.update(links.get(p.name, ()))
        ends = {q for dw in links.get(p.name, ()) for q in links.get(dw, ()) if q != p.name}
        pts = [xy[q] for q in ends if q in xy]
        if any(math.hypot(a[0] - b[0], a[1] - b[1]) > ride for a in pts for b in pts):
            safe = False
    ok, barred = _static_usable(db)
    graph: dict[str, list[tuple[str, float]]] = {n: [] for n in ok}
    for a, b in sorted({(a, b) if a <= b else (b, a) for a, b in db.connections if a != b}):
        if a not in ok or b not in ok:
            continue
        pa, pb = xy.get(a), xy.get(b)
        if a in cars or b in cars:  # into or out of a car: half of the ride, whichever way it goes
            w = ride / 2
        elif a in lift or b in lift or pa is None or pb is None:
            w = 0.0
        else:
            w = max(0.0, math.hypot(pa[0] - pb[0], pa[1] - pb[1]) - 1e-4)  # below the planner's 0.1 mm rounding
        graph[a].append((b, w))
        graph[b].append((a, w))
    frozen = {k: tuple(v) for k, v in graph.items()}
    digest = hashlib.blake2b(repr(sorted(frozen.items())).encode(), digest_size=20).hexdigest()
    around: dict[str, set[str]] = {}
    for a, b in db.connections:
        for x, y in ((a, b), (b, a)):
            if x in barred and y in ok:
                around.setdefault(x, set()).add(y)
    return Geometry(velocity=db.velocity, xy=xy, safe=safe, graph=frozen, graph_key=digest, barred=barred,
                    barred_links={k: tuple(sorted(v)) for k, v in around.items()}, cars=frozenset(cars & ok))


def _static_usable(db: OnDemandDatabase) -> tuple[frozenset[str], dict[str, Obstacle]]:
    """Leaf places the robot may ever use, whatever the time and the doors: in its working area
    (Rule 1: inside an asserted canWorkingAt place), not a stair it cannot climb, not narrower than
    its footprint, not an elevator it cannot open. Hours, doors, blocks and cuts only take more away."""
    places = {p.name: p for p in db.places}
    asserted = frozenset(db.can_working_at_asserted)
    memo: dict[str, bool] = {}

    def inside_area(n: str, seen: frozenset[str]) -> bool:
        if n in memo:
            return memo[n]
        info = places.get(n)
        memo[n] = n in asserted or bool(info) and any(
            q not in seen and inside_area(q, seen | {q}) for q in info.inside)  # type: ignore[union-attr]
        return memo[n]

    working = set(db.can_working_at)
    out = set()
    barred: dict[str, Obstacle] = {}
    for n, p in places.items():
        if not p.is_leaf:
            continue
        if not (n in working or inside_area(n, frozenset({n}))):
            barred[n] = Obstacle.AREA
        elif any(c == "Stair" or c.endswith("Stair") for c in p.classes) and not db.can_climb_stairs:
            barred[n] = Obstacle.STAIRS
        elif db.footprint is not None and p.entrance_size is not None and db.footprint > p.entrance_size:
            barred[n] = Obstacle.WIDTH
        elif p.can_be_opened_by_robot is False and any(c.endswith("Elevator") for c in p.classes):
            barred[n] = Obstacle.ELEVATOR
        else:
            out.add(n)
    return frozenset(out), barred


def islands(geo: Geometry) -> dict[str, int]:
    """Each place of the graph -> the part of the graph it is in without the cars: two places in
    different parts are joined only by rides."""
    out: dict[str, int] = {}
    for root in geo.graph:
        if root in out or root in geo.cars:
            continue
        k = len(out)
        out[root] = k
        todo = [root]
        while todo:
            u = todo.pop()
            for w, _m in geo.graph.get(u, ()):
                if w not in out and w not in geo.cars:
                    out[w] = k
                    todo.append(w)
    return out


def ride_waits(geo: Geometry | None, task: SubmitRequest, start: str, part: Mapping[str, int],
               waits: Mapping[str, float], *, home: str = "") -> float:
    """Seconds of waiting for cars that every plan of the task pays at least, on top of
    `lower_bound`: a leg between places in different parts (`islands`) takes a ride, and each
    ride's reservation waits at least as long as the least busy car of the robot's graph would
    (the expected wait of a chain is never below that of a place in it). `waits` are the shared
    places' expected waits now, as plans are asked with them (`ResourceService.waits`, rounded up
    to the second: a second is taken off). 0 when no car is busy or a place is off the graph (the
    bound is infinite then anyway)."""
    if geo is None or not start or not geo.cars or not waits:
        return 0.0
    least = min(max(0.0, waits.get(c, 0.0) - 1.0) for c in geo.cars)
    if least <= 0.0:
        return 0.0
    end = (home or start) if task.return_home else None

    def rides(stops: list[str | None]) -> int:
        seq = [part.get(s) for s in stops if s]
        if any(x is None for x in seq):
            return 0
        return sum(a != b for a, b in zip(seq, seq[1:], strict=False))

    if task.task is TaskKind.GUIDANCE:
        n = rides([start, task.goal])
    elif task.task is TaskKind.DELIVERY:
        n = rides([start, task.pickup, task.goal] if task.pickup else [start, task.goal])
    elif task.task is TaskKind.SURVEILLANCE and task.places:
        n = rides([start, *task.places, end])
    elif task.places:  # a patrol visits its places in some order: out of the start's part and back
        here = part.get(start)
        parts = [part.get(p) for p in (*task.places, *([end] if end else []))]
        if here is None or any(x is None for x in parts):
            return 0.0
        away = any(x != here for x in parts)
        n = 0 if not away else (2 if end is not None and part.get(end) == here else 1)
    else:
        n = 0
    return n * least


def shortest(geo: Geometry, source: str) -> Distances:
    """Dijkstra over the geometry's graph from `source` (undirected: also the distances *to* it)."""
    dist = {source: 0.0}
    heap = [(0.0, source)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        for v, w in geo.graph.get(u, ()):
            nd = d + w
            if nd < dist.get(v, math.inf):
                dist[v] = nd
                heapq.heappush(heap, (nd, v))
    return dist


def _path(geo: Geometry, stops: list[str | None]) -> float | None:
    pts = []
    for s in stops:
        if s is None:
            continue
        p = geo.xy.get(s)
        if p is None:
            return None
        pts.append(p)
    return sum(math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(pts, pts[1:], strict=False))


def _straight(geo: Geometry, task: SubmitRequest, start: str, end: str | None) -> float:
    """Metres by straight lines (0 for a robot whose rides may be shorter than their steps)."""
    if not geo.safe:
        return 0.0
    if task.task is TaskKind.GUIDANCE:
        d = _path(geo, [start, task.goal])
    elif task.task is TaskKind.DELIVERY:
        d = _path(geo, [start, task.pickup, task.goal])
    elif task.task is TaskKind.SURVEILLANCE and task.places:
        d = _path(geo, [start, *task.places, end])
    elif task.places:
        legs = [_path(geo, [start, p, end]) for p in task.places]
        d = None if any(x is None for x in legs) else max(x for x in legs if x is not None)
    else:
        d = None
    return d or 0.0


def _connected(dist: Callable[[str], Distances], task: SubmitRequest, start: str, end: str | None) -> float:
    """Metres along the connections (0 where a place is off the graph)."""

    def d(a: str | None, b: str | None) -> float:
        if a is None or b is None:
            return 0.0
        return 0.0 if a == b else dist(b).get(a, math.inf)  # off the graph or no path: no feasible plan

    if task.task is TaskKind.GUIDANCE:
        return d(start, task.goal)
    if task.task is TaskKind.DELIVERY:
        return d(start, task.pickup) + d(task.pickup, task.goal) if task.pickup else d(start, task.goal)
    if task.task is TaskKind.SURVEILLANCE and task.places:
        stops = [start, *task.places, *([end] if end else [])]
        return sum(d(a, b) for a, b in zip(stops, stops[1:], strict=False))
    if task.places:
        one = max(d(p, start) + (d(p, end) if end else 0.0) for p in task.places)
        if len(task.places) > _ORDERS:
            return one
        # every plan visits the places in some order: the shortest order along the connections
        return max(one, min(sum(d(a, b) for a, b in zip(chain, chain[1:], strict=False))
                            for order in itertools.permutations(task.places)
                            for chain in ([start, *order, *([end] if end else [])],)))
    return 0.0


def stops(task: SubmitRequest, start: str, home: str = "") -> list[str]:
    """The places every plan of the task uses: start, goal, pickup, the listed places, home."""
    out = [start, *(x for x in (task.goal, task.pickup) if x), *task.places]
    if task.return_home and home:
        out.append(home)
    return [x for x in out if x]


def lower_bound(geo: Geometry | None, task: SubmitRequest, start: str, *, home: str = "",
                dist: Callable[[str], Distances] | None = None) -> float:
    """Seconds the task takes the robot at least, from `start` ("" or unknown: 0). `home` is where a
    `return_home` ends ("": the start); `dist(place)` gives the graph distances from a place
    (memoised by the caller; by default computed here)."""
    if geo is None or geo.velocity <= 0 or not start:
        return 0.0
    fixed = fixed_durations()
    end = (home or start) if task.return_home else None
    metres = max(_straight(geo, task, start, end),
                 _connected(dist or (lambda s: shortest(geo, s)), task, start, end) if geo.graph else 0.0)
    n = len(task.places)
    extra = {TaskKind.DELIVERY: fixed.get("get_stuff", 0.0) + fixed.get("give_stuff", 0.0),
             TaskKind.SURVEILLANCE: n * fixed.get("inspect_place", 0.0),
             TaskKind.PATROL: n * fixed.get("check", 0.0)}.get(task.task, 0.0)
    if task.task is TaskKind.PATROL and not task.places:
        extra = 0.0
    # the planner rounds each distance to 0.1 mm: keep a margin below it
    return max(0.0, (metres / geo.velocity + extra) * (1 - 1e-6) - 1e-3)
