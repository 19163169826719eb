"""The fast tour solver against exact answers and against the solver before it (bench/tsp_previous.py):
the compiled 1-tree equals Prim's, the local search makes the same moves as before, tours meet
Held-Karp's optimum on small matrices and are no longer than before on larger ones, bounds stay
below every tour, and the same seed gives the same answer."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from bench import tsp_previous
from services.planner import tsp, tsp_bound
from services.planner.tsp import held_karp, solve_tour, tour_cost
from services.planner.tsp_local import local, neighbours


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
    a = np.array(d)
    for k in range(n):  # Floyd-Warshall
        a = np.minimum(a, a[:, k:k + 1] + a[k:k + 1, :])
    assert np.isfinite(a).all()
    return a.tolist()


def _euclid(n: int, seed: int) -> list[list[float]]:
    rng = random.Random(seed)
    pts = [(rng.random(), rng.random()) for _ in range(n)]
    return [[math.dist(p, q) for q in pts] for p in pts]


@pytest.mark.parametrize("seed", range(8))
def test_the_compiled_one_tree_equals_prims_in_cost_and_degrees(seed: int) -> None:
    assert tsp_bound._FAST is not None  # scipy's single linkage and cophenetic distances load
    rng = random.Random(seed)
    d = _euclid(25, seed) if seed % 2 else _road_metric(25, seed)
    tree = tsp_bound._trees(d)
    for _ in range(5):
        pi = [rng.uniform(-0.3, 0.3) for _ in range(25)]
        cost, deg = tree(np.array(pi))
        want_cost, want_deg = tsp_bound.one_tree(d, pi)
        assert cost == pytest.approx(want_cost, abs=1e-9)
        assert deg.tolist() == want_deg


def test_ties_fall_back_to_prims_tree() -> None:
    line = [[float(abs(i - j) % 3) + 1.0 for j in range(9)] for i in range(9)]  # many equal costs
    for i in range(9):
        line[i][i] = 0.0
    pi = [0.0] * 9
    cost, deg = tsp_bound._trees(line)(np.array(pi))
    assert (cost, deg.tolist()) == tsp_bound.one_tree(line, pi)


@pytest.mark.parametrize("seed", range(6))
def test_the_local_search_makes_the_same_moves_as_before(seed: int) -> None:
    d = _road_metric(30, seed) if seed % 2 else _euclid(30, seed)
    rng = random.Random(seed)
    for k in (6, 10):
        assert neighbours(d, k) == tsp_previous.neighbours(d, k)
    nbr = neighbours(d, 10)
    for _ in range(5):
        start = list(range(30))
        rng.shuffle(start)
        assert local(d, nbr, start[:]) == tsp_previous.local(d, nbr, start[:])


@pytest.mark.parametrize("seed", range(10))
def test_tours_meet_held_karp_and_bounds_stay_below_it(seed: int) -> None:
    n = 9 + seed % 4
    d = _road_metric(n, seed) if seed % 2 else _euclid(n, seed)
    for closed in (True, False):
        order, opt = held_karp(np.array(d), closed)
        t = solve_tour(d, closed, random.Random(seed), exact_limit=0)
        assert sorted(t.order) == list(range(n)) and t.order[0] == 0
        assert t.cost == pytest.approx(tour_cost(d, t.order, closed))
        assert t.cost == pytest.approx(opt, abs=1e-6)
        assert t.lower_bound <= opt + 1e-6
        assert t.optimal == (t.cost - t.lower_bound <= 1e-6)


def test_savings_starts_are_tours_from_node_zero() -> None:
    for n in range(2, 12):
        d = _euclid(n, n)
        for hub in range(n):
            t = tsp._savings(d, hub)
            assert sorted(t) == list(range(n)) and t[0] == 0


@pytest.mark.parametrize("seed", range(4))
def test_on_patrol_sized_road_metrics_tours_are_no_longer_than_before_and_bounds_valid(seed: int) -> None:
    d = _road_metric(40, 100 + seed)
    new = solve_tour(d, True, random.Random(seed))
    old = tsp_previous.solve_tour(d, True, random.Random(seed))
    assert new.cost <= old.cost + 1e-6
    assert new.lower_bound <= new.cost + 1e-9
    assert new.lower_bound >= 0.97 * old.lower_bound  # the same ascent: near the previous bound


def test_the_same_seed_gives_the_same_tour_and_bound() -> None:
    d = _road_metric(36, 7)
    a = solve_tour(d, True, random.Random(3))
    b = solve_tour([row[:] for row in d], True, random.Random(3))
    assert a == b
    open_a = solve_tour(d, False, random.Random(3))
    assert open_a == solve_tour(d, False, random.Random(3))


def test_without_the_compiled_tree_the_bound_is_still_valid(monkeypatch: pytest.MonkeyPatch) -> None:
    d = _road_metric(11, 5)
    _, opt = held_karp(np.array(d), True)
    fast = tsp_bound.one_tree_bound(d, opt)
    monkeypatch.setattr(tsp_bound, "_FAST", None)
    slow = tsp_bound.one_tree_bound(d, opt)
    assert 0.0 < slow <= opt + 1e-9 and 0.0 < fast <= opt + 1e-9
    assert slow == pytest.approx(fast, rel=0.02)
