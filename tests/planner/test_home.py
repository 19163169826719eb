"""return_home goes back to `home` (the original start), also after a re-plan from elsewhere."""

from __future__ import annotations

import itertools

from schemas import PlanRequest, PlanStatus, TaskKind
from services.planner.core import PlannerCore
from tests.planner.planner_worlds import mini


def _core() -> PlannerCore:
    db = mini()
    return PlannerCore(ondemand=lambda _r, _a: db)


def _last_place(behaviors: tuple[tuple[str, ...], ...]) -> str:
    moves = [b for b in behaviors if b[0].startswith(("goto_place", "move_floor"))]
    return moves[-1][3]


def test_surveillance_returns_to_home_not_to_the_replan_start() -> None:
    r = _core().plan(PlanRequest(robot="bot1", task=TaskKind.SURVEILLANCE, places=("room14",), start="c13",
                                 home="c11", return_home=True))
    assert r.status is PlanStatus.SOLVED_OPTIMAL and r.pddl_valid
    assert r.behaviors[-1][0] != "inspect_place" and _last_place(r.behaviors) == "c11"


def test_patrol_open_path_to_home_is_optimal_against_brute_force() -> None:
    core = _core()
    places = ("r01", "r12", "r20", "r22")
    r = core.plan(PlanRequest(robot="bot1", task=TaskKind.PATROL, places=places, start="r00", home="r02",
                              return_home=True))
    assert r.status is PlanStatus.SOLVED_OPTIMAL and r.pddl_valid, r.reason
    assert _last_place(r.behaviors) == "r02"

    def cost(a: str, b: str) -> float:
        g = core.plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, start=a, goal=b))
        return g.duration

    check = 2.0 * len(places)
    best = min(sum(cost(a, b) for a, b in zip(("r00", *perm), (*perm, "r02"), strict=True))
               for perm in itertools.permutations(places))
    assert abs(r.duration - (best + check)) < 1e-6


def test_a_replan_keeps_the_original_home() -> None:
    from services.domain.replan import Failure, FailureKind, apply_failure
    from services.planner.tasks import region_nodes

    db = mini()
    req = PlanRequest(robot="bot1", task=TaskKind.SURVEILLANCE, places=("r12", "r22"), start="r00", return_home=True)
    nxt = apply_failure(db, req, "r11", Failure(FailureKind.BLOCKED, "r12"), done=(), region_nodes=region_nodes)
    assert nxt.start == "r11" and nxt.home == "r00"
    r = PlannerCore(ondemand=lambda _r, _a: db).plan(nxt)
    assert r.status is PlanStatus.SOLVED_OPTIMAL and _last_place(r.behaviors) == "r00"


def test_a_replan_after_the_pickup_does_not_get_the_stuff_again() -> None:
    from services.domain.replan import Failure, FailureKind, apply_failure
    from services.planner.tasks import region_nodes

    db = mini()
    core = PlannerCore(ondemand=lambda _r, _a: db)
    req = PlanRequest(robot="bot1", task=TaskKind.DELIVERY, stuff="cup1", pickup="r00", goal="r22", start="r00")
    first = core.plan(req)
    assert [b[0] for b in first.behaviors].count("get_stuff") == 1
    nxt = apply_failure(db, req, "r01", Failure(FailureKind.BLOCKED, "r02"), done=first.behaviors[:2],
                        region_nodes=region_nodes)
    assert nxt.carrying and nxt.pickup is None
    again = core.plan(nxt)
    assert again.status is PlanStatus.SOLVED_OPTIMAL and again.pddl_valid, again.reason
    assert [b[0] for b in again.behaviors].count("get_stuff") == 0 and again.behaviors[-1][0] == "give_stuff"


def test_a_replan_after_every_place_was_checked_goes_home() -> None:
    """A patrol that fails on its way home, every place checked, re-plans the way home (a patrol
    of no places would be refused: "a patrol task needs a region or places")."""
    from services.domain.replan import Failure, FailureKind, apply_failure

    core = _core()
    req = PlanRequest(robot="bot1", task=TaskKind.PATROL, places=("r01", "r12"), start="r00", return_home=True)
    first = core.plan(req)
    assert first.status is PlanStatus.SOLVED_OPTIMAL, first.reason
    checks = tuple(b for b in first.behaviors if b[0] == "check")
    assert {b[2] for b in checks} == {"r01", "r12"}
    nxt = apply_failure(mini(), req, "r12", Failure(kind=FailureKind.BLOCKED, subject="r02"), checks,
                        region_nodes=lambda _db, _req, _region: ())
    assert nxt.task is TaskKind.GUIDANCE and nxt.goal == "r00" and nxt.start == "r12" and not nxt.return_home
    home = core.plan(nxt)
    assert home.status is PlanStatus.SOLVED_OPTIMAL, home.reason
    assert _last_place(home.behaviors) == "r00"
    partly = apply_failure(mini(), req, checks[0][2], Failure(kind=FailureKind.BLOCKED, subject="r02"), checks[:1],
                           region_nodes=lambda _db, _req, _region: ())
    assert partly.task is TaskKind.PATROL and partly.return_home
    assert partly.places == tuple({"r01", "r12"} - {checks[0][2]})
