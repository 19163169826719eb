"""One robot at a time: the simulator refuses a second robot in a car, a narrow doorway or a
single-robot place; the executive reserves before entering, waits in free space with the reason,
re-plans when a wait times out, and without reservations moves as before."""

from __future__ import annotations

import threading
import time
from typing import Any

from schemas import PlanRequest, TaskKind
from schemas.fleet import ReserveRequest, ReserveStatus
from schemas.messages import ActionStep
from schemas.robot import ActionStatus, EventStatus, FailureReason, TaskEventKind, TaskOutcome
from services.dispatcher.sharing import ResourceService
from services.domain.shared import shared_places
from services.robot_gateway.sim.robot import SimConfig
from services.robot_gateway.sim.world import Exclusive
from tests.dispatcher.test_sharing import SINGLE
from tests.gateway.fixtures import paper_site, paper_turtle
from tests.gateway.local_reservations import LocalReservations


def _go(site, robot: str, *args: str, name: str = "move_to"):
    return site.fleet.drivers[robot].execute(ActionStep(name=name, args=args))


def test_the_simulator_refuses_a_second_robot_in_a_car_a_narrow_doorway_and_a_single_robot_place() -> None:
    site = paper_site(exclusive=Exclusive.REFUSE, turtle=paper_turtle() + SINGLE,
                      placements={"kirobot1": "corridor12", "nrlab02_1": "corridor12", "nrlab04_1": "road4",
                                  "smartcookie1": "road5"})
    shared = site.fleet.world.site.shared
    assert {"elevator1", "doorway101", "crosswalk5"} <= set(shared)
    assert _go(site, "kirobot1", "doorway101").status is ActionStatus.SUCCESS
    res = _go(site, "nrlab02_1", "doorway101")
    assert res.status is ActionStatus.FAILED and res.reason is FailureReason.OCCUPIED
    assert res.subject == "doorway101" and "kirobot1 is in doorway101" in res.message
    assert site.fleet.drivers["nrlab02_1"].state().place == "corridor12"  # it did not move
    assert _go(site, "kirobot1", "elevator1", name="enter_elevator").status is ActionStatus.SUCCESS
    assert site.fleet.world.occupants("doorway101") == () and site.fleet.world.occupants("elevator1") == ("kirobot1",)
    assert _go(site, "nrlab02_1", "doorway101").status is ActionStatus.SUCCESS  # free once kirobot1 left it
    res = _go(site, "nrlab02_1", "elevator1", name="enter_elevator")
    assert res.reason is FailureReason.OCCUPIED and "kirobot1 is in elevator1" in res.message
    assert _go(site, "nrlab04_1", "crosswalk5").status is ActionStatus.SUCCESS
    res = _go(site, "smartcookie1", "crosswalk5")
    assert res.reason is FailureReason.OCCUPIED and "single-robot" in res.message
    assert _go(site, "nrlab04_1", "road4").status is ActionStatus.SUCCESS  # it leaves the crosswalk
    assert _go(site, "smartcookie1", "crosswalk5").status is ActionStatus.SUCCESS
    assert site.fleet.world.violations == []


def test_a_robot_taken_out_of_the_building_leaves_its_place_and_occupies_none_after() -> None:
    """A dead robot carried away (the fleet run's killed robot): its doorway is free at once for
    another, and its driver, still running until it is stopped, enters nothing any more."""
    site = paper_site(exclusive=Exclusive.REFUSE, placements={"kirobot1": "corridor12", "nrlab02_1": "corridor12"})
    world = site.fleet.world
    assert _go(site, "kirobot1", "doorway101").status is ActionStatus.SUCCESS
    assert world.occupants("doorway101") == ("kirobot1",)
    world.remove("kirobot1")
    assert world.occupants("doorway101") == ()
    assert _go(site, "kirobot1", "elevator1", name="enter_elevator").status is ActionStatus.SUCCESS
    assert world.occupants("elevator1") == ()  # its late move occupies nothing
    assert _go(site, "nrlab02_1", "doorway101").status is ActionStatus.SUCCESS
    assert world.occupants("doorway101") == ("nrlab02_1",)


