"""The campus run's site and task stream: a site's robots copied to a fleet of mixed kinds, each
copy at its own start place, written as one Turtle file the knowledge process loads; and seeded
tasks arriving over simulated time at a rate per robot.

    turtle, fleet = campus_site("x10", 100, seed=1)
    stream = task_stream(fleet, robots=100, sim_s=3600, interval=600, seed=1)

The copies are made like `bench_fleet.robot_copies` (each `<robot>_c<k>` has the original's class,
velocity, footprint and working area) from one knowledge core of the plain site, but each starts
at a random leaf place of its area (not a car, a doorway or a single-robot place, and none twice
while there are places enough): a hundred robots starting in four places would queue at the
first doorway and measure that, not the campus.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

from schemas.fleet import SubmitRequest
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site

from .bench_fleet import copy_robot
from .fleet_run import tasks_for

__all__ = ["CampusFleet", "Arrival", "campus_site", "task_stream"]

_NOT_A_START = ("Doorway", "PassengerElevator", "FreightElevator", "Elevator")


@dataclass
class CampusFleet:
    robots: list[str]
    kinds: dict[str, str]  # robot -> its class (DifferentialRobot, TricycleRobot, ...)
    starts: dict[str, str]
    tasks: list[SubmitRequest] = field(default_factory=list)  # a pool the stream takes from, in order


@dataclass(frozen=True)
class Arrival:
    at: float  # simulated seconds after the stream's start
    task: SubmitRequest


def campus_site(site: str, robots: int, seed: int = 1, pool: int = 0) -> tuple[str, CampusFleet]:
    """The site's Turtle with `robots` robots (the first `robots` originals when it has more) and
    the fleet, with a pool of `pool` seeded tasks of all four kinds over the originals' places."""
    turtle = resolve_site(site).turtle
    kc = KnowledgeCore(turtle, site_name=site)
    base = kc.robots()
    dbs = {r: kc.ondemand(r) for r in base}
    rng = random.Random(seed)
    names = list(base[:robots])
    starts = {r: str(dbs[r].located_at) for r in names}
    kinds = {r: ",".join(dbs[r].robot_classes) for r in names}
    spots = {r: sorted(p.name for p in db.places if p.is_leaf and p.name in db.can_working_at and not p.single_robot
                       and not any(c in _NOT_A_START for c in p.classes)) for r, db in dbs.items()}
    extra: list[str] = []
    for i in range(robots - len(base)):
        src = base[i % len(base)]
        name = f"{src}_c{i // len(base) + 2}"
        free = [p for p in spots[src] if p not in starts.values()]
        starts[name] = rng.choice(free or spots[src] or [str(dbs[src].located_at)])
        kinds[name] = kinds[src]
        names.append(name)
        extra += copy_robot(kc, src, name, starts[name])
    tasks = tasks_for(kc, pool, seed) if pool else []
    if extra:
        turtle += "\n" + "\n".join(extra) + "\n"
    return turtle, CampusFleet(robots=names, kinds=kinds, starts=starts, tasks=tasks)


def task_stream(fleet: CampusFleet, *, sim_s: float, interval: float, seed: int = 1) -> list[Arrival]:
    """Tasks from the fleet's pool arriving as a Poisson stream over `sim_s` simulated seconds, at
    one task per `interval` simulated seconds per robot (on average): the fleet-wide rate is
    robots / interval. The pool must be large enough (ValueError otherwise)."""
    if not (sim_s > 0 and interval > 0):
        raise ValueError(f"a task stream needs sim_s > 0 and interval > 0, got {sim_s}, {interval}")
    rng = random.Random(seed * 7919 + 1)
    rate = len(fleet.robots) / interval
    out: list[Arrival] = []
    t = rng.expovariate(rate)
    while t < sim_s:
        if len(out) >= len(fleet.tasks):
            raise ValueError(f"the task pool ({len(fleet.tasks)}) is smaller than the stream: "
                             f"{len(fleet.robots)} robots, one task per {interval:g} s each, over {sim_s:g} s")
        out.append(Arrival(at=round(t, 3), task=fleet.tasks[len(out)]))
        t += rng.expovariate(rate)
    return out
