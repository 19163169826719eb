"""A lower bound on what a task costs a robot, so that robots that cannot win need no plan.

The planner's durations (its PDDL domain) are path lengths over planar distances divided by the
robot's velocity, plus actions of fixed duration (an elevator ride, picking up, inspecting). By
the triangle inequality a path that visits places in a given order is no shorter than the
straight lines between them; an elevator ride replaces the planar step between the places before
and after it, so the bound holds for a robot whose rides all last at least that step
(`Geometry.safe`; for another robot the bound is 0). The bound below therefore never exceeds the
planner's optimum (tests check it against the real planner):

- guidance: start -> goal; delivery: start -> pickup -> goal (wherever the stuff is picked up,
  the way from start to goal is no shorter than the straight line);
- surveillance and patrol of listed places: the nearest of them (a planner may skip a place it
  cannot reach, so only one place is sure to be visited); a region patrol: 0;
- plus the fixed actions every plan of the kind has: get and give the stuff, one inspection, one
  check.

A place the robot's geometry lacks (outside its database) gives 0: the planner answers those
quickly anyway.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from schemas.fleet import SubmitRequest
from schemas.messages import OnDemandDatabase, TaskKind

__all__ = ["Geometry", "geometry_of", "lower_bound"]


@dataclass(frozen=True)
class Geometry:
    velocity: float
    xy: Mapping[str, tuple[float, float]]
    safe: bool = True  # every elevator ride lasts at least the planar step it replaces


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
    for p in db.places:
        if not any(c.endswith("Elevator") for c in p.classes):
            continue
        ends = {q for dw in links.get(p.name, ()) for q in links.get(dw, ()) if q != p.name}
        pts = [xy[q] for q in ends if q in xy]
        if any(math.hypot(a[0] - b[0], a[1] - b[1]) > ride for a in pts for b in pts):
            safe = False
    return Geometry(velocity=db.velocity, xy=xy, safe=safe)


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


def lower_bound(geo: Geometry | None, task: SubmitRequest, start: str) -> float:
    """Seconds the task takes the robot at least, from `start` ("" or unknown: 0)."""
    if geo is None or geo.velocity <= 0 or not start or not geo.safe:
        return 0.0
    fixed = fixed_durations()
    extra = 0.0
    if task.task is TaskKind.GUIDANCE:
        d = _path(geo, [start, task.goal])
    elif task.task is TaskKind.DELIVERY:
        d = _path(geo, [start, task.pickup, task.goal])
        extra = fixed.get("get_stuff", 0.0) + fixed.get("give_stuff", 0.0)
    elif task.places:
        legs = [_path(geo, [start, p]) for p in task.places]
        d = None if any(x is None for x in legs) else min(x for x in legs if x is not None)
        extra = fixed.get("inspect_place" if task.task is TaskKind.SURVEILLANCE else "check", 0.0)
    else:
        d = None
    # the planner rounds each distance to 0.1 mm: keep a margin below it
    return 0.0 if d is None else max(0.0, (d / geo.velocity + extra) * (1 - 1e-6) - 1e-3)
