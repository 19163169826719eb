"""On real sites, with the real planner in-process: tasks go only to robots that can do them, and a
refusal names each robot's obstacle, checked against what the map says about that robot."""

from __future__ import annotations

import dataclasses
import random
from functools import cache

import pytest

from bench.fleet_tasks import random_tasks, task_places
from schemas import OnDemandDatabase, PlanRequest, PlanStatus, TaskKind
from schemas.fleet import Obstacle, SubmitReply, SubmitRequest, SubmitStatus
from services.dispatcher.bounds import geometry_of, lower_bound
from services.dispatcher.core import DispatcherCore
from services.dispatcher.site import PLACES_QUERY, ROBOTS_QUERY, place_kinds, robot_names
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.core import PlannerCore

GEN = "gen:buildings=2,floors=2,rooms=4,grid=3x3,seed=3"


@cache
def _turtle(site: str) -> str:
    return resolve_site(site).turtle


def _fleet(site: str) -> tuple[KnowledgeCore, DispatcherCore]:
    kc = KnowledgeCore(_turtle(site), site_name=site)
    core = DispatcherCore(PlannerCore(ondemand=kc.ondemand).plan, clock=lambda: 0.0,
                          places=place_kinds(kc.query(PLACES_QUERY).body),
                          geometry=lambda r: geometry_of(kc.ondemand(r)))
    robots = robot_names(kc.query(ROBOTS_QUERY).body)
    assert list(robots) == kc.robots()
    core.know_robots(robots)
    for r in robots:
        core.robot_seen(r, kc.ondemand(r).located_at or "")
    return kc, core


def _check_obstacle(kc: KnowledgeCore, db: OnDemandDatabase, ob: Obstacle | None, subject: str) -> None:
    """The obstacle agrees with the map (not with the planner's wording)."""
    places = {p.name: p for p in db.places}
    site = place_kinds(kc.query(PLACES_QUERY).body)
    if ob is Obstacle.UNKNOWN_PLACE:
        assert subject not in site
    elif ob is Obstacle.AREA and subject in site:
        assert subject not in db.can_working_at
    elif ob is Obstacle.AREA:  # an object (the stuff to deliver) outside the places the robot may work at
        assert not any(o.name == subject for o in db.objects), subject
    elif ob is Obstacle.WIDTH:
        p = places[subject]
        assert db.footprint is not None and p.entrance_size is not None and p.entrance_size < db.footprint
    elif ob is Obstacle.DOOR:
        assert subject in site or any(o.name == subject and "Door" in " ".join(o.classes) for o in db.objects)
    elif ob is Obstacle.ELEVATOR:
        assert any(c.endswith("Elevator") for c in site[subject])
    elif ob is Obstacle.STAIRS:
        assert "Stair" in " ".join(places[subject].classes) and not db.can_climb_stairs
    elif ob is Obstacle.HOURS:
        assert places[subject].available_start is not None or places[subject].available_end is not None
    else:
        assert ob in (Obstacle.ROUTE, Obstacle.BLOCKED, Obstacle.TASK), ob


def _verify(kc: KnowledgeCore, core: DispatcherCore, req: SubmitRequest, rep: SubmitReply) -> None:
    fresh = PlannerCore(ondemand=kc.ondemand)
    for c in rep.candidates:
        home = core.robots[c.robot].home if req.return_home else None
        plan = fresh.plan(PlanRequest(robot=c.robot, task=req.task, goal=req.goal, stuff=req.stuff,
                                      places=req.places, region=req.region, start=c.from_place or None,
                                      return_home=req.return_home, home=home))
        if c.feasible:
            assert plan.status.value.startswith("solved"), (c, plan.reason)
            assert c.duration == pytest.approx(plan.duration)
        elif not c.planned and c.obstacle is not None:  # bounded out: the map says it can never
            assert rep.status is SubmitStatus.ASSIGNED and c.reason.startswith("not planned: ")
            assert plan.status not in (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING), c
            _check_obstacle(kc, kc.ondemand(c.robot), c.obstacle, c.subject)
        elif not c.planned:  # skipped by the lower bound: it could not have finished sooner
            assert rep.status is SubmitStatus.ASSIGNED and c.start is not None
            best = next(x for x in rep.candidates if x.robot == rep.robot)
            if plan.status in (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING):  # a whole-task plan
                assert c.start + plan.duration >= (best.finish or 0.0) - 1e-6, (c, plan.duration, best)
        else:  # no plan of the whole task (a partial one leaves places out)
            assert plan.status not in (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING), c
            assert c.obstacle is not None and c.reason
            _check_obstacle(kc, kc.ondemand(c.robot), c.obstacle, c.subject)
    if rep.status is SubmitStatus.ASSIGNED:
        chosen = next(c for c in rep.candidates if c.robot == rep.robot)
        assert chosen.feasible
        assert chosen.finish == min(c.finish for c in rep.candidates if c.feasible and c.finish is not None)
        assert rep.robot in rep.reason
    else:
        assert rep.status is SubmitStatus.REFUSED
        assert {c.robot for c in rep.candidates} == set(kc.robots())
        assert all(c.planned for c in rep.candidates)  # a refusal asks every robot
        for c in rep.candidates:
            assert f"{c.robot}: {c.obstacle.value if c.obstacle else ''}" in rep.reason


