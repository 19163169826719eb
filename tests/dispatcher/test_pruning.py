"""Pruning by lower bounds keeps the choice exact: the dispatcher that plans only robots that can
still win picks the robot (and the finish) that planning every robot picks, on fleets with
several robots of each kind, queues ahead, homes to return to, and deliveries whose stuff lies
elsewhere; and the graph bound is admissible against the real planner with a home."""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from bench.bench_fleet import fleet_site
from bench.fleet_tasks import random_tasks, task_places
from schemas import PlanRequest, PlanStatus, TaskKind
from schemas.fleet import SubmitRequest, SubmitStatus
from services.dispatcher.bounds import Geometry, geometry_of, lower_bound, shortest
from services.dispatcher.core import DispatcherCore, RobotView
from services.dispatcher.site import PLACES_QUERY, place_kinds, stuff_place, stuff_query
from services.planner.core import PlannerCore


class _PlansEveryRobot(DispatcherCore):
    """The reference: no robot is ever bounded out (even one whose queue ends after the best finish)."""

    def _bound(self, v: RobotView, task: SubmitRequest, place: str) -> float:
        return -math.inf


GEN = "gen:buildings=2,floors=2,rooms=4,grid=3x3,seed=3"


def _solved(kc: Any, plan: Callable[[PlanRequest], Any], rng: random.Random, *, homes: bool = True
            ) -> Iterator[tuple[str, SubmitRequest, str, str, Any, Any]]:
    """(robot, task, start, home, database, reply) for 30 random tasks, each robot from a random
    start (and home), where the plan does the task."""
    for req in random_tasks(task_places(kc), rng, 30):
        for r in kc.robots():
            db = kc.ondemand(r)
            ok = sorted(p for p in db.can_working_at if not p.startswith(("doorway", "elevator")))
            start = rng.choice(ok)
            home = rng.choice(ok) if homes else ""
            reply = plan(PlanRequest(robot=r, task=req.task, goal=req.goal, stuff=req.stuff, places=req.places,
                                     start=start, return_home=req.return_home,
                                     home=home if req.return_home and home else None))
            if reply.status in (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING):
                yield r, req, start, home, db, reply




@pytest.mark.parametrize(("site", "robots"), [("paper", 12), (GEN, 10)])
def test_pruned_choice_equals_planning_every_robot(site: str, robots: int) -> None:
    kc, starts = fleet_site(site, robots, seed=2)
    planner = PlannerCore(ondemand=kc.ondemand)
    places = place_kinds(kc.query(PLACES_QUERY).body)
    geometry = {r: geometry_of(kc.ondemand(r)) for r in kc.robots()}
    def locate(stuff: str) -> str | None:
        q = stuff_query(stuff)
        return stuff_place(kc.query(q).body) if q else None

    pruned = DispatcherCore(planner.plan, clock=lambda: 0.0, places=places, geometry=geometry.get, locate=locate)
    every = _PlansEveryRobot(planner.plan, clock=lambda: 0.0, places=places)
    for core in (pruned, every):
        for r in kc.robots():
            core.robot_seen(r, starts[r])
    spared = assigned = 0
    for req in random_tasks(task_places(kc), random.Random(5), 24):  # robots accumulate queues: later tasks start after others
        a, _ = pruned.submit(req)
        b, _ = every.submit(req)
        assert all(c.planned for c in b.candidates)
        assert (a.status, a.robot) == (b.status, b.robot), (req, a.reason, b.reason)
        assert a.estimate_finish == pytest.approx(b.estimate_finish) if b.estimate_finish is not None \
            else a.estimate_finish is None
        spared += sum(not c.planned for c in a.candidates)
        assigned += a.status is SubmitStatus.ASSIGNED
    assert assigned >= 8 and spared >= 20  # the bound does spare plans


@pytest.mark.parametrize("site", ["paper", GEN])
def test_the_graph_bound_with_a_home_never_exceeds_the_plan(site: str) -> None:
    kc, _ = fleet_site(site, 4, seed=0)
    planner = PlannerCore(ondemand=kc.ondemand)
    checked = tighter = 0
    for r, req, start, home, db, plan in _solved(kc, planner.plan, random.Random(9)):
        geo = geometry_of(db)
        lb = lower_bound(geo, req, start, home=home)
        assert lb <= plan.duration, (r, req, start, home, lb, plan.duration)
        straight = lower_bound(geo.__class__(velocity=geo.velocity, xy=geo.xy, safe=geo.safe), req, start, home=home)
        tighter += lb > straight + 1.0
        checked += 1
    assert checked >= 20 and tighter >= 1  # along the connections is tighter than straight lines somewhere


