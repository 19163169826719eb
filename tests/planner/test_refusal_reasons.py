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


def _paper_plan(**kw: object) -> str:
    from functools import cache

    from services.knowledge.core import KnowledgeCore
    from services.knowledge.sites import resolve_site

    @cache
    def core() -> KnowledgeCore:
        return KnowledgeCore(resolve_site("paper").turtle, site_name="paper")

    kc = core()
    req = PlanRequest(**kw)  # type: ignore[arg-type]
    reply = PlannerCore(ondemand=kc.ondemand, lookup=kc.describe).plan(req)
    assert reply.status is PlanStatus.REFUSED, reply
    return reply.reason


def test_a_place_outside_the_area_is_told_from_one_not_in_the_map() -> None:
    g = dict(robot="kirobot1", task=TaskKind.GUIDANCE, start="corridor32")
    assert _paper_plan(**g, goal="road17") == "goal road17 is a place outside kirobot1's working area"
    assert _paper_plan(**g, goal="coridor11").startswith("goal 'coridor11' is not in the map; did you mean corridor11 ")
    assert _paper_plan(**g, goal="stuff1") == "goal stuff1 is an object, not a place"
    assert _paper_plan(**g, goal="no such place") == "goal 'no such place' is not in the map"


def test_blocked_and_cut_entries_with_typos_are_refused_with_the_closest_name() -> None:
    g = dict(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal="road17")
    for typo in ("raod3", "road3 ", "Road3", "road3\x00"):
        reason = _paper_plan(**g, blocked=(typo,))
        assert reason.startswith(f"blocked/cut entry {typo!r} is not in the map") and "road3" in reason
    reason = _paper_plan(**g, cut=(("road2", "raod3"),))
    assert "did you mean road3" in reason


def test_a_surveillance_with_an_unreachable_place_inspects_the_others_and_says_why() -> None:
    db = mini()
    req = PlanRequest(robot="bot1", task=TaskKind.SURVEILLANCE, places=("c13", "r22", "room14"),
                      blocked=("r00", "r20"), return_home=True)
    reply = PlannerCore(ondemand=lambda _r, _a: db).plan(req)
    assert reply.status is PlanStatus.SOLVED_PARTIAL and reply.pddl_valid
    inspected = [b[1:] for b in reply.behaviors if b[0] == "inspect_place"]
    assert inspected == [("bot1", "c13"), ("bot1", "room14")]
    ((place, why),) = reply.skipped
    assert place == "r22" and why.startswith("no route from c13 to r22 for bot1: ") and "r00 is blocked" in why
    assert reply.reason.startswith("partial: 1 of the places cannot be reached and were skipped: r22")


def test_a_patrol_skips_what_it_cannot_reach_and_fails_only_when_nothing_is_left() -> None:
    db = mini()
    req = PlanRequest(robot="bot1", task=TaskKind.PATROL, places=("c12", "r22", "r21"), blocked=("r00", "r20"))
    reply = PlannerCore(ondemand=lambda _r, _a: db).plan(req)
    assert reply.status is PlanStatus.SOLVED_PARTIAL
    assert [b[2] for b in reply.behaviors if b[0] == "check"] == ["c12"]
    assert sorted(p for p, _ in reply.skipped) == ["r21", "r22"]
    alone = PlannerCore(ondemand=lambda _r, _a: db).plan(
        PlanRequest(robot="bot1", task=TaskKind.PATROL, places=("r22",), blocked=("r00", "r20")))
    assert alone.status is PlanStatus.UNSOLVABLE and "r00 is blocked" in alone.reason


def test_a_rule_derived_restriction_names_its_rule() -> None:
    from services.knowledge.core import KnowledgeCore
    from services.knowledge.sites import resolve_site

    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    assert dict(kc.ondemand("nrlab04_1").can_not_go_through_why) == {"doorway115": "Rule 6", "elevator1": "Rule 5"}
    reply = PlannerCore(ondemand=kc.ondemand, lookup=kc.describe).plan(
        PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal="road17", assigned_at=23.0))
    assert reply.status is PlanStatus.UNSOLVABLE
    assert "doorway121 is outside its hours 7.0–22.0 at 23.0 (Rule 3)" in reply.reason
    assert "nrlab04_1 cannot go through doorway115 (Rule 6)" in reply.reason
    assert "elevator1 cannot be opened by the robot (Rule 5)" in reply.reason
