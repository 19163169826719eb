"""A failed run's reason names what happened to it: the re-plan's request says what the robot met
(a place found blocked, a door found closed, an elevator whose radio is lost), the planner's reason
carries it, and the reliability bench counts a no-plan as explained only when it names the cause."""

from __future__ import annotations

from functools import cache

from bench.bench_reliability import names_the_cause
from schemas import PlanRequest, PlanStatus, TaskKind
from schemas.robot import WorldEvent, WorldEventKind
from services.domain.replan import Failure, FailureKind, apply_failure
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.core import PlannerCore
from services.planner.model import build_model
from services.planner.tasks import region_nodes


@cache
def _kc() -> KnowledgeCore:
    return KnowledgeCore(resolve_site("paper").turtle, site_name="paper")


def _replan(failure: Failure, current: str) -> tuple[PlanRequest, str]:
    kc = _kc()
    req = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, start="corridor32", goal="corridor11")
    nxt = apply_failure(kc.ondemand("kirobot1"), req, current, failure, region_nodes=region_nodes)
    reply = PlannerCore(ondemand=kc.ondemand, lookup=kc.describe).plan(nxt)
    return nxt, reply.reason if reply.status is PlanStatus.UNSOLVABLE else ""


def test_an_elevator_that_lost_its_radio_is_named_as_such_not_as_blocked() -> None:
    nxt, reason = _replan(Failure(kind=FailureKind.ELEVATOR_UNAVAILABLE, subject="elevator2"), "corridor35")
    assert dict(nxt.blocked_why)["elevator2"].endswith("(its radio link is lost)")
    assert "elevator2 did not answer the robot's calls (its radio link is lost)" in reason
    assert "elevator2 is blocked" not in reason


def test_a_place_found_blocked_is_named_with_what_the_robot_saw() -> None:
    # seen from afar (not next to it): the place is avoided, and the reason says it was found so
    _nxt, reason = _replan(Failure(kind=FailureKind.BLOCKED, subject="corridor35"), "corridor31")
    assert "corridor35 was found blocked on the way" in reason, reason
    # seen from the place next to it: only that way in is cut, and the reason names both places
    nxt, reason = _replan(Failure(kind=FailureKind.BLOCKED, subject="corridor35"), "corridor39")
    assert nxt.cut == (("corridor35", "corridor39"),)
    assert "the way between corridor35 and corridor39 is cut" in reason, reason


def test_the_bench_counts_only_reasons_that_name_the_injected_cause() -> None:
    model = build_model(_kc().ondemand("nrlab04_1"), PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE))
    blocked = [WorldEvent(kind=WorldEventKind.PLACE_BLOCKED, subject="road3", at=1.0, source="t")]
    assert names_the_cause("no route from road2 to road17 for nrlab04_1: road3 is blocked", blocked, (), model)
    assert not names_the_cause("no route ...: doorway120's door hingeddoor120 is closed", blocked, (), model)
    lost = [WorldEvent(kind=WorldEventKind.ELEVATOR_COMM_LOST, subject="elevator2", at=1.0, source="t")]
    assert not names_the_cause("no route ...: elevator2 is blocked", lost, (), model)
    assert names_the_cause("no route ...: elevator2 did not answer the robot's calls (its radio link is lost)",
                           lost, (), model)
    door = [WorldEvent(kind=WorldEventKind.DOOR_CLOSED, subject="hingeddoor102", at=1.0, source="t")]
    doorway = next(d for d, objs in model.doors.items() if any(o.name == "hingeddoor102" for o in objs))
    assert names_the_cause(f"no route ...: the door hingeddoor102 in {doorway} was found closed", door, (), model)
