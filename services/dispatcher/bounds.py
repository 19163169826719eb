"""A lower bound on what a task costs a robot, so that robots that cannot win need no plan.

The planner's durations are path lengths over planar distances divided by the robot's velocity,
plus actions of non-negative duration (doors, elevators, looking). By the triangle inequality a
path that visits places in a given order is no shorter than the straight lines between them, so
the bound below never exceeds the planner's optimum (tests check it against the real planner):

- guidance: start -> goal; delivery: start -> pickup -> goal (wherever the stuff is picked up,
  the way from start to goal is no shorter than the straight line);
- surveillance and patrol of listed places: the nearest of them (a planner may skip a place it
  cannot reach, so only one place is sure to be visited); a region patrol: 0.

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


def geometry_of(db: OnDemandDatabase) -> Geometry:
    return Geometry(velocity=db.velocity,
                    xy={p.name: (float(p.x), float(p.y)) for p in db.places if p.x is not None and p.y is not None})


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
    if geo is None or geo.velocity <= 0 or not start:
        return 0.0
    if task.task is TaskKind.GUIDANCE:
        d = _path(geo, [start, task.goal])
    elif task.task is TaskKind.DELIVERY:
        d = _path(geo, [start, task.pickup, task.goal])
    elif task.places:
        legs = [_path(geo, [start, p]) for p in task.places]
        d = None if any(x is None for x in legs) else min(x for x in legs if x is not None)
    else:
        d = None
    # the planner rounds each distance to 0.1 mm: keep a margin below it
    return 0.0 if d is None else max(0.0, d / geo.velocity * (1 - 1e-6) - 1e-3)
