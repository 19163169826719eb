"""Expected waits at shared places (PlanRequest.waits): a busy elevator is avoided when another is free."""

from __future__ import annotations

import dataclasses
import math
import random
from collections.abc import Callable

import pytest

from schemas import decode, encode
from schemas.messages import ObstacleKind, OnDemandDatabase, PlaceInfo, PlanRequest, PlanStatus, TaskKind
from services.planner.core import PlannerCore, Prepared
from services.planner.graph import BehaviorGraph
from services.planner.pddl import load_domain
from services.planner.synthetic import synthetic_db
from services.planner.waits import behavior_wait, check_waits, entered, plan_wait
from tests.planner.planner_worlds import mini


def two_elevators() -> OnDemandDatabase:
    """mini() with ev2 usable: c11 -> c23 is 60 s through ev2, 100 s through c12, c13, ev1, c21, c22;
    and a third car ev3 beside ev1 joining the same corridors c13 and c21 (two cars, one pair of places)."""
    db = mini()
    places = [dataclasses.replace(p, can_be_opened_by_robot=True) if p.name == "ev2" else p for p in db.places]
    places += [PlaceInfo(name="ev3", classes=("PassengerElevator",), is_leaf=True, inside=("building1",), x=25, y=3,
                         can_be_opened_by_robot=True),
               PlaceInfo(name="ev3_d1", classes=("Doorway",), is_leaf=True, inside=("floor1",), x=22, y=2, floor=1,
                         entrance_size=2.0),
               PlaceInfo(name="ev3_d2", classes=("Doorway",), is_leaf=True, inside=("floor2",), x=22, y=2, floor=2,
                         entrance_size=2.0)]
    links = {*db.connections, ("c13", "ev3_d1"), ("ev3", "ev3_d1"), ("ev3", "ev3_d2"), ("c21", "ev3_d2")}
    leaf = sorted({*db.can_working_at, "ev3", "ev3_d1", "ev3_d2"})
    return dataclasses.replace(db, places=tuple(places), can_working_at=tuple(leaf),
                               can_not_go_through=tuple(x for x in db.can_not_go_through if x != "ev2"),
                               connections=tuple(sorted(links)))


def plan(core: PlannerCore, goal: str, waits: tuple[tuple[str, float], ...] = (), **kw: object) -> object:
    return core.plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal=goal, waits=waits, **kw))  # type: ignore[arg-type]


def cars(behaviors: tuple[tuple[str, ...], ...]) -> list[str]:
    return [b[6] for b in behaviors if b[0] == "move_floor_using_elevator"]


@pytest.fixture
def core() -> PlannerCore:
    db = two_elevators()
    return PlannerCore(ondemand=lambda _r, _a: db)


def test_no_waits_takes_the_shorter_elevator(core: PlannerCore) -> None:
    rep = plan(core, "c23")
    assert rep.status is PlanStatus.SOLVED_OPTIMAL  # type: ignore[attr-defined]
    assert cars(rep.behaviors) == ["ev2"]  # type: ignore[attr-defined]
    assert (rep.duration, rep.wait, rep.lower_bound) == (60.0, 0.0, 60.0)  # type: ignore[attr-defined]


def test_a_busy_elevator_sends_the_plan_through_the_other(core: PlannerCore) -> None:
    rep = plan(core, "c23", (("ev2", 100.0),))
    assert rep.status is PlanStatus.SOLVED_OPTIMAL  # type: ignore[attr-defined]
    assert cars(rep.behaviors) == ["ev1"]  # type: ignore[attr-defined]
    assert rep.behaviors[0] == ("goto_place", "bot1", "c11", "c12")  # type: ignore[attr-defined]
    # the plan's own duration, no wait on it, and optimal for duration + waits (160 through ev2)
    assert (rep.duration, rep.wait, rep.lower_bound) == (100.0, 0.0, 100.0)  # type: ignore[attr-defined]


def test_a_short_wait_is_worth_it_and_is_reported(core: PlannerCore) -> None:
    rep = plan(core, "c23", (("ev2", 30.0),))
    assert cars(rep.behaviors) == ["ev2"]  # type: ignore[attr-defined]
    assert (rep.duration, rep.wait, rep.lower_bound) == (60.0, 30.0, 90.0)  # type: ignore[attr-defined]


