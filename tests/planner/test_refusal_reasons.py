"""No-route reasons name the cut that matters: the restrictions whose lifting opens a way, not
every restriction that borders the places the robot can reach."""

from __future__ import annotations

from schemas.messages import PlanRequest, PlanStatus, TaskKind
from services.planner.core import PlannerCore
from tests.planner.planner_worlds import mini


def _plan(**kw: object) -> str:
    assigned_at = kw.pop("assigned_at", 10.0)
    db = mini(assigned_at=assigned_at)  # type: ignore[arg-type]
    req = PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, **kw)  # type: ignore[arg-type]
    reply = PlannerCore(ondemand=lambda _r, _a: db).plan(req)
    assert reply.status is PlanStatus.UNSOLVABLE, reply
    return reply.reason


def test_one_obstacle_is_named_alone_and_dead_ends_are_not_mentioned() -> None:
    # c11 -> r22: out through the lobby (c11 - dw_lobby - r00) or through ev1's outdoor door; with
    # r20 blocked at 10 h only the lobby is left, and blocking r00 behind it closes that way too
    reason = _plan(goal="r22", blocked=("r20", "r00"))
    assert reason.startswith("no route from c11 to r22 for bot1: lifting any one of these would open a way: ")
    assert "r00 is blocked" in reason and "r20 is blocked" in reason
    # doorway16 (too narrow) and ev2 (cannot be opened) border c11's side but lead nowhere near r22
    assert "doorway16" not in reason and "ev2" not in reason


def test_two_obstacles_in_a_row_are_named_as_the_fewest_on_one_way() -> None:
    # every way out of c11 to r22 now crosses two blocked places: r00 then r10 (lobby side), r20 then
    # r21 (elevator side)
    reason = _plan(goal="r22", blocked=("r00", "r01", "r10", "r20", "r21"))
    assert "every way is closed by at least 2 obstacles; the fewest, on one way: " in reason
    named = reason.split("on one way: ", 1)[1].split("; ")
    assert len(named) == 2 and all(n.endswith("is blocked") for n in named)


def test_only_the_obstacles_between_the_two_sides_are_named() -> None:
    # from r00, with r01 and r22 also blocked: lifting r01 or r22 alone opens nothing towards r21
    assert _plan(goal="r21", start="r00", blocked=("r11", "r20", "r22", "r01")) == (
        "no route from r00 to r21 for bot1: lifting any one of these would open a way: r11 is blocked; "
        "r20 is blocked")


def test_a_restricted_goal_says_why() -> None:
    assert _plan(goal="r21", blocked=("r21",)) == "goal r21 is blocked"
