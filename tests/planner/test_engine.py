"""Our engine against independent oracles: a plain Bellman-Ford on the database and brute-force tours."""

from __future__ import annotations

import itertools
import math
import random

import numpy as np
import pytest

from schemas.messages import OnDemandDatabase, PlanRequest, PlanStatus, TaskKind
from services.planner.core import PlannerCore, Prepared
from services.planner.synthetic import synthetic_db
from services.planner.tsp import held_karp, solve_tour, tour_cost
from tests.planner.planner_worlds import mini


def oracle_costs(db: OnDemandDatabase, unusable: set[str], source: str) -> dict[str, float]:
    """Bellman-Ford on movement behaviors written straight from the database (no planner code)."""
    pl = {p.name: p for p in db.places}
    adj: dict[str, set[str]] = {}
    for a, b in db.connections:
        if a in unusable or b in unusable:
            continue
        adj.setdefault(a, set()).add(b)
        adj.setdefault(b, set()).add(a)

    def cls(n: str) -> str:
        c = pl[n].classes[0]
        return "elev" if "Elevator" in c else "door" if c == "Doorway" else "node"

    def d(a: str, b: str) -> float:
        return round(math.hypot(pl[a].x - pl[b].x, pl[a].y - pl[b].y), 4)  # type: ignore[operator]

    edges = []
    for a in adj:
        if cls(a) != "node":
            continue
        for b in adj[a]:
            if cls(b) == "node":
                edges.append((a, b, d(a, b) / db.velocity))
            elif cls(b) == "door":
                for c in adj[b]:
                    if c != a and cls(c) == "node":
                        edges.append((a, c, (d(a, b) + d(b, c)) / db.velocity))
                    if cls(c) == "elev":
                        for dw2 in adj[c]:
                            if dw2 != b and cls(dw2) == "door":
                                edges += [(a, t, 60.0) for t in adj[dw2] if t != a and cls(t) == "node"]
    dist = {source: 0.0}
    for _ in range(len(pl)):
        changed = False
        for a, b, w in edges:
            if a in dist and dist[a] + w < dist.get(b, math.inf) - 1e-12:
                dist[b] = dist[a] + w
                changed = True
        if not changed:
            break
    return dist


def core_for(db: OnDemandDatabase, **kw: object) -> PlannerCore:
    return PlannerCore(ondemand=lambda r, a: db, clock=lambda: 0.0, **kw)  # type: ignore[arg-type]


def test_mini_known_answers() -> None:
    core = core_for(mini())
    r = core.plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="room14"))
    assert r.status is PlanStatus.SOLVED_OPTIMAL and r.pddl_valid
    assert r.behaviors == (("goto_place", "bot1", "c11", "c12"),
                           ("goto_place_through_doorway", "bot1", "c12", "room14", "doorway14"))
    assert r.duration == pytest.approx(18.0)
    r = core.plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="c22"))
    assert ("move_floor_using_elevator", "bot1", "c13", "c21", "ev1_d1", "ev1_d2", "ev1") in r.behaviors
    assert r.duration == pytest.approx(90.0)
    r = core.plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="r22"))
    assert r.behaviors[0] == ("goto_place_through_doorway", "bot1", "c11", "r00", "dw_lobby")
    assert r.duration == pytest.approx(50.0)
    # at 23.0 the lobby is shut: out through the freight elevator's outdoor door
    r = core_for(mini(assigned_at=23.0)).plan(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="r22"))
    assert ("move_floor_using_elevator", "bot1", "c13", "r20", "ev1_d1", "ev1_out", "ev1") in r.behaviors
    assert r.duration == pytest.approx(100.0)


def test_delivery_is_get_then_give_and_optimal() -> None:
    r = core_for(mini()).plan(PlanRequest(robot="bot1", task=TaskKind.DELIVERY, stuff="cup1", pickup="room14",
                                          goal="r11"))
    names = [b[0] for b in r.behaviors]
    assert names.count("get_stuff") == 1 and names[-1] == "give_stuff"
    assert r.behaviors[names.index("get_stuff")] == ("get_stuff", "bot1", "cup1")
    # 18 to room14, 10 get, room14 -> c12 -> c11 -> lobby -> r00 -> r10 -> r11: 8 + 10 + 10 + 20, 10 give
    assert r.duration == pytest.approx(18 + 10 + 48 + 10)
    # no pickup: the stuff is fetched where the map has it (cup1 is inside room14), not at the start
    r = core_for(mini()).plan(PlanRequest(robot="bot1", task=TaskKind.DELIVERY, stuff="cup1", goal="c12"))
    names = [b[0] for b in r.behaviors]
    assert r.status is PlanStatus.SOLVED_OPTIMAL and names.index("get_stuff") > 0
    before = r.behaviors[names.index("get_stuff") - 1]
    assert before[0].startswith("goto") and before[3] == "room14"
    held = core_for(mini()).plan(PlanRequest(robot="bot1", task=TaskKind.DELIVERY, stuff="cup1", goal="c12",
                                             carrying=True))
    assert "get_stuff" not in [b[0] for b in held.behaviors] and held.behaviors[-1][0] == "give_stuff"


