"""The campus run's site: a site's robots copied to a fleet of mixed kinds, each copy at its own
start place, written as one Turtle file the knowledge process loads; and the site's knowledge core
(of the originals), from which the task stream measures what each robot reaches (`campus_tasks`).

    turtle, fleet, kc = campus_site("x10", 100, seed=1)

The copies are made like `bench_fleet.robot_copies` (each `<robot>_c<k>` has the original's class,
velocity, footprint and working area) from one knowledge core of the plain site, but each starts
at a random leaf place of its area (not a car, a doorway or a single-robot place, not a room the
robot cannot leave (its only doorway closed, say: by the planner's graph), and none twice while
there are places enough): a hundred robots starting in four places would queue at the
first doorway and measure that, not the campus.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site

from .bench_fleet import copy_robot
from .campus_tasks import route_graph

__all__ = ["CampusFleet", "campus_site"]

_NOT_A_START = ("Doorway", "PassengerElevator", "FreightElevator", "Elevator")


@dataclass
class CampusFleet:
    robots: list[str]
    kinds: dict[str, str]  # robot -> its class (DifferentialRobot, TricycleRobot, ...)
    starts: dict[str, str]
    copy_of: dict[str, str] = field(default_factory=dict)  # copy -> the original it was made from


def campus_site(site: str, robots: int, seed: int = 1) -> tuple[str, CampusFleet, KnowledgeCore]:
    """The site's Turtle with `robots` robots (the first `robots` originals when it has more), the
    fleet, and the knowledge core of the plain site (the originals only)."""
    turtle = resolve_site(site).turtle
    kc = KnowledgeCore(turtle, site_name=site)
    base = kc.robots()
    dbs = {r: kc.ondemand(r) for r in base}
    rng = random.Random(seed)
    names = list(base[:robots])
    starts = {r: str(dbs[r].located_at) for r in names}
    kinds = {r: ",".join(dbs[r].robot_classes) for r in names}
    graphs = {r: route_graph(kc, r, str(dbs[r].located_at))[0] for r in base}
    spots = {r: sorted(p.name for p in db.places if p.is_leaf and p.name in db.can_working_at and not p.single_robot
                       and not any(c in _NOT_A_START for c in p.classes) and graphs[r].adj.get(p.name))
             for r, db in dbs.items()}
    extra: list[str] = []
    copy_of: dict[str, str] = {}
    for i in range(robots - len(base)):
        src = base[i % len(base)]
        name = f"{src}_c{i // len(base) + 2}"
        free = [p for p in spots[src] if p not in starts.values()]
        starts[name] = rng.choice(free or spots[src] or [str(dbs[src].located_at)])
        kinds[name] = kinds[src]
        copy_of[name] = src
        names.append(name)
        extra += copy_robot(kc, src, name, starts[name])
    if extra:
        turtle += "\n" + "\n".join(extra) + "\n"
    return turtle, CampusFleet(robots=names, kinds=kinds, starts=starts, copy_of=copy_of), kc