def test_of_two_cars_between_the_same_places_the_free_one(core: PlannerCore) -> None:
    # c13 -> c21 through ev1 or ev3, both 60 s: ties take the smaller behavior (ev1); ev1 busy -> ev3
    assert cars(plan(core, "c21", start="c13").behaviors) == ["ev1"]  # type: ignore[attr-defined]
    rep = plan(core, "c21", (("ev1", 20.0),), start="c13")
    assert cars(rep.behaviors) == ["ev3"] and rep.wait == 0.0  # type: ignore[attr-defined]
    # both busy: the lesser wait
    rep = plan(core, "c21", (("ev1", 20.0), ("ev3", 25.0)), start="c13")
    assert cars(rep.behaviors) == ["ev1"] and rep.wait == 20.0  # type: ignore[attr-defined]
    # a busy doorway of the car counts as the car's wait
    rep = plan(core, "c21", (("ev3_d2", 5.0), ("ev1_d1", 9.0)), start="c13")
    assert cars(rep.behaviors) == ["ev3"] and rep.wait == 5.0  # type: ignore[attr-defined]


def test_the_cache_keeps_plain_and_weighted_graphs_apart(core: PlannerCore) -> None:
    for _ in range(2):  # hits of the cached graphs, in both orders
        assert cars(plan(core, "c23", (("ev2", 100.0),)).behaviors) == ["ev1"]  # type: ignore[attr-defined]
        assert cars(plan(core, "c23").behaviors) == ["ev2"]  # type: ignore[attr-defined]
        assert cars(plan(core, "c23", (("ev2", 30.0),)).behaviors) == ["ev2"]  # type: ignore[attr-defined]
    # waits at places the robot never sees, and zero waits, change nothing
    rep = plan(core, "c23", (("elsewhere", 500.0), ("ev2", 0.0)))
    assert cars(rep.behaviors) == ["ev2"] and rep.wait == 0.0  # type: ignore[attr-defined]


@pytest.mark.parametrize(("waits", "says"), [
    ((("ev2", -1.0),), "finite number of seconds >= 0"),
    ((("ev2", math.nan),), "finite number of seconds >= 0"),
    ((("ev2", math.inf),), "finite number of seconds >= 0"),
    ((("ev2", 1.0), ("ev2", 2.0)), "ev2 is listed twice"),
    ((("", 1.0),), "with a place name"),
    ((("ev2", 1.0, 2.0),), "(place, seconds) pair"),
    ((("ev2", True),), "finite number of seconds"),
])
def test_bad_waits_are_refused_with_the_reason(core: PlannerCore, waits: tuple, says: str) -> None:
    rep = plan(core, "c23", waits)
    assert rep.status is PlanStatus.REFUSED and says in rep.reason  # type: ignore[attr-defined]
    assert rep.obstacles[0].kind is ObstacleKind.TASK and not rep.behaviors  # type: ignore[attr-defined]


def test_waits_cross_the_wire_and_a_negative_one_is_refused_there_too(core: PlannerCore) -> None:
    req = PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="c23", waits=(("ev2", 100.0), ("ev1", 0.5)))
    back = decode(encode(req), PlanRequest)
    assert back == req
    rep = core.plan(back)
    assert cars(rep.behaviors) == ["ev3"] and rep.wait == 0.0  # ev1's twin ev3 is free
    bad = decode(encode(dataclasses.replace(req, waits=(("ev2", -3.0),))), PlanRequest)
    assert core.plan(bad).status is PlanStatus.REFUSED


def test_check_waits_accepts_good_shapes() -> None:
    assert check_waits(()) is None and check_waits((("a", 0), ("b", 2.5))) is None
    assert "tuple" in (check_waits([("a", 1.0)]) or "")


def test_behavior_wait_is_the_largest_of_the_places_entered() -> None:
    waits = {"dw": 3.0, "ev": 7.0, "dw2": 1.0, "room": 4.0, "c1": 50.0}
    assert behavior_wait(("move_floor_using_elevator", "r", "c1", "c2", "dw", "dw2", "ev"), waits) == 7.0
    assert behavior_wait(("goto_place_through_doorway", "r", "c1", "room", "dw"), waits) == 4.0
    assert behavior_wait(("goto_place", "r", "room", "c2"), waits) == 0.0  # leaving is free
    assert behavior_wait(("check", "r", "c1"), waits) == 0.0
    assert plan_wait([("goto_place", "r", "c2", "room"), ("goto_place", "r", "room", "c1")], waits) == 54.0
    for b in [("move_floor_using_elevator", "r", "a", "t", "d1", "d2", "e"), ("goto_place_through_doorways", "r", "a",
              "t", "d1", "d2"), ("goto_place_through_doorway", "r", "a", "t", "d1"), ("goto_place", "r", "a", "t")]:
        assert sorted(entered(b)) == sorted(b[3:])  # what behavior_wait reads in place


