"""The paper map's patrols: valid, no longer than the known optimum (an exact circuit search on the
same costs found no shorter tour), a lower bound at least as tight as before, and kept tours equal
to a fresh planner's after map changes; the tour solver against Held-Karp and brute force."""

from __future__ import annotations

import functools
import itertools
import math
import random

import numpy as np
import pytest

from schemas import ChangeKind, DoorState, MapChange, MapUpdate, PlanReply, PlanRequest, PlanStatus, TaskKind
from services.knowledge import vocab as v
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner import engine
from services.planner.core import PlannerCore, Prepared
from services.planner.memo import Memo
from services.planner.synthetic import synthetic_db
from services.planner.tasks import inside_region
from services.planner.tsp import held_karp, one_tree_bound, solve_tour, tour_cost
from services.planner.tsp_local import local, neighbours
from tosmnav.scenarios import SCENARIOS

PATROL = next(s for s in SCENARIOS if s.name == "patrol").request
CHECK_S = 2.0  # the domain's fixed `check`
# The tour of 5.3.4 over its 40 places: 534.973083 s of driving, the optimum (a CP-SAT circuit
# model of the same matrix in units of 0.0001 s proves 534.973 optimal, so nothing is shorter by
# more than its 0.002 s of rounding) plus a check per place. The previous solver's bound was
# 606.993071 s.
PAPER_TOUR_S = 534.973083 + 40 * CHECK_S
PREVIOUS_BOUND_S = 606.993071


@pytest.fixture(scope="module")
def kc() -> KnowledgeCore:
    return KnowledgeCore(resolve_site("paper").turtle, site_name="paper")


def _checked(reply: PlanReply) -> list[str]:
    return [b[2] for b in reply.behaviors if b[0] == "check"]


def _places(reply: PlanReply) -> list[str]:
    """Where the robot is after each behavior (the last argument of a movement)."""
    return [b[3] for b in reply.behaviors if b[0].startswith(("goto_place", "move_floor"))]


def test_the_paper_patrol_checks_every_place_once_and_is_no_longer_than_the_optimum(kc: KnowledgeCore) -> None:
    core = PlannerCore(ondemand=kc.ondemand)
    reply = core.plan(PATROL)
    assert reply.status in (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING), reply.reason
    assert reply.pddl_valid
    prep = core.prepare(PATROL)
    assert isinstance(prep, Prepared), prep
    want = [n for n in inside_region(prep.model, "outdoor1") if prep.model.is_node(n)]
    assert len(want) == 40 and sorted(_checked(reply)) == sorted(want)
    assert _places(reply)[-1] == PATROL.start  # back home
    assert reply.duration <= PAPER_TOUR_S + 1e-6
    assert reply.duration == pytest.approx(PAPER_TOUR_S, abs=1e-5)  # and nothing can be shorter
    assert reply.lower_bound is not None and PREVIOUS_BOUND_S - 1e-6 <= reply.lower_bound <= reply.duration
    assert "1-tree lower bound" in reply.reason


def test_the_open_patrol_and_the_patrol_to_another_home_are_valid_and_bounded(kc: KnowledgeCore) -> None:
    core = PlannerCore(ondemand=kc.ondemand)
    closed = core.plan(PATROL)
    for req in (PlanRequest(**{**PATROL.__dict__, "return_home": False}),
                PlanRequest(**{**PATROL.__dict__, "home": "road8"})):
        r = core.plan(req)
        assert r.status.value.startswith("solved") and r.pddl_valid, r.reason
        assert len(_checked(r)) == 40
        assert r.lower_bound is not None and 0 < r.lower_bound <= r.duration + 1e-9
        if req.return_home:
            assert _places(r)[-1] == "road8"
        else:  # an open path is no longer than the closed tour without its last leg
            assert r.duration <= closed.duration + 1e-9
            assert r.duration <= 497.361917 + 40 * CHECK_S + 1e-6  # the previous solver's


