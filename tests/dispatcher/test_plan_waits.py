"""The reservation service's expected waits, handed to the planner as PlanRequest.waits, send a plan
through a free elevator when the one it would take is held (a generated site with two usable cars)."""

from __future__ import annotations

import dataclasses

import pytest

from schemas.fleet import ReleaseRequest, ReserveRequest, ReserveStatus
from schemas.messages import PlanReply, PlanRequest, PlanStatus, TaskKind
from services.dispatcher.sharing import ResourceService, planning_with_waits
from services.domain.shared import shared_places
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.core import PlannerCore

SITE = "gen:buildings=1,floors=2,rooms=2,elevators=3,grid=2x2,objects=1,seed=1"  # car 1 cannot be opened


@pytest.fixture(scope="module")
def knowledge() -> KnowledgeCore:
    site = resolve_site(SITE)
    return KnowledgeCore(site.turtle, site_name=site.name)


def _cars(behaviors: tuple[tuple[str, ...], ...]) -> list[str]:
    return [b[6] for b in behaviors if b[0] == "move_floor_using_elevator"]


def test_waits_lists_each_busy_shared_place_rounded_up() -> None:
    t = [0.0]
    svc = ResourceService({"ev_a": "a car", "ev_b": "a car", "dw": "narrow"}, clock=lambda: t[0])
    assert svc.waits() == ()
    svc.reserve(ReserveRequest(robot="r1", resources=("ev_a", "dw"), expected=60))
    t[0] = 10.5
    waiting, _ = svc.reserve(ReserveRequest(robot="r2", resources=("dw",), expected=5))
    assert waiting.status is ReserveStatus.WAITING
    # ev_a free at 60 s: 49.5 s from now, rounded up; dw after r2's 5 s too; ev_b is free, not listed
    assert svc.waits() == (("dw", 55.0), ("ev_a", 50.0))
    svc.release(ReleaseRequest(robot="r1"))
    assert svc.waits() == (("dw", 5.0),)  # now r2 holds dw for its 5 s
    svc.release(ReleaseRequest(robot="r2"))
    assert svc.waits() == ()


def test_a_held_car_sends_the_plan_through_the_free_one(knowledge: KnowledgeCore) -> None:
    robot, goal = "kirobot1", "corridor1_2_1"
    t = [0.0]
    svc = ResourceService(shared_places([knowledge.ondemand(r) for r in knowledge.robots()]), clock=lambda: t[0])
    planner = PlannerCore(ondemand=knowledge.ondemand, lookup=knowledge.describe)

    def plan() -> tuple[list[str], float, float]:
        rep = planner.plan(PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal=goal, start="corridor1_1_1",
                                       waits=svc.waits()))
        assert rep.status is PlanStatus.SOLVED_OPTIMAL, rep.reason
        return _cars(rep.behaviors), rep.duration, rep.wait

    free, duration, wait = plan()
    assert len(free) == 1 and wait == 0.0
    first = free[0]
    # another robot takes the car the plan would use, for 300 s
    held, _ = svc.reserve(ReserveRequest(robot="nrlab04_1", resources=(first,), expected=300))
    assert held.status is ReserveStatus.GRANTED
    other, other_duration, other_wait = plan()
    assert other != [first] and len(other) == 1 and other[0].startswith("elevator")
    assert other_wait == 0.0 and other_duration < duration + 300
    # given back: the first car again
    svc.release(ReleaseRequest(robot="nrlab04_1"))
    assert plan() == (free, duration, 0.0)
    # held only briefly: waiting for it beats any detour that costs more, and the wait is reported
    svc.reserve(ReserveRequest(robot="nrlab04_1", resources=(first, *other), expected=1))
    cars, d, w = plan()
    assert (cars, d, w) == (free, duration, 1.0)


def test_the_dispatchers_planner_asks_with_the_waits_and_costs_the_chosen_stretches(knowledge: KnowledgeCore) -> None:
    t = [0.0]
    svc = ResourceService(shared_places([knowledge.ondemand(r) for r in knowledge.robots()]), clock=lambda: t[0])
    core = PlannerCore(ondemand=knowledge.ondemand, lookup=knowledge.describe)
    asked: list[PlanRequest] = []

    def plan(req: PlanRequest) -> PlanReply:
        asked.append(req)
        return core.plan(req)

    checked = planning_with_waits(plan, svc)

    def planned(r: PlanRequest) -> PlanReply:
        return checked(r).reply

    req = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor1_2_1", start="corridor1_1_1")
    free = planned(req)
    assert asked[-1].waits == () and free.wait == 0.0
    (car,) = _cars(free.behaviors)
    svc.reserve(ReserveRequest(robot="nrlab04_1", resources=(car,), expected=300))
    detour = planned(req)
    assert dict[str, float](asked[-1].waits)[car] == 300.0  # the held car's wait went to the planner
    assert _cars(detour.behaviors) != [car] and detour.duration == core.plan(req).duration  # nothing to wait for
    # every car held: the planner waits for the one free soonest, and the cost has that wait
    others = sorted(p for p in svc.shared if p.startswith("elevator") and p != car)
    svc.reserve(ReserveRequest(robot="nrlab02_1", resources=tuple(others), expected=40))
    waits = planned(req)
    assert _cars(waits.behaviors)[0] in others and waits.wait == 40.0
    assert waits.duration == pytest.approx(core.plan(dataclasses.replace(req, waits=svc.waits())).duration + 40.0)
    # a request that brings its own waits keeps them
    planned(dataclasses.replace(req, waits=((car, 1.0),)))
    assert asked[-1].waits == ((car, 1.0),)


def test_a_plan_holds_while_the_places_that_matter_to_it_are_as_they_were(knowledge: KnowledgeCore) -> None:
    t = [0.0]
    svc = ResourceService(shared_places([knowledge.ondemand(r) for r in knowledge.robots()]), clock=lambda: t[0])
    core = PlannerCore(ondemand=knowledge.ondemand, lookup=knowledge.describe)
    checked = planning_with_waits(core.plan, svc)
    req = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor1_2_1", start="corridor1_1_1")
    free = checked(req)
    (car,) = _cars(free.reply.behaviors)
    others = sorted(p for p in svc.shared if p.startswith("elevator") and p != car)
    svc.reserve(ReserveRequest(robot="nrlab02_1", resources=(others[0],), expected=30))
    assert free.holds()  # a car off its route got busy: the route it took is still the best
    svc.reserve(ReserveRequest(robot="nrlab04_1", resources=(car,), expected=300))
    assert not free.holds()  # its own car is held now: its cost has changed
    detour = checked(req)
    assert _cars(detour.reply.behaviors) != [car]
    t[0] = 50.0
    assert detour.holds()  # time passing alone changes nothing
    svc.reserve(ReserveRequest(robot="r7", resources=(car,), expected=5))
    assert detour.holds()  # the car it avoided has one more robot waiting: it is still the dearer way
    svc.release(ReleaseRequest(robot="nrlab04_1"))
    assert not detour.holds()  # the car it avoided comes free in 5 s, not 250: the detour may no longer be the best
    own = checked(dataclasses.replace(req, waits=((car, 1.0),)))
    off = [p for p in svc.shared if p not in _cars(own.reply.behaviors) and p != others[0]]
    svc.reserve(ReserveRequest(robot="nrlab04_1", resources=(off[0],), expected=30))
    assert own.holds()  # a request with its own waits depends only on its route
    svc.reserve(ReserveRequest(robot="kirobot2", resources=tuple(_cars(own.reply.behaviors)), expected=30))
    assert not own.holds()