def test_weighted_graph_derived_equals_built_on_synthetic_sites() -> None:
    """The cache weighs the plain graph around the waited places (cars, doorways, leaf places); it must
    be the graph built from scratch with those waits."""
    rng = random.Random(3)
    core = PlannerCore(ondemand=lambda _r, _a: db)
    for seed in range(8):
        db = synthetic_db(floors=2 + seed % 2, segments=6, seed=seed)
        prep = core.prepare(PlanRequest(robot=db.robot, task=TaskKind.GUIDANCE, goal=db.located_at))
        assert isinstance(prep, Prepared), prep
        problem = prep.problem
        waits: dict[str, float] = {}
        for kind in ("doorway", "elevator", "leafplace"):  # some of each kind, each entered differently
            of = sorted(o for o, k in problem.objects.items() if k == kind)
            waits.update({p: round(rng.uniform(0, 90), 3) for p in rng.sample(of, min(3, len(of)))})
        plain = BehaviorGraph.from_problem(problem, load_domain())
        built = BehaviorGraph.from_problem(problem, load_domain(), waits)
        derived = plain.weigh(problem, load_domain(), waits)
        assert derived.adj == built.adj
        assert built.adj != plain.adj or not any(
            behavior_wait(e.behavior, waits) for row in plain.adj.values() for e in row)


def _serving(db: OnDemandDatabase) -> Callable[[str, float | None], OnDemandDatabase]:
    return lambda _r, _a: db


def test_engine_is_optimal_for_duration_plus_waits_against_an_oracle() -> None:
    """Dijkstra on the weighted graph against Bellman-Ford over every behavior (not only the cheapest
    per pair) with its wait added."""
    rng = random.Random(11)
    compared = detoured = 0
    for seed in range(3):
        db = synthetic_db(floors=3, segments=5, seed=seed)
        core = PlannerCore(ondemand=_serving(db))
        prep = core.prepare(PlanRequest(robot=db.robot, task=TaskKind.GUIDANCE, goal=db.located_at))
        assert isinstance(prep, Prepared), prep
        problem = prep.problem
        assert db.located_at is not None
        nodes = problem.objects_of("leafplace")
        shared = [o for o, k in problem.objects.items() if k in ("doorway", "elevator", "leafplace")]
        waits = {p: round(rng.uniform(0, 120), 3) for p in rng.sample(shared, min(8, len(shared)))}
        plain = BehaviorGraph.from_problem(problem, load_domain())
        every = _all_behaviors(problem, plain)
        for goal in rng.sample(nodes, min(5, len(nodes))):
            rep = core.plan(PlanRequest(robot=db.robot, task=TaskKind.GUIDANCE, goal=goal,
                                        waits=tuple(waits.items())))
            if rep.status is not PlanStatus.SOLVED_OPTIMAL:
                continue
            best = _bellman_ford(every, waits, db.located_at).get(goal)
            assert best is not None
            assert rep.duration + rep.wait == pytest.approx(best, abs=1e-3)
            assert rep.lower_bound == pytest.approx(rep.duration + rep.wait, abs=1e-3)
            plain_rep = core.plan(PlanRequest(robot=db.robot, task=TaskKind.GUIDANCE, goal=goal))
            assert plain_rep.duration <= rep.duration + 1e-6  # the waits never make travel shorter
            compared += 1
            detoured += plain_rep.behaviors != rep.behaviors
    assert compared >= 10 and detoured >= 1


def _all_behaviors(problem: object, plain: BehaviorGraph) -> list[tuple[str, str, float, tuple[str, ...]]]:
    """Every movement behavior of the problem with its duration (all of them, not the cheapest per
    pair): the rows built with each behavior's own place made very expensive expose the others."""
    out: dict[tuple[str, ...], tuple[str, str, float, tuple[str, ...]]] = {}
    for a, row in plain.adj.items():
        for e in row:
            out[e.behavior] = (a, e.to, e.cost, e.behavior)
    # alternatives hidden behind the cheapest: weigh each kept behavior's passed places out of the way
    for (_a, _t, _c, b) in list(out.values()):
        heavy = {p: 1e6 for p in b[4:]}
        if not heavy:
            continue
        g = BehaviorGraph.from_problem(problem, load_domain(), heavy)  # type: ignore[arg-type]
        for a, row in g.adj.items():
            for e in row:
                if e.behavior not in out and e.cost < 1e5:
                    out[e.behavior] = (a, e.to, e.cost, e.behavior)
    return list(out.values())


