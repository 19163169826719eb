"""The campus run's task stream: each robot receives its own work, near its home.

    near = robot_reach(kc, fleet.robots, fleet.starts, copy_of, bound_s=150)
    stream = local_stream(near, sim_s=3600, interval=300, seed=1)

A stream that draws goals from anywhere on a campus brings, every few minutes, tasks that only a
slow robot crossing the whole site can do, each taking tens of minutes: no fleet finishes that.
Here every arrival is drawn for one robot (each robot its own Poisson stream, one task per
`interval` on average), from the task places it reaches from its start within `bound_s`
simulated seconds by the planner's own route costs at its own speed (`BehaviorGraph` of its
database, so a place behind a door it cannot pass or in another building is not near). The task
is still submitted without a robot: the dispatcher chooses; the stream only makes sure some
robot of the fleet can do each task in a few minutes, at a rate the fleet can keep up with.
All four kinds: a guidance to a near place, a delivery of the stuff from one near place to
another (`pickup` given; only for robots whose database knows the stuff), a surveillance and a
patrol (returning home) of two near places.
"""

from __future__ import annotations

import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from schemas import PlanRequest, TaskKind
from schemas.fleet import SubmitRequest
from schemas.messages import OnDemandDatabase
from services.knowledge.core import KnowledgeCore
from services.planner.core import PlannerCore, Prepared
from services.planner.graph import BehaviorGraph
from services.planner.pddl import load_domain

from .fleet_tasks import NOT_STOPS

__all__ = ["Arrival", "Reach", "robot_reach", "route_graph", "local_stream", "STUFF"]

STUFF = "stuff1"  # what deliveries carry (an object of the generated sites)


@dataclass(frozen=True)
class Arrival:
    at: float  # simulated seconds after the stream's start
    task: SubmitRequest
    robot: str = ""  # the robot it was drawn for (not sent: the dispatcher chooses)


@dataclass(frozen=True)
class Reach:
    """The task places a robot reaches from its home within the bound: place -> route cost in
    simulated seconds (the home itself left out), and whether it can carry the stuff."""

    home: str
    costs: Mapping[str, float]
    stuff: bool = False


def route_graph(kc: KnowledgeCore, robot: str, home: str) -> tuple[BehaviorGraph, Prepared]:
    """The planner's behavior graph of `robot`'s database (edge costs: simulated seconds at its
    speed), and the prepared request it was built from (its model says which places are usable)."""
    db = kc.ondemand(robot)

    def ondemand(_robot: str, _at: float | None = None) -> OnDemandDatabase:
        return db

    core = PlannerCore(ondemand=ondemand)
    prep = core.prepare(PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal=home, start=home), db)
    if not isinstance(prep, Prepared):
        raise ValueError(f"{robot} cannot plan from {home}: {prep.reason}")
    return BehaviorGraph.from_problem(prep.problem, load_domain()), prep


def robot_reach(kc: KnowledgeCore, robots: Sequence[str], starts: Mapping[str, str], copy_of: Mapping[str, str],
                *, bound_s: float, stuff: str = STUFF) -> dict[str, Reach]:
    """Each robot's near task places: leaf places of its working area that are planning nodes,
    not passages or cars (`NOT_STOPS`) nor single-robot places, at a route cost from its start
    of at most `bound_s`. A copy (`copy_of[robot]`, a robot of `kc` with the same class,
    velocity, footprint and area) is measured on its original's graph from its own start."""
    if not bound_s > 0:
        raise ValueError(f"the travel bound must be > 0 simulated seconds, got {bound_s}")
    graphs: dict[str, tuple[BehaviorGraph, frozenset[str], bool]] = {}
    out: dict[str, Reach] = {}
    for r in robots:
        src = copy_of.get(r, r)
        home = starts[r]
        if src not in graphs:
            g, prep = route_graph(kc, src, home)
            places = {p.name: p for p in prep.db.places}
            ok = frozenset(n for n in prep.model.working if prep.model.is_node(n) and not places[n].single_robot
                           and not any(c in NOT_STOPS for c in places[n].classes))
            graphs[src] = (g, ok, any(o.name == stuff for o in prep.db.objects))
        g, ok, knows = graphs[src]
        dist, _pred = g.dijkstra(home)
        out[r] = Reach(home=home, costs={p: round(c, 1) for p, c in sorted(dist.items())
                                         if p != home and p in ok and c <= bound_s}, stuff=knows)
    return out


def _task(rng: random.Random, near: Reach, tid: str, stuff: str) -> SubmitRequest:
    places = list(near.costs)
    kinds = [TaskKind.GUIDANCE] + ([TaskKind.DELIVERY] if near.stuff else [])
    if len(places) >= 2:
        kinds += [TaskKind.SURVEILLANCE, TaskKind.PATROL]
        kinds += [TaskKind.DELIVERY] if near.stuff else []
    kind = rng.choice(sorted(set(kinds), key=list(TaskKind).index))
    if kind is TaskKind.GUIDANCE:
        return SubmitRequest(task=kind, goal=rng.choice(places), id=tid)
    if kind is TaskKind.DELIVERY:
        pickup = rng.choice(places)
        goal = rng.choice([p for p in places if p != pickup] or [near.home])
        return SubmitRequest(task=kind, goal=goal, stuff=stuff, pickup=pickup, id=tid)
    return SubmitRequest(task=kind, places=tuple(rng.sample(places, 2)), id=tid,
                         return_home=kind is TaskKind.PATROL)


def local_stream(reach: Mapping[str, Reach], *, sim_s: float, interval: float, seed: int = 1,
                 stuff: str = STUFF) -> list[Arrival]:
    """Every robot's own Poisson stream of tasks (one per `interval` simulated seconds on average,
    over `sim_s`), each drawn from its near places, merged in time order. Seeded per robot (a
    robot's stream does not change when others are added). ValueError when a rate is not
    positive or a robot has no near place to be sent to."""
    if not (sim_s > 0 and interval > 0):
        raise ValueError(f"a task stream needs sim_s > 0 and interval > 0, got {sim_s}, {interval}")
    if not reach:
        raise ValueError("a task stream needs at least one robot")
    bare = sorted(r for r, n in reach.items() if not n.costs)
    if bare:
        raise ValueError(f"{len(bare)} robot(s) reach no task place within the bound from their start "
                         f"(e.g. {', '.join(bare[:3])}): raise the bound or start them elsewhere")
    out: list[Arrival] = []
    for robot in sorted(reach):
        rng = random.Random(f"{seed}:{robot}")
        t, k = rng.expovariate(1.0 / interval), 0
        while t < sim_s:
            out.append(Arrival(at=round(t, 3), task=_task(rng, reach[robot], f"{robot}-t{k}", stuff), robot=robot))
            k += 1
            t += rng.expovariate(1.0 / interval)
    out.sort(key=lambda a: (a.at, a.robot))
    return out
