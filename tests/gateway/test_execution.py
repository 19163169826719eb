"""Closed-loop execution over the real knowledge and planner cores, in-process (no bus)."""

from __future__ import annotations

import threading
from typing import Any

from schemas import PlanRequest, PlanStatus, TaskKind
from schemas.robot import TaskEventKind, TaskOutcome, WorldEvent, WorldEventKind
from services.robot_gateway.sim.robot import SimConfig
from tests.gateway.fixtures import block, paper_site

DELIVERY = PlanRequest(robot="nrlab04_1", task=TaskKind.DELIVERY, stuff="stuff1", goal="road17", pickup="corridor32")


def _moves(behaviors: Any) -> list[tuple[str, str]]:
    return [(b[2], b[3]) for b in behaviors if b[0].startswith(("goto", "move_floor"))]


def test_road3_blocked_during_the_delivery_is_passed_by_another_route() -> None:
    site = paper_site(placements={"nrlab04_1": "corridor32"}, events=[block("road3", at=200.0)])
    first = site.plan(DELIVERY)
    assert ("road2", "road3") in _moves(first.behaviors)  # the route the robot sets out on uses road3
    assert not site.fleet.world.blocked("road3", 0.0)  # nobody knows yet: the boxes come at 200 s
    result = site.executive("nrlab04_1").run(DELIVERY, "t1")
    assert result.outcome is TaskOutcome.SUCCEEDED, result.reason
    assert result.place == "road17" and result.replans == 1 and result.failures == (("blocked", "road3"),)
    moves = _moves(result.behaviors_done)
    assert all("road3" not in m for m in moves)
    assert moves[moves.index(("road1", "road2")) + 1][0] == "road2"  # re-planned from road2, as the paper
    assert moves[-1][1] == "road17"
    # the map learnt the boxes, and the re-plan was made from the robot's place
    assert next(p for p in site.kc.ondemand("nrlab04_1").places if p.name == "road3").blocked
    replans = [e for e in site.events if e.kind is TaskEventKind.REPLANNING]
    assert [e.subject for e in replans] == ["road2"]
    planned = [e for e in site.events if e.kind is TaskEventKind.PLANNED]
    assert [e.status for e in planned] == ["solved_optimal", "solved_optimal"]
    assert result.lost_time > 0 and result.sim_duration > result.planned_duration
    final = site.events[-1]
    assert final.final and final.kind is TaskEventKind.FINISHED and final.result == result
    assert [e.seq for e in site.events] == list(range(1, len(site.events) + 1))
    # after every behavior the map was told where the robot is
    located = [e for e in site.events if e.kind is TaskEventKind.MAP_UPDATED and "robot_located" in e.reason]
    assert len(located) >= len(result.behaviors_done)
    assert any("place_blocked road3" in e.reason for e in site.events if e.kind is TaskEventKind.MAP_UPDATED)


def test_when_every_route_is_cut_the_delivery_ends_with_the_reason() -> None:
    site = paper_site(placements={"nrlab04_1": "corridor32"},
                      events=[block("road7", at=300.0), block("road16", at=300.0), block("sidewalk11", at=300.0)])
    result = site.executive("nrlab04_1").run(DELIVERY, "t2")
    assert result.outcome is TaskOutcome.NO_PLAN
    assert result.reason.startswith("unsolvable (after 3 re-plans): no route from ")
    assert "to road17 for nrlab04_1" in result.reason
    assert {s for _r, s in result.failures} == {"road7", "road16", "sidewalk11"}
    assert result.place not in ("road17", "road7", "road16")
    last = [e for e in site.events if e.kind is TaskEventKind.PLANNED][-1]
    assert last.status == PlanStatus.UNSOLVABLE.value and "road7 is blocked" in last.reason + result.reason


def test_a_closed_hinged_door_is_reported_and_avoided() -> None:
    req = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="room124", start="corridor17")
    site = paper_site(placements={"kirobot1": "corridor17"})
    first = site.plan(req)
    doorways = [b[4] for b in first.behaviors if b[0] == "goto_place_through_doorway"]
    assert doorways, first.behaviors
    door = next(d.name for d in site.fleet.world.site.doors.values() if d.doorway == doorways[0])
    site.fleet.world.apply(WorldEvent(kind=WorldEventKind.DOOR_CLOSED, subject=door))
    result = site.executive("kirobot1").run(req, "t3")
    assert result.failures[0] == ("door_closed", door)
    door_info = next(o for o in site.kc.ondemand("kirobot1").objects if o.name == door)
    assert door_info.state == "closed"  # what the robot saw went to the map
    assert result.outcome in (TaskOutcome.SUCCEEDED, TaskOutcome.NO_PLAN)
    if result.outcome is TaskOutcome.NO_PLAN:
        assert f"{doorways[0]}" in result.reason
    else:
        assert result.place == "room124" and doorways[0] not in [b[4] for b in result.behaviors_done if len(b) > 4]