def _bellman_ford(edges: list[tuple[str, str, float, tuple[str, ...]]], waits: dict[str, float],
                  source: str) -> dict[str, float]:
    dist = {source: 0.0}
    for _ in range(len(edges) + 1):
        changed = False
        for a, b, c, beh in edges:
            w = c + behavior_wait(beh, waits)
            if a in dist and dist[a] + w < dist.get(b, math.inf) - 1e-9:
                dist[b] = dist[a] + w
                changed = True
        if not changed:
            break
    return dist


@pytest.mark.parametrize("closed", [True, False])
@pytest.mark.parametrize("exact_limit", [13, 2])
def test_patrol_with_one_way_waits_against_brute_force(closed: bool, exact_limit: int) -> None:
    """Waits at places a patrol enters are one-way (leaving is free): the tour is checked against every
    order of the places, each leg the weighted shortest path (a guidance plan with the same waits).
    Exact: Held-Karp over the one-way costs; beyond the exact limit a valid lower bound."""
    import itertools

    db = mini()
    core = PlannerCore(ondemand=lambda _r, _a: db, exact_limit=exact_limit)
    places = ("r02", "r11", "r20", "r22")
    rng = random.Random(5)
    for trial in range(6):
        waits = tuple((p, float(rng.choice((0, 3, 8, 15, 40)))) for p in ("r01", "r10", "r11", "r12", "r21", "r22"))
        rep = core.plan(PlanRequest(robot="bot1", task=TaskKind.PATROL, places=places, return_home=closed,
                                    start="r00", waits=waits))
        assert rep.status in (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING), rep.reason

        def leg(a: str, b: str, waits: tuple[tuple[str, float], ...] = waits) -> float:
            g = core.plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, start=a, goal=b, waits=waits))
            return g.duration + g.wait

        best = math.inf
        for order in itertools.permutations(places):
            stops = ("r00", *order, *(("r00",) if closed else ()))
            best = min(best, sum(leg(a, b) for a, b in zip(stops, stops[1:], strict=False)) + 4 * 2.0)  # check: 2 s
        total = rep.duration + rep.wait
        assert rep.lower_bound is not None and rep.lower_bound <= best + 1e-6 <= total + 2e-6
        assert total == pytest.approx(rep.lower_bound) or rep.status is PlanStatus.SOLVED_SATISFICING
        if exact_limit >= len(places):
            assert rep.status is PlanStatus.SOLVED_OPTIMAL, rep.reason
            assert total == pytest.approx(best, abs=1e-6), (trial, waits)


def test_a_pddl_backend_reports_the_wait_and_says_it_did_not_weigh_it(core: PlannerCore) -> None:
    pytest.importorskip("kairos")
    rep = plan(core, "c23", (("ev2", 100.0),), backend="kairos")
    assert rep.status is PlanStatus.SOLVED_SATISFICING and rep.pddl_valid  # type: ignore[attr-defined]
    assert "plans on durations alone" in rep.reason  # type: ignore[attr-defined]
    assert rep.wait == plan_wait(rep.behaviors, {"ev2": 100.0})  # type: ignore[attr-defined]


def test_patrol_to_another_home_with_one_way_waits_is_the_best_path() -> None:
    import itertools

    db = mini()
    core = PlannerCore(ondemand=lambda _r, _a: db)
    places = ("r02", "r11", "r20")
    waits = (("r11", 15.0), ("r20", 3.0), ("r21", 40.0), ("r12", 8.0))
    rep = core.plan(PlanRequest(robot="bot1", task=TaskKind.PATROL, places=places, return_home=True, start="r00",
                                home="r22", waits=waits))
    assert rep.status is PlanStatus.SOLVED_OPTIMAL, rep.reason
    assert rep.behaviors[-1][3] == "r22"

    def leg(a: str, b: str) -> float:
        g = core.plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, start=a, goal=b, waits=waits))
        return g.duration + g.wait

    best = min(sum(leg(a, b) for a, b in zip(stops, stops[1:], strict=False))
               for order in itertools.permutations(places) for stops in [("r00", *order, "r22")]) + 3 * 2.0
    assert rep.duration + rep.wait == pytest.approx(best) == pytest.approx(rep.lower_bound)