def test_counting_mode_lets_robots_in_and_counts_each_violation() -> None:
    site = paper_site(exclusive=Exclusive.COUNT, placements={"kirobot1": "corridor12", "nrlab02_1": "corridor12"})
    assert _go(site, "kirobot1", "doorway101").status is ActionStatus.SUCCESS
    assert _go(site, "nrlab02_1", "doorway101").status is ActionStatus.SUCCESS
    v = site.fleet.world.violations
    assert [(x.place, x.robot, x.holder) for x in v] == [("doorway101", "nrlab02_1", "kirobot1")]


def _reservations(site) -> tuple[LocalReservations, ResourceService]:
    t0 = time.monotonic()
    svc = ResourceService(shared_places([site.kc.ondemand(r) for r in site.kc.robots()]),
                          clock=lambda: round((time.monotonic() - t0) * 100.0, 3))
    return LocalReservations(svc), svc


UP = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="room311")


def test_a_robot_waits_in_free_space_for_a_held_car_is_told_why_and_goes_when_it_is_free() -> None:
    site = paper_site(exclusive=Exclusive.REFUSE)
    local, svc = _reservations(site)
    plan = site.plan(dataclass_start(UP, site))
    lift = next(b for b in plan.behaviors if b[0] == "move_floor_using_elevator")
    held, _ = svc.reserve(ReserveRequest(robot="visitor", resources=(lift[6],), expected=120.0))
    assert held.status is ReserveStatus.GRANTED
    waiting = threading.Event()

    def emit(e):
        site.events.append(e)
        if e.kind is TaskEventKind.WAITING:
            waiting.set()

    ex = site.executive("kirobot1", reservations=local)
    ex.emit = emit
    out: list = []
    th = threading.Thread(target=lambda: out.append(ex.run(UP, "t1")))
    th.start()
    assert waiting.wait(30.0)
    w = next(e for e in site.events if e.kind is TaskEventKind.WAITING)
    assert f"{lift[6]} held by visitor since" in w.reason and "waiting in free space" in w.reason
    where = site.fleet.drivers["kirobot1"].state().place
    assert where not in site.fleet.world.site.shared  # it waits outside every shared place
    local.release("visitor")
    th.join(60.0)
    res = out[0]
    assert res.outcome is TaskOutcome.SUCCEEDED, res
    kinds = [e.kind for e in site.events]
    assert TaskEventKind.RESERVED in kinds and TaskEventKind.RELEASED in kinds
    assert svc.table.holds == {} and svc.stats.unexplained == 0  # everything given back
    assert site.fleet.world.violations == []


def dataclass_start(req: PlanRequest, site) -> PlanRequest:
    import dataclasses

    return dataclasses.replace(req, start=site.fleet.drivers[req.robot].state().place)


def test_a_wait_past_its_timeout_re_plans_with_the_expected_wait_and_with_no_other_way_waits_again() -> None:
    """The re-plan sends the busy car's expected wait (PlanRequest.waits) instead of forbidding it:
    the planner weighs waiting against a detour; kirobot1 has no other car, so it asks again."""
    site = paper_site(exclusive=Exclusive.REFUSE)
    local, svc = _reservations(site)
    plan = site.plan(dataclass_start(UP, site))
    car = next(b for b in plan.behaviors if b[0] == "move_floor_using_elevator")[6]  # the only usable car
    svc.reserve(ReserveRequest(robot="visitor", resources=(car,), expected=10_000.0))
    asked: list[PlanRequest] = []

    def emit(e):
        site.events.append(e)
        if e.kind is TaskEventKind.REPLANNING:
            local.release("visitor")

    ex = site.executive("kirobot1", reservations=local, reservation_timeout=20.0)
    ex.emit = emit

    def planned(r: PlanRequest) -> Any:
        asked.append(r)
        return site.planner.plan(r)

    ex.plan = planned
    res = ex.run(UP, "t1")
    assert res.outcome is TaskOutcome.SUCCEEDED, res
    assert res.failures and res.failures[0][0] == "reservation_timeout"
    assert len(asked) == 2 and asked[0].waits == ()
    waits = dict(asked[1].waits)
    assert car not in asked[1].blocked and set(waits) == {car}
    assert 9_000.0 < waits[car] <= 10_000.0  # what the visitor's hold leaves: since + 10 000 s, asked ~20 s later
    re = [e for e in site.events if e.kind is TaskEventKind.REPLANNING]
    assert re[0].status is EventStatus.TIMED_OUT and f"about {waits[car]:.0f} s more to wait" in re[0].reason
    assert not any("asking for them again" in e.subject for e in site.events if e.kind is TaskEventKind.PLANNED)
    assert res.behaviors_done[-1][3] == "room311" and svc.table.holds == {}