def test_a_place_off_the_robot_graph_has_no_finite_bound() -> None:
    kc, _ = fleet_site("paper", 4, seed=0)
    db = kc.ondemand("smartcookie1")  # outdoor robot: rooms are outside its area
    geo = geometry_of(db)
    start = sorted(p for p in db.can_working_at if p in geo.graph)[0]
    assert lower_bound(geo, SubmitRequest(task=TaskKind.GUIDANCE, goal="room311"), start) == float("inf")
    assert shortest(geo, start)[start] == 0.0
    assert lower_bound(geo, SubmitRequest(task=TaskKind.GUIDANCE, goal=start), start) == 0.0


def test_a_map_change_asks_the_geometries_again() -> None:
    """The bounds rest on what the map says of each robot (its area, widths, elevators): after a map
    change (the adapter calls forget_geometry) they are asked again, once per robot."""
    kc, starts = fleet_site("paper", 4, seed=0)
    planner = PlannerCore(ondemand=kc.ondemand)
    asked: list[str] = []

    def geometry(r: str) -> Geometry:
        asked.append(r)
        return geometry_of(kc.ondemand(r))

    core = DispatcherCore(planner.plan, clock=lambda: 0.0, places=place_kinds(kc.query(PLACES_QUERY).body),
                          geometry=geometry)
    for r in kc.robots():
        core.robot_seen(r, starts[r])
    core.submit(SubmitRequest(task=TaskKind.GUIDANCE, goal="corridor21"))
    core.submit(SubmitRequest(task=TaskKind.GUIDANCE, goal="room311"))
    assert sorted(asked) == sorted(kc.robots())  # once each
    core.forget_geometry()
    core.submit(SubmitRequest(task=TaskKind.GUIDANCE, goal="corridor21"))
    assert sorted(asked) == sorted(kc.robots() * 2)


def test_every_elevator_ride_is_in_the_bound() -> None:
    """The planner's only way through a car is a ride of the domain's fixed duration: two floors
    joined by one elevator cost the ride at any velocity, and the car's doorways no more."""
    from schemas import OnDemandDatabase, PlaceInfo

    def leaf(name: str, cls: str, x: float) -> PlaceInfo:
        return PlaceInfo(name=name, classes=(cls,), is_leaf=True, x=x, y=0.0)

    for velocity in (0.5, 1.0, 2.0):
        db = OnDemandDatabase(robot="r", robot_classes=("DifferentialRobot",), revision=1, velocity=velocity,
                              places=(leaf("a", "Corridor", 0.0), leaf("da", "Doorway", 4.0),
                                      leaf("ev", "Elevator", 5.0), leaf("db", "Doorway", 6.0),
                                      leaf("b", "Corridor", 10.0)),
                              can_working_at=("a", "da", "ev", "db", "b"),
                              connections=(("a", "da"), ("da", "ev"), ("db", "ev"), ("b", "db")))
        geo = geometry_of(db)
        assert lower_bound(geo, SubmitRequest(task=TaskKind.GUIDANCE, goal="b"), "a") == pytest.approx(60.0, abs=1e-2)
        there_and_back = SubmitRequest(task=TaskKind.SURVEILLANCE, places=("b", "a"))
        assert lower_bound(geo, there_and_back, "a") == pytest.approx(2 * 60.0 + 2 * 60.0, abs=1e-2)  # + inspections


def test_the_bound_is_the_plan_for_most_tasks_that_ride() -> None:
    """On a site of two buildings of two floors the bound, rides counted, is the optimal plan's
    duration for most tasks whose plans take an elevator (it was a ride short for each before), and
    never more."""
    kc, _ = fleet_site(GEN, 4, seed=0)
    planner = PlannerCore(ondemand=kc.ondemand)
    riding = exact = 0
    for r, req, start, _home, db, plan in _solved(kc, planner.plan, random.Random(9), homes=False):
        lb = lower_bound(geometry_of(db), req, start)
        assert lb <= plan.duration, (r, req, start, lb, plan.duration)
        if any(b[0] == "move_floor_using_elevator" for b in plan.behaviors):
            riding += 1
            exact += plan.duration - lb < 1.0
    assert riding >= 10 and exact >= 0.8 * riding, (riding, exact)