def test_paper_site_named_obstacles() -> None:
    kc, core = _fleet("paper")
    want = {  # task -> the obstacle of each robot that cannot (robots not named can)
        ("guidance", "room311"): {"smartcookie1": Obstacle.AREA},
        # smartcookie1 could reach road8, but stuff1 lies in building1, outside its area
        ("delivery", "road8"): {"kirobot1": Obstacle.AREA, "nrlab02_1": Obstacle.AREA, "smartcookie1": Obstacle.AREA},
        ("guidance", "room999"): dict.fromkeys(kc.robots(), Obstacle.UNKNOWN_PLACE),
        ("guidance", "room215"): {"nrlab02_1": Obstacle.WIDTH, "smartcookie1": Obstacle.AREA},
        ("guidance", "room123"): {"kirobot1": Obstacle.DOOR, "nrlab02_1": Obstacle.DOOR, "nrlab04_1": Obstacle.DOOR,
                                  "smartcookie1": Obstacle.AREA},
    }
    for (kind, goal), obstacles in want.items():
        req = SubmitRequest(task=TaskKind(kind), goal=goal, stuff="stuff1" if kind == "delivery" else None)
        rep, _eff = core.submit(req)
        # a robot that cannot is named with its obstacle, planned or (once another can, and the map
        # says it can never) bounded out
        got = {c.robot: c.obstacle for c in rep.candidates if not c.feasible and c.obstacle is not None}
        assert got == obstacles, (goal, rep.reason)
        _verify(kc, core, req, rep)
        if len(obstacles) == len(kc.robots()):
            assert rep.status is SubmitStatus.REFUSED and rep.robot == ""
        else:
            assert rep.status is SubmitStatus.ASSIGNED and rep.robot not in obstacles


def test_paper_site_hours() -> None:
    kc, core = _fleet("paper")
    # doorway121 (7-22 h) is nrlab04_1's way out of building1 at corridor17; at 23.5 h it is closed
    core.robot_seen("nrlab04_1")
    core.robots["nrlab04_1"].place = "corridor17"
    rep, _ = core.submit(SubmitRequest(task=TaskKind.GUIDANCE, goal="sidewalk1", robot="nrlab04_1", assigned_at=23.5))
    [c] = rep.candidates
    # the way out through doorway121 is cut by its hours (the other ways by a door and the elevators)
    assert rep.status is SubmitStatus.REFUSED and Obstacle.HOURS in (c.obstacle, *c.also), c.reason
    assert {Obstacle.DOOR, Obstacle.HOURS, Obstacle.ELEVATOR} == {c.obstacle, *c.also}
    core.robots["nrlab04_1"].place = "corridor17"
    rep, _ = core.submit(SubmitRequest(task=TaskKind.GUIDANCE, goal="sidewalk1", robot="nrlab04_1", assigned_at=12.0))
    assert rep.status is SubmitStatus.ASSIGNED, rep.reason




@pytest.mark.parametrize("site", ["paper", "skku", GEN])
def test_tasks_go_only_to_robots_that_can_do_them(site: str) -> None:
    kc, core = _fleet(site)
    tasks = random_tasks(task_places(kc), random.Random(7), 10)
    statuses = set()
    for req in tasks:
        rep, _eff = core.submit(req)
        statuses.add(rep.status)
        _verify(kc, core, req, rep)
    assert SubmitStatus.ASSIGNED in statuses


@pytest.mark.parametrize("site", ["paper", "skku", GEN])
def test_the_lower_bound_never_exceeds_the_plan(site: str) -> None:
    """The bound that spares plans is admissible: on random tasks and starts it is at most the optimum."""
    kc = KnowledgeCore(_turtle(site), site_name=site)
    planner = PlannerCore(ondemand=kc.ondemand)
    rng = random.Random(3)
    checked = 0
    for req in random_tasks(task_places(kc), random.Random(11), 40):
        for r in kc.robots():
            db = kc.ondemand(r)
            start = rng.choice(sorted(db.can_working_at))
            plan = planner.plan(PlanRequest(robot=r, task=req.task, goal=req.goal, stuff=req.stuff, places=req.places,
                                            start=start, return_home=req.return_home))
            # a partial plan (a place skipped) does not do the task: the bound is for plans that do
            if plan.status in (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING):
                assert lower_bound(geometry_of(db), req, start) <= plan.duration, (r, req, start)
                checked += 1
    assert checked >= 10


def test_no_bound_for_a_robot_whose_elevator_ride_is_shorter_than_its_step() -> None:
    """An elevator whose doors open 200 m apart: a 60 s ride is faster than the straight line."""
    from schemas import OnDemandDatabase, PlaceInfo

    def leaf(name: str, cls: str, x: float) -> PlaceInfo:
        return PlaceInfo(name=name, classes=(cls,), is_leaf=True, x=x, y=0.0)

    db = OnDemandDatabase(robot="r", robot_classes=("DifferentialRobot",), revision=1, velocity=1.0,
                          places=(leaf("a", "Corridor", 0.0), leaf("da", "Doorway", 1.0),
                                  leaf("ev", "FreightElevator", 100.0), leaf("db", "Doorway", 199.0),
                                  leaf("b", "Corridor", 200.0)),
                          connections=(("a", "da"), ("da", "ev"), ("db", "ev"), ("b", "db")))
    geo = geometry_of(db)
    assert not geo.safe
    assert lower_bound(geo, SubmitRequest(task=TaskKind.GUIDANCE, goal="b"), "a") == 0.0
    near = dataclasses.replace(db, places=tuple(dataclasses.replace(p, x=min(p.x or 0.0, 30.0)) for p in db.places))
    assert geometry_of(near).safe and lower_bound(geometry_of(near), SubmitRequest(task=TaskKind.GUIDANCE, goal="b"),
                                                  "a") == pytest.approx(30.0, abs=1e-2)


def test_the_bound_knows_the_planner_domain_durations() -> None:
    from services.dispatcher.bounds import FIXED_DURATIONS
    from services.planner.pddl import load_domain

    domain = {a.name: a.fixed_duration() for a in load_domain().actions.values()}
    assert {k: domain[k] for k in FIXED_DURATIONS} == dict(FIXED_DURATIONS)