def _same(a: PlanReply, b: PlanReply) -> None:
    assert (a.status, a.behaviors, a.duration, a.lower_bound, a.reason) == (b.status, b.behaviors, b.duration,
                                                                             b.lower_bound, b.reason)


def test_a_kept_tour_equals_a_fresh_planners_after_changes_near_and_far() -> None:
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    core = PlannerCore(ondemand=kc.ondemand)
    first = core.plan(PATROL)
    door = sorted(v.local(d) for d in kc.facts.instances(v.DOOR) if not kc.facts.has_type(d, v.GATE))[0]
    changes = (MapChange(kind=ChangeKind.DOOR_STATE, subject=door, state=DoorState.CLOSED),  # elsewhere
               MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),  # a place of the patrol
               MapChange(kind=ChangeKind.PLACE_CLEARED, subject="road3"))
    for change in changes:
        kc.apply(MapUpdate(changes=(change,)))
        kept = core.plan(PATROL)
        _same(kept, PlannerCore(ondemand=kc.ondemand).plan(PATROL))
        assert kept.revision == kc.revision
    assert "road3" in _checked(kept)
    _same(kept, first)  # cleared again: the same costs, the same tour


def _brute(d: list[list[float]], closed: bool) -> float:
    n = len(d)
    return min(tour_cost(d, (0, *p), closed) for p in itertools.permutations(range(1, n)))


