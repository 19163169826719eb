"""Behavior and action planning, re-planning, and the core's refusals, reasons and determinism."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from schemas.errors import ErrorCode, TosmError
from schemas.messages import OnDemandDatabase, PlanReply, PlanRequest, PlanStatus, SensorKind, TaskKind
from services.domain.replan import Execution, Failure, FailureKind, apply_failure, replan_until_done
from services.planner.behaviors import sensor_for
from services.planner.core import PlannerCore
from services.planner.tasks import region_nodes
from tests.planner.planner_worlds import mini


def core(**kw: object) -> PlannerCore:
    db = mini(**kw)  # type: ignore[arg-type]
    return PlannerCore(ondemand=lambda r, a: db, clock=lambda: 0.0)


def actions(reply: PlanReply, behavior: str) -> list[tuple[str, tuple[str, ...], str | None]]:
    (bp,) = [b for b in reply.plan if b.behavior[0] == behavior][:1]
    return [(a.name, a.args, a.sensor) for a in bp.actions]


def test_doorway_behavior_checks_the_glass_door_with_ultrasonic() -> None:
    r = core().plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="room14"))
    assert actions(r, "goto_place_through_doorway") == [
        ("move_to", ("doorway14",), None), ("check_door", ("automaticdoor14",), "ultrasonic"),
        ("move_to", ("room14",), None)]
    assert sensor_for(None, "glass") == "ultrasonic" and sensor_for(None, "steel") == "depth"
    assert sensor_for(None, "wood") is SensorKind.DEPTH
    assert sensor_for(SensorKind.ULTRASONIC, "wood") is SensorKind.ULTRASONIC


@pytest.mark.parametrize("manip", [False, True])
def test_elevator_behavior_expands_to_the_papers_actions(manip: bool) -> None:
    r = core(manipulator=manip).plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="c21"))
    names = [a for a, _, _ in actions(r, "move_floor_using_elevator")]
    call, select = ("push_button", "push_button") if manip else ("call_elevator", "select_floor")
    assert names == ["find_elevator", "wait_until_opened", call, "enter_elevator", select,
                     "wait_until_arrived", "leave_elevator"]
    sel = [a for a in [b for b in r.plan if b.behavior[0] == "move_floor_using_elevator"][0].actions][4]
    assert sel.args == ("ev1", "2")  # the floor of the target place


def test_navigation_parameters_follow_the_kind_of_the_goal_place() -> None:
    r = core().plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="r10"))
    speed = {a.args[0]: a.max_speed for b in r.plan for a in b.actions if a.name == "move_to"}
    inflation = {a.args[0]: a.inflation for b in r.plan for a in b.actions if a.name == "move_to"}
    road, doorway = speed["r00"], speed["dw_lobby"]
    assert road is not None and doorway is not None and speed["r10"] == road  # both roads
    assert doorway < road
    road_inf, doorway_inf = inflation["r00"], inflation["dw_lobby"]
    assert road_inf is not None and doorway_inf is not None and doorway_inf < road_inf


def test_inspect_and_check_expand() -> None:
    r = core().plan(PlanRequest(robot="bot1", task=TaskKind.SURVEILLANCE, places=("c12",)))
    assert [a for a, _, _ in actions(r, "inspect_place")] == ["rotate", "detect_people"]
    r = core().plan(PlanRequest(robot="bot1", task=TaskKind.PATROL, places=("c12",)))
    assert [a for a, _, _ in actions(r, "check")] == ["look"]


def test_refusals_and_unsolvable_reasons() -> None:
    c = core()
    cases = {
        PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="doorway14"): (PlanStatus.REFUSED, "is a doorway"),
        PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="nowhere"): (PlanStatus.REFUSED, "not a place"),
        PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="floor1"): (PlanStatus.REFUSED, "not a leaf"),
        PlanRequest(robot="bot1", task=TaskKind.GUIDANCE): (PlanStatus.REFUSED, "needs a goal"),
        PlanRequest(robot="bot1", task=TaskKind.DELIVERY, goal="c12"): (PlanStatus.REFUSED, "stuff"),
        PlanRequest(robot="bot1", task=TaskKind.PATROL): (PlanStatus.REFUSED, "region or places"),
        PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="room15"): (PlanStatus.UNSOLVABLE,
                                                                           "doorway15's door door15 is closed"),
        PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="room16"): (
            PlanStatus.UNSOLVABLE, "doorway16 is narrower (0.4 m) than bot1's footprint (0.5 m)"),
        PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="c12", backend="nope"): (PlanStatus.REFUSED,
                                                                                        "unknown planner back-end"),
    }
    for req, (status, text) in cases.items():
        r = c.plan(req)
        assert r.status is status and text in r.reason, (req, r.reason)
        assert not r.behaviors and not r.pddl_valid
    blocked = core(blocked=("r11",)).plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="r11"))
    assert blocked.status is PlanStatus.UNSOLVABLE and "goal r11 is blocked" in blocked.reason


def test_no_route_reason_names_what_cuts_the_robot_off() -> None:
    # at 23.0 the lobby is shut and with r20 blocked the freight elevator's outdoor door leads nowhere
    r = core(assigned_at=23.0, blocked=("r20",)).plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="r22"))
    assert r.status is PlanStatus.UNSOLVABLE
    assert r.reason.startswith("no route from c11 to r22 for bot1: ")
    assert "dw_lobby is outside its hours 7.0–22.0 at 23.0" in r.reason
    assert "r20 is blocked" in r.reason
    assert "ev2" not in r.reason  # the elevator bot1 cannot open does not lead towards r22


def test_ondemand_errors_become_replies() -> None:
    def unknown(robot: str, at: float | None) -> OnDemandDatabase:
        raise TosmError(f"no robot {robot}", ErrorCode.UNKNOWN_ROBOT)

    def broken(robot: str, at: float | None) -> OnDemandDatabase:
        raise TosmError("store unavailable", ErrorCode.UNAVAILABLE)

    req = PlanRequest(robot="ghost", task=TaskKind.GUIDANCE, goal="c12", request_id="q1")
    r = PlannerCore(ondemand=unknown, clock=lambda: 0.0).plan(req)
    assert r.status is PlanStatus.REFUSED and r.reason == "no robot ghost" and r.request_id == "q1"
    assert PlannerCore(ondemand=broken, clock=lambda: 0.0).plan(req).status is PlanStatus.ERROR


def test_replies_are_deterministic_except_timings() -> None:
    ticks = iter(range(1000))
    c = PlannerCore(ondemand=lambda r, a: mini(), clock=lambda: next(ticks) / 1000.0)
    req = PlanRequest(robot="bot1", task=TaskKind.PATROL, region="outdoor1", start="r00", return_home=True)
    a, b = c.plan(req), c.plan(req)
    assert set(a.timings_ms or {}) == {"query", "problem", "planning", "validation"}
    assert dataclasses.replace(a, timings_ms=None) == dataclasses.replace(b, timings_ms=None)
    assert a.revision == 7 and a.duration == pytest.approx(sum(p.duration for p in a.plan))


def test_emit_pddl_writes_domain_and_problem(tmp_path: Path) -> None:
    d, p = core().emit_pddl(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="c22"), tmp_path)
    assert d.name == "domain.pddl" and "(define (domain tosm-navigation)" in d.read_text()
    assert "(isLocatedAt bot1 c22)" in p.read_text() and "(:metric minimize (total-time))" in p.read_text()


def test_replan_cuts_the_connection_to_a_blocked_place_and_goes_around() -> None:
    db = mini()
    req = PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="r22")
    first = core().plan(req)
    assert ("goto_place", "bot1", "r00", "r01") in first.behaviors or ("goto_place", "bot1", "r00", "r10") in \
        first.behaviors
    nxt = apply_failure(db, req, "r00", Failure(kind=FailureKind.BLOCKED, subject="r01"),
                        done=first.behaviors[:1], region_nodes=region_nodes)
    assert nxt.start == "r00" and nxt.cut == (("r00", "r01"),)
    second = core().plan(nxt)
    assert second.status is PlanStatus.SOLVED_OPTIMAL
    assert all(not (b[0] == "goto_place" and {b[2], b[3]} == {"r00", "r01"}) for b in second.behaviors)
    door = apply_failure(db, req, "c12", Failure(kind=FailureKind.DOOR_CLOSED, subject="automaticdoor14"),
                         region_nodes=region_nodes)
    assert door.blocked == ("doorway14",)


def test_replan_loop_until_no_route_with_a_reason() -> None:
    """A world where the robot finds road after road blocked: it re-plans until none is left."""
    hidden = {"r10", "r01"}
    db = mini()

    def execute(reply: PlanReply) -> Execution:
        done: list[tuple[str, ...]] = []
        for b in reply.behaviors:
            if b[0].startswith("goto") and b[3] in hidden:
                return Execution(done=tuple(done), current=b[2], failure=Failure(kind=FailureKind.BLOCKED,
                                                                                 subject=b[3]))
            done.append(b)
        return Execution(done=tuple(done), current=reply.behaviors[-1][3] if reply.behaviors else "c11")

    c = core(assigned_at=10.0)
    res = replan_until_done(c.plan, lambda: db, PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="r11"),
                            execute, region_nodes=region_nodes)
    assert res.completed and len(res.replies) >= 2
    hidden |= {"r21", "r12"}  # now r11 is walled in
    res = replan_until_done(c.plan, lambda: db, PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="r11"),
                            execute, region_nodes=region_nodes)
    assert not res.completed and res.replies[-1].status is PlanStatus.UNSOLVABLE
    assert "no route from" in res.reason and "is cut" in res.reason


def test_a_region_patrol_continues_with_the_regions_usable_places_not_yet_checked() -> None:
    db = mini()
    req = PlanRequest(robot="bot1", task=TaskKind.PATROL, region="outdoor1", start="r00")
    first = core().plan(req)
    checks = [b[2] for b in first.behaviors if b[0] == "check"]
    assert sorted(checks) == [f"r{x}{y}" for x in range(3) for y in range(3)]
    cut_at = next(i for i, b in enumerate(first.behaviors) if b[0] == "check" and b[2] == checks[2])
    done = first.behaviors[:cut_at + 1]
    going = next(b for b in first.behaviors[cut_at + 1:] if b[0].startswith("goto"))
    nxt = apply_failure(db, req, going[2], Failure(kind=FailureKind.BLOCKED, subject=going[3]), done,
                        region_nodes=region_nodes)
    base = dataclasses.replace(req, start=nxt.start, blocked=nxt.blocked, cut=nxt.cut, home=nxt.home)
    assert set(nxt.places) == set(region_nodes(db, base, "outdoor1")) - set(checks[:3])
    assert not set(nxt.places) & set(checks[:3]) and nxt.region == "outdoor1"
    # a place the failure blocked (not merely cut off) is no planning node any more: not in the list
    blocked = apply_failure(db, req, "c11", Failure(kind=FailureKind.BLOCKED, subject="r11"), done,
                            region_nodes=region_nodes)
    assert "r11" in blocked.blocked and "r11" not in blocked.places
    assert core().plan(nxt).status in (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING)


def test_a_place_found_blocked_from_a_second_side_is_blocked_and_a_patrol_goes_on_without_it() -> None:
    db = mini()
    req = PlanRequest(robot="bot1", task=TaskKind.PATROL, region="outdoor1", start="r00", return_home=True)
    once = apply_failure(db, req, "r00", Failure(kind=FailureKind.BLOCKED, subject="r01"), region_nodes=region_nodes)
    assert once.cut == (("r00", "r01"),) and "r01" not in once.blocked  # the way from r00 only
    checked = (("check", "bot1", "r00"), ("check", "bot1", "r10"), ("check", "bot1", "r11"))
    twice = apply_failure(db, once, "r11", Failure(kind=FailureKind.BLOCKED, subject="r01"), checked,
                          region_nodes=region_nodes)
    assert "r01" in twice.blocked and "found blocked" in dict(twice.blocked_why)["r01"]
    assert "r01" not in twice.places and not {"r00", "r10", "r11"} & set(twice.places) and twice.places
    reply = core().plan(twice)
    assert reply.status in (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING)
    assert "r01" not in {b[2] for b in reply.behaviors if b[0] == "check"}
    # a guidance whose goal is found blocked from two sides: refused with the reason, not "no route"
    g = PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="r01", start="r00")
    g1 = apply_failure(db, g, "r00", Failure(kind=FailureKind.BLOCKED, subject="r01"), region_nodes=region_nodes)
    g2 = apply_failure(db, g1, "r11", Failure(kind=FailureKind.BLOCKED, subject="r01"), region_nodes=region_nodes)
    out = core().plan(g2)
    assert out.status is PlanStatus.UNSOLVABLE and "r01 is blocked" in out.reason
