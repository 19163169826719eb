"""Stairs mean something: only robots with tosm:canClimbStairs may use them, at a cost of their
3-D length at half speed; for every other robot a stair is a restriction with its reason."""

from __future__ import annotations

import dataclasses

import pytest

from schemas.messages import PlaceInfo, PlanRequest, PlanStatus, TaskKind
from services.planner.core import PlannerCore
from services.planner.model import STAIR_SLOWDOWN
from tests.planner.planner_worlds import mini

# a stair from c13 (floor 1, z 0) up to c21 (floor 2, z 4), 3 m to the east of both
STAIR = PlaceInfo(name="st1", classes=("Stair",), is_leaf=True, inside=("building1",), x=23.0, y=0.0, z=2.0,
                  floor=1)


def _with_stair(climbs: bool, blocked_elevator: bool = False) -> PlannerCore:
    db = mini(blocked=("ev1",) if blocked_elevator else ())
    places = tuple(dataclasses.replace(p, z=4.0) if p.floor == 2 else p for p in db.places) + (STAIR,)
    db = dataclasses.replace(db, places=places, can_climb_stairs=climbs,
                             can_working_at=tuple(sorted((*db.can_working_at, "st1"))),
                             connections=tuple(sorted((*db.connections, ("c13", "st1"), ("c21", "st1")))))
    return PlannerCore(ondemand=lambda _r, _a: db)


def test_a_wheeled_robot_never_takes_the_stairs_and_is_told_why() -> None:
    req = PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="c22")
    r = _with_stair(climbs=False).plan(req)
    assert r.status is PlanStatus.SOLVED_OPTIMAL and not any("st1" in b for b in r.behaviors)
    assert any(b[0] == "move_floor_using_elevator" for b in r.behaviors)
    r = _with_stair(climbs=False, blocked_elevator=True).plan(dataclasses.replace(req, blocked=("ev1",)))
    assert r.status is PlanStatus.UNSOLVABLE
    assert "st1 is a stair and bot1 cannot climb stairs (tosm:canClimbStairs)" in r.reason


def test_a_climbing_robot_takes_the_stairs_at_their_3d_length_at_half_speed() -> None:
    req = PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, start="c13", goal="c21")
    r = _with_stair(climbs=True).plan(req)
    assert r.status is PlanStatus.SOLVED_OPTIMAL and r.pddl_valid
    assert r.behaviors == (("goto_place", "bot1", "c13", "st1"), ("goto_place", "bot1", "st1", "c21"))
    leg = (3.0 ** 2 + 2.0 ** 2) ** 0.5 * STAIR_SLOWDOWN  # each end: 3 m east-west, 2 m up (velocity 1)
    assert r.duration == pytest.approx(2 * round(leg, 4))
    assert r.duration > 2 * (3.0 ** 2 + 2.0 ** 2) ** 0.5  # dearer than walking the same length


def test_the_knowledge_service_says_which_robots_can_climb_stairs() -> None:
    from services.knowledge.core import KnowledgeCore
    from services.knowledge.sites import resolve_site

    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    assert kc.ondemand("kirobot1").can_climb_stairs is False
    kc.sparql_update("PREFIX tosm: <https://w3id.org/tosmnav/tosm#> INSERT DATA { tosm:kirobot1 tosm:canClimbStairs true }")
    assert kc.ondemand("kirobot1").can_climb_stairs is True