def _busy_cars(kc: object, robots: list[str]) -> tuple[object, list[str]]:
    """A reservation service over the fleet's shared places with every car held a while (a
    different while each), by robots not in the fleet."""
    from schemas.fleet import ReserveRequest
    from services.dispatcher.resources import shared_resources
    from services.dispatcher.sharing import ResourceService

    dbs = [kc.ondemand(r) for r in robots]  # type: ignore[attr-defined]
    sharing = ResourceService(shared_resources(dbs), clock=lambda: 0.0)
    cars = sorted({c for db in dbs for c in geometry_of(db).cars} & set(sharing.shared))
    for i, car in enumerate(cars):
        sharing.reserve(ReserveRequest(robot=f"other{i}", resources=(car,), expected=200.0 + 150.0 * i, timeout=9e9))
    return sharing, cars


def test_the_bound_with_the_car_waits_never_exceeds_the_plan_with_its_waits() -> None:
    """With every car busy, the plans the dispatcher weighs (planner route chosen with the waits,
    plus the expected wait of every stretch it reserves) are never shorter than the bound plus the
    waits of the rides every plan of the task takes, and those waits are in it for most riding tasks."""
    from services.dispatcher.bounds import islands, ride_waits
    from services.dispatcher.sharing import planning_with_waits

    kc, _ = fleet_site(GEN, 4, seed=0)
    planner = PlannerCore(ondemand=kc.ondemand)
    sharing, cars = _busy_cars(kc, kc.robots())
    assert len(cars) >= 2
    planned = planning_with_waits(planner.plan, sharing)  # type: ignore[arg-type]
    waits = dict(sharing.waits())  # type: ignore[attr-defined]
    checked = waited = 0
    for r, req, start, home, db, reply in _solved(kc, lambda q: planned(q).reply, random.Random(4)):
        geo = geometry_of(db)
        extra = ride_waits(geo, req, start, islands(geo), waits, home=home)
        assert lower_bound(geo, req, start, home=home) + extra <= reply.duration + 1e-6, \
            (r, req, start, home, extra, reply.duration)
        checked += 1
        waited += extra > 0
    assert checked >= 20 and waited >= 5, (checked, waited)


def test_with_busy_cars_the_pruned_choice_is_still_planning_every_robot() -> None:
    """The same fleet and tasks as planning every robot, every car busy: the same robots and
    finishes, with fewer plans than the bound without the car waits makes."""
    from services.dispatcher.sharing import planning_with_waits

    kc, starts = fleet_site(GEN, 10, seed=2)
    planner = PlannerCore(ondemand=kc.ondemand)
    places = place_kinds(kc.query(PLACES_QUERY).body)
    geometry = {r: geometry_of(kc.ondemand(r)) for r in kc.robots()}
    sharing, _cars = _busy_cars(kc, kc.robots())
    checked = planning_with_waits(planner.plan, sharing)  # type: ignore[arg-type]

    def core(cls: type[DispatcherCore], waits: bool) -> DispatcherCore:
        c = cls(lambda q: checked(q).reply, checked=checked, clock=lambda: 0.0, places=places, geometry=geometry.get,
                waits=(lambda: dict(sharing.waits())) if waits else dict)  # type: ignore[attr-defined]
        for r in kc.robots():
            c.robot_seen(r, starts[r])
        return c

    with_waits, without, every = core(DispatcherCore, True), core(DispatcherCore, False), core(_PlansEveryRobot, False)
    spared = {"with": 0, "without": 0}
    for req in random_tasks(task_places(kc), random.Random(5), 20):
        a, _ = with_waits.submit(req)
        b, _ = without.submit(req)
        c, _ = every.submit(req)
        assert (a.status, a.robot) == (b.status, b.robot) == (c.status, c.robot), (req, a.reason, c.reason)
        assert a.estimate_finish == pytest.approx(c.estimate_finish) if c.estimate_finish is not None \
            else a.estimate_finish is None
        spared["with"] += sum(not x.planned for x in a.candidates)
        spared["without"] += sum(not x.planned for x in b.candidates)
    assert spared["with"] > spared["without"], spared