def _road_metric(n: int, seed: int) -> list[list[float]]:
    """Shortest-path costs on a random sparse grid of roads (the kind of metric patrols have)."""
    rng = random.Random(seed)
    side = math.ceil(math.sqrt(n))
    pts = [(i % side + rng.uniform(-0.2, 0.2), i // side + rng.uniform(-0.2, 0.2)) for i in range(n)]
    d = [[math.inf] * n for _ in range(n)]
    for i in range(n):
        d[i][i] = 0.0
        for j in range(n):
            if i != j and math.dist(pts[i], pts[j]) < 1.5 and rng.random() < 0.8:
                d[i][j] = d[j][i] = math.dist(pts[i], pts[j]) * rng.uniform(1.0, 1.3)
    for k in range(n):  # Floyd-Warshall
        for i in range(n):
            for j in range(n):
                d[i][j] = min(d[i][j], d[i][k] + d[k][j])
    assert all(math.isfinite(x) for row in d for x in row)
    return d


@pytest.mark.parametrize("seed", range(6))
def test_the_heuristic_meets_held_karp_and_its_bound_is_below(seed: int) -> None:
    d = _road_metric(12, seed)
    for closed in (True, False):
        _, opt = held_karp(np.array(d), closed)
        t = solve_tour(d, closed, random.Random(seed), exact_limit=0)
        assert sorted(t.order) == list(range(12)) and t.order[0] == 0
        assert t.cost == pytest.approx(tour_cost(d, t.order, closed))
        assert t.lower_bound <= opt + 1e-6
        assert t.cost == pytest.approx(opt, abs=1e-6)  # with its kicks it finds the optimum at this size


def test_the_local_search_reaches_a_local_optimum_no_worse_than_its_start() -> None:
    d = _road_metric(9, 3)
    start = list(range(9))
    before = tour_cost(d, start, True)
    t = local(d, neighbours(d, 8), start[:])
    assert sorted(t) == start
    after = tour_cost(d, t, True)
    assert after <= before + 1e-9
    # no single 2-opt move improves it (the neighbour lists hold every node here)
    for i, j in itertools.combinations(range(9), 2):
        swapped = t[:i + 1] + t[i + 1:j + 1][::-1] + t[j + 1:]
        assert tour_cost(d, swapped, True) >= after - 1e-9
    assert after >= _brute(d, True) - 1e-9


def test_the_bound_is_below_every_tour_and_meets_an_optimal_one_when_tight() -> None:
    d = _road_metric(10, 1)
    opt = _brute(d, True)
    assert one_tree_bound(d, opt) <= opt + 1e-9
    line = [[abs(i - j) * 1.0 for j in range(6)] for i in range(6)]  # points on a line: the bound is tight
    assert one_tree_bound(line, 10.0) == pytest.approx(10.0)


def test_the_memo_keeps_the_most_recent_values() -> None:
    memo: Memo[int] = Memo(2)
    calls: list[str] = []

    def value(k: str) -> int:
        calls.append(k)
        return len(k)

    got = []
    for k in ("a", "bb", "a", "ccc", "bb"):
        got.append(memo.get(k, functools.partial(value, k)))
    assert got == [1, 2, 1, 3, 2]
    assert calls == ["a", "bb", "ccc", "bb"]  # "bb" was the least recently used when "ccc" came
    assert (memo.hits, memo.misses, len(memo)) == (1, 4, 2)


def test_a_patrol_whose_bound_meets_its_tour_is_proven_optimal() -> None:
    """The 6 x 7 road grid's 39 places: beyond Held-Karp's limit, the 1-tree bound meets the tour."""
    db = synthetic_db(floors=3, segments=10, grid=(6, 7))
    core = PlannerCore(ondemand=lambda _robot, _at: db)
    r = core.plan(PlanRequest(robot=db.robot, task=TaskKind.PATROL, region="outdoor1", start="road0_0",
                              return_home=True))
    assert r.status is PlanStatus.SOLVED_OPTIMAL and r.pddl_valid, r.reason
    assert len(_checked(r)) == 39 and r.lower_bound == pytest.approx(r.duration)


def test_a_patrol_above_the_keep_limit_is_solved_the_same_and_keeps_nothing(
        kc: KnowledgeCore, monkeypatch: pytest.MonkeyPatch) -> None:
    first = PlannerCore(ondemand=kc.ondemand)
    kept = first.plan(PATROL)
    held = first.prepare(PATROL)
    assert isinstance(held, Prepared) and held.cached is not None and held.cached.graph is not None
    assert (len(held.cached.graph.legs), len(held.cached.graph.tours)) == (1, 1)
    _same(first.plan(PATROL), kept)
    assert held.cached.graph.tours.hits == 1
    monkeypatch.setattr(engine, "KEEP_PLACES", 10)
    core = PlannerCore(ondemand=kc.ondemand)
    _same(core.plan(PATROL), kept)
    prep = core.prepare(PATROL)
    assert isinstance(prep, Prepared) and prep.cached is not None and prep.cached.graph is not None
    assert len(prep.cached.graph.legs) == 0 and len(prep.cached.graph.tours) == 0


def test_patrols_of_other_places_find_their_legs_in_the_kept_trees_and_equal_plans_without_them(
        kc: KnowledgeCore, monkeypatch: pytest.MonkeyPatch) -> None:
    from services.planner import graph

    core = PlannerCore(ondemand=kc.ondemand)
    core.plan(PATROL)
    held = core.prepare(PATROL)
    assert isinstance(held, Prepared) and held.cached is not None and held.cached.graph is not None
    places = [p for p in held.spec.places if p != PATROL.start]
    others = [PlanRequest(**{**PATROL.__dict__, "region": None, "places": tuple(places[:k] + places[k + 1:])})
              for k in (0, 7, 21)]
    trees = held.cached.graph._trees
    assert trees is not None and len(trees) == len(places) + 1  # one tree per place of the patrol
    misses = trees.misses
    kept = [core.plan(r) for r in others]
    assert trees.misses == misses and trees.hits >= 3 * len(places)  # every leg from a kept tree
    # the same plans as a planner whose graphs keep no tree (each leg's Dijkstra stops at its places)
    monkeypatch.setattr(graph, "TREE_NODES", 0)
    fresh = PlannerCore(ondemand=kc.ondemand)
    for r, k in zip(others, kept, strict=True):
        _same(fresh.plan(r), k)
        assert k.status.value.startswith("solved") and k.pddl_valid
    prep = fresh.prepare(others[0])
    assert isinstance(prep, Prepared) and prep.cached is not None and prep.cached.graph is not None
    assert prep.cached.graph._trees is None