def test_automatic_door_outside_its_hours_stops_the_robot() -> None:
    # doorway121's automatic door opens 7-22 h; at 21:59:49 the robot reaches it after 22:00
    req = PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal="sidewalk1", start="corridor17")
    site = paper_site(placements={"nrlab04_1": "corridor17"}, start_hour=21.997)
    result = site.executive("nrlab04_1").run(req, "t4")
    assert ("door_closed", "automaticdoor121") in result.failures
    assert result.outcome in (TaskOutcome.SUCCEEDED, TaskOutcome.NO_PLAN)
    assert all(b[-1] != "doorway121" for b in result.behaviors_done)


def test_elevator_without_radio_strands_the_wireless_robot_but_not_the_button_pusher() -> None:
    lost = WorldEvent(kind=WorldEventKind.ELEVATOR_COMM_LOST, subject="elevator2", at=0.0)
    req = PlanRequest(robot="nrlab02_1", task=TaskKind.GUIDANCE, goal="corridor11", start="room311")
    site = paper_site(events=[lost])
    result = site.executive("nrlab02_1").run(req, "t5")
    assert result.failures == (("elevator_unreachable", "elevator2"),)
    assert result.outcome is TaskOutcome.NO_PLAN and "elevator2" in result.reason
    assert result.place in ("corridor35", "corridor37", "corridor31", "corridor39")  # backed out on floor 3
    # kirobot1 has a manipulator: it pushes the buttons, the radio does not matter
    k = site.executive("kirobot1").run(PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor32"), "t6")
    assert k.outcome is TaskOutcome.SUCCEEDED and k.place == "corridor32" and not k.failures


def test_seeded_elevator_losses_are_retried_and_deterministic() -> None:
    req = PlanRequest(robot="nrlab02_1", task=TaskKind.GUIDANCE, goal="corridor11", start="room311")
    runs = []
    for _ in range(2):
        site = paper_site(seed=3, config=SimConfig(elevator_loss=0.5))
        runs.append(site.executive("nrlab02_1").run(req, "t7"))
    assert runs[0] == runs[1]  # same seed, same run
    other = paper_site(seed=4, config=SimConfig(elevator_loss=0.5)).executive("nrlab02_1").run(req, "t7")
    assert (other.sim_duration, other.failures) != (runs[0].sim_duration, runs[0].failures) or other == runs[0]


def test_cancel_stops_the_robot_mid_action() -> None:
    moving = threading.Event()
    release = threading.Event()

    def pace(_dt: float) -> None:  # the first simulated step parks until the test has cancelled
        if not moving.is_set():
            moving.set()
            release.wait(10)

    site = paper_site(placements={"nrlab04_1": "corridor32"}, config=SimConfig(pace=pace))
    runner = site.runner()
    reply = runner.start(DELIVERY)
    assert reply.accepted and reply.task_id == "nrlab04_1-1"
    assert not runner.start(DELIVERY).accepted  # one task per robot at a time
    assert moving.wait(10)
    from schemas.robot import CancelRequest

    assert runner.cancel(CancelRequest(robot="nrlab04_1", task_id="other")).accepted is False
    assert runner.cancel(CancelRequest(robot="nrlab04_1")).accepted
    release.set()
    result = runner.wait("nrlab04_1", 30)
    assert result is not None and result.outcome is TaskOutcome.CANCELLED
    assert len(result.behaviors_done) <= 1
    assert site.events[-1].final and site.events[-1].status == "cancelled"
    after = [e for e in site.events if e.kind is TaskEventKind.MAP_UPDATED]
    assert after and "robot_located" in after[-1].reason
    assert runner.start(DELIVERY).accepted  # the robot is free again
    runner.wait("nrlab04_1", 60)



def test_the_robot_state_after_each_action_names_the_place_it_reached() -> None:
    # A state put during a move names the place the robot left; a page that heard the map's
    # "located" before such a late state showed the old place. The state after each action says
    # where the robot is, so the gateway's last word on a guidance is its goal.
    site = paper_site(placements={"nrlab04_1": "corridor32"})
    states: list[Any] = []
    ex = site.executive("nrlab04_1", on_state=states.append)
    result = ex.run(PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal="corridor34"), "t-state")
    assert result.outcome is TaskOutcome.SUCCEEDED, result.reason
    moves = [e.args[-1] for e in site.events if e.kind is TaskEventKind.ACTION_DONE]
    assert moves == ["corridor313", "corridor34"]  # the guidance ends with a move
    assert states[-1].place == "corridor34" == result.place
    assert set(moves) <= {s.place for s in states}