def test_without_an_estimate_the_busy_places_are_avoided_and_with_no_other_way_asked_again() -> None:
    site = paper_site(exclusive=Exclusive.REFUSE)
    local, svc = _reservations(site)
    plan = site.plan(dataclass_start(UP, site))
    car = next(b for b in plan.behaviors if b[0] == "move_floor_using_elevator")[6]  # the only usable car
    svc.reserve(ReserveRequest(robot="visitor", resources=(car,), expected=0.0))  # past its release at once

    def emit(e):
        site.events.append(e)
        if e.kind is TaskEventKind.REPLANNING:  # the visitor leaves once the robot gave up waiting
            local.release("visitor")

    ex = site.executive("kirobot1", reservations=local, reservation_timeout=20.0)
    ex.emit = emit
    res = ex.run(UP, "t2")
    assert res.outcome is TaskOutcome.SUCCEEDED, res
    assert res.failures and res.failures[0][0] == "reservation_timeout" and car in res.failures[0][1]
    re = [e for e in site.events if e.kind is TaskEventKind.REPLANNING]
    assert re[0].status is EventStatus.TIMED_OUT and car in re[0].reason and "held by visitor" in re[0].reason
    timed = [e for e in site.events if e.kind is TaskEventKind.WAITING and e.status is EventStatus.TIMED_OUT]
    assert timed and "past its timeout" in timed[0].reason
    # without the car there is no plan: the robot asked for it again from where it waited
    assert any(e.kind is TaskEventKind.PLANNED and "asking for them again" in e.subject for e in site.events)
    assert res.behaviors_done[-1][3] == "room311" and svc.table.holds == {}


def test_two_robots_crossing_floors_at_once_share_the_car_without_a_refusal() -> None:
    paced = SimConfig(pace=lambda dt: time.sleep(dt / 400.0))
    site = paper_site(exclusive=Exclusive.REFUSE, config=paced)
    local, svc = _reservations(site)
    runner = site.runner(reservations=local)
    down = PlanRequest(robot="nrlab02_1", task=TaskKind.GUIDANCE, goal="corridor11")
    assert runner.start(UP).accepted and runner.start(down).accepted
    results = [runner.wait("kirobot1", 120), runner.wait("nrlab02_1", 120)]
    assert all(r is not None and r.outcome is TaskOutcome.SUCCEEDED for r in results), results
    assert site.fleet.world.violations == [] and svc.table.holds == {}
    assert svc.stats.granted >= 2 and svc.stats.unexplained == 0
    waits = [e for e in site.events if e.kind is TaskEventKind.WAITING]
    assert all("held by" in e.reason or "ahead" in e.reason for e in waits)


def test_without_reservations_a_robot_runs_as_before() -> None:
    a = paper_site().executive("kirobot1").run(UP, "solo")
    b = paper_site(exclusive=Exclusive.REFUSE).executive("kirobot1", reservations=None).run(UP, "solo")
    assert a.outcome is b.outcome is TaskOutcome.SUCCEEDED
    assert (a.sim_duration, a.behaviors_done) == (b.sim_duration, b.behaviors_done)


def test_two_robots_may_not_start_in_one_car() -> None:
    import pytest

    from services.robot_gateway.errors import ScenarioError

    with pytest.raises(ScenarioError, match="cannot start at elevator2: kirobot1 is in elevator2"):
        paper_site(exclusive=Exclusive.REFUSE, placements={"kirobot1": "elevator2", "nrlab02_1": "elevator2"})