def test_unknown_stuff_is_refused_and_a_pickup_overrides_the_map() -> None:
    r = core_for(mini()).plan(PlanRequest(robot="bot1", task=TaskKind.DELIVERY, stuff="cupp1", goal="c12"))
    assert r.status is PlanStatus.REFUSED and "stuff cupp1 is not an object" in r.reason
    assert r.reason.endswith("; did you mean cup1?")
    r = core_for(mini()).plan(PlanRequest(robot="bot1", task=TaskKind.DELIVERY, stuff="cupp1", goal="c12",
                                          pickup="c11"))
    assert r.status is PlanStatus.REFUSED and "cupp1" in r.reason
    moved = core_for(mini()).plan(PlanRequest(robot="bot1", task=TaskKind.DELIVERY, stuff="cup1", goal="c12",
                                              pickup="c11"))
    names = [b[0] for b in moved.behaviors]
    assert moved.status is PlanStatus.SOLVED_OPTIMAL and "room14" not in {x for b in moved.behaviors for x in b}
    assert names.count("get_stuff") == 1


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_guidance_matches_independent_shortest_paths(seed: int) -> None:
    db = synthetic_db(floors=2, segments=5, grid=(4, 3), seed=seed, closed_every=3, missing_roads=2)
    core = core_for(db)
    prep = core.prepare(PlanRequest(robot="robot1", task=TaskKind.GUIDANCE, goal="corridor1_1"))
    assert isinstance(prep, Prepared), prep
    unusable = set(prep.model.restricted)
    dist = oracle_costs(db, unusable, "corridor1_1")
    rng = random.Random(seed)
    nodes = sorted(n for n, k in prep.model.kind.items() if k == "leafplace")
    for goal in rng.sample(nodes, 10):
        r = core.plan(PlanRequest(robot="robot1", task=TaskKind.GUIDANCE, goal=goal))
        if goal in dist:
            assert r.status is PlanStatus.SOLVED_OPTIMAL and r.pddl_valid
            assert r.duration == pytest.approx(dist[goal], abs=1e-6)
        else:
            assert r.status is PlanStatus.UNSOLVABLE and "no route from corridor1_1" in r.reason


def test_surveillance_in_order_then_home() -> None:
    r = core_for(mini()).plan(PlanRequest(robot="bot1", task=TaskKind.SURVEILLANCE, places=("r00", "room14"),
                                          return_home=True))
    insp = [b[2] for b in r.behaviors if b[0] == "inspect_place"]
    assert insp == ["r00", "room14"]
    assert r.behaviors[-1][3] == "c11" and r.status is PlanStatus.SOLVED_OPTIMAL
    assert r.duration == pytest.approx(10 + 60 + (10 + 10 + 8) + 60 + 18)


def brute_tour(mat: list[list[float]], closed: bool) -> float:
    n = len(mat)
    return min(tour_cost(mat, (0, *p), closed) for p in itertools.permutations(range(1, n)))


@pytest.mark.parametrize("closed", [True, False])
def test_patrol_exact_matches_brute_force(closed: bool) -> None:
    db = mini()
    places = ("r22", "room14", "c13", "r02", "c21", "r10")
    r = core_for(db).plan(PlanRequest(robot="bot1", task=TaskKind.PATROL, places=places, return_home=closed))
    assert r.status is PlanStatus.SOLVED_OPTIMAL and r.pddl_valid
    assert {b[2] for b in r.behaviors if b[0] == "check"} == set(places)
    prep = core_for(db).prepare(PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="c12"))
    assert isinstance(prep, Prepared), prep
    unusable = set(prep.model.restricted)
    nodes = ["c11", *places]
    mat = [[oracle_costs(db, unusable, a)[b] for b in nodes] for a in nodes]
    assert r.duration == pytest.approx(brute_tour(mat, closed) + 2.0 * len(places), abs=1e-6)


def test_region_patrol_checks_every_node_inside() -> None:
    r = core_for(mini(blocked=("r11",), at="r00")).plan(
        PlanRequest(robot="bot1", task=TaskKind.PATROL, region="outdoor1", return_home=True))
    checked = sorted(b[2] for b in r.behaviors if b[0] == "check")
    assert checked == sorted(f"r{x}{y}" for x in range(3) for y in range(3) if (x, y) != (1, 1))
    assert "skipped 1 places of outdoor1" in r.reason and "r11" in r.reason
    assert r.behaviors[-1][3] == "r00"


@pytest.mark.parametrize("seed", range(4))
def test_heuristic_tour_and_bound_bracket_the_optimum(seed: int) -> None:
    rng = random.Random(seed)
    pts = [(rng.uniform(0, 50), rng.uniform(0, 50)) for _ in range(11)]
    mat = [[math.dist(a, b) for b in pts] for a in pts]
    for closed in (True, False):
        _, opt = held_karp(np.array(mat), closed)
        t = solve_tour(mat, closed, random.Random(0), exact_limit=0)
        assert sorted(t.order) == list(range(11)) and t.order[0] == 0
        assert t.cost == pytest.approx(tour_cost(mat, t.order, closed))
        assert t.lower_bound <= opt + 1e-6 <= t.cost + 2e-6
        assert t.cost <= opt * 1.05


def test_held_karp_matches_brute_force() -> None:
    rng = random.Random(9)
    pts = [(rng.uniform(0, 50), rng.uniform(0, 50)) for _ in range(8)]
    mat = [[math.dist(a, b) for b in pts] for a in pts]
    for closed in (True, False):
        order, cost = held_karp(np.array(mat), closed)
        assert cost == pytest.approx(brute_tour(mat, closed))
        assert tour_cost(mat, order, closed) == pytest.approx(cost)


def test_large_patrol_reports_a_lower_bound() -> None:
    db = synthetic_db(floors=1, segments=2, grid=(6, 7), seed=4)
    r = core_for(db).plan(PlanRequest(robot="robot1", task=TaskKind.PATROL, region="outdoor1", start="road0_0",
                                      return_home=True))
    assert r.status in (PlanStatus.SOLVED_SATISFICING, PlanStatus.SOLVED_OPTIMAL) and r.pddl_valid
    assert r.lower_bound is not None and 0 < r.lower_bound <= r.duration + 1e-6
    assert r.duration <= r.lower_bound * 1.1
