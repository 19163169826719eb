"""The fleet run's time breakdown and its bound over groups of capable robots."""

from __future__ import annotations

import itertools
import random

import pytest

from bench.fleet_time import Mark, breakdown, capable_bound


def test_breakdown_splits_a_robots_time() -> None:
    marks = [Mark(0.0, "a", "queued", "t1"), Mark(0.0, "a", "queued", "t2"), Mark(10.0, "a", "start", "t1"),
             Mark(30.0, "a", "wait"), Mark(45.0, "a", "go"), Mark(60.0, "a", "end", "t1"),
             Mark(65.0, "a", "start", "t2"), Mark(80.0, "a", "end", "t2"),
             Mark(50.0, "b", "queued", "t3"), Mark(55.0, "b", "dequeued", "t3")]
    out = breakdown(marks, 0.0, 100.0)
    assert out["a"] == pytest.approx({"executing": 35.0 + 15.0, "waiting": 15.0, "idle_queued": 10.0 + 5.0,
                                      "idle_empty": 20.0})
    assert out["b"] == pytest.approx({"executing": 0.0, "waiting": 0.0, "idle_queued": 5.0, "idle_empty": 95.0})
    assert all(sum(v.values()) == pytest.approx(100.0) for v in out.values())


def test_a_robot_without_tasks_stood_idle_throughout() -> None:
    out = breakdown([Mark(1.0, "a", "start", "t"), Mark(2.0, "a", "end", "t")], 0.0, 10.0, robots=("a", "b"))
    assert out["b"] == {"executing": 0.0, "waiting": 0.0, "idle_queued": 0.0, "idle_empty": 10.0}
    assert out["a"]["executing"] == pytest.approx(1.0)


def test_breakdown_clips_to_the_run() -> None:
    out = breakdown([Mark(-5.0, "a", "start", "t"), Mark(20.0, "a", "end", "t")], 0.0, 10.0)
    assert out["a"]["executing"] == pytest.approx(10.0)


def _brute(plans: dict[str, float], capable: dict[str, frozenset[str]], robots: list[str]) -> float:
    """The largest makespan bound over every set of robots (the definition, enumerated)."""
    best = max(max(plans.values()), sum(plans.values()) / len(robots))
    for k in range(1, len(robots) + 1):
        for s in itertools.combinations(robots, k):
            work = sum(d for t, d in plans.items() if capable[t] <= set(s))
            best = max(best, work / k)
    return best


def test_a_task_only_few_can_do_weighs_on_those_few() -> None:
    plans = {"x": 900.0, "y": 900.0, "z": 100.0, "w": 100.0}
    capable = {"x": frozenset({"n1"}), "y": frozenset({"n1", "n2"}), "z": frozenset({"a", "b", "n1", "n2"}),
               "w": frozenset({"a", "b", "n1", "n2"})}
    assert capable_bound(plans, capable, 4) == pytest.approx(900.0)  # the plain bound says 500
    capable["y"] = frozenset({"n1"})
    assert capable_bound(plans, capable, 4) == pytest.approx(1800.0)


@pytest.mark.parametrize("seed", range(30))
def test_the_bound_is_the_largest_over_every_robot_set(seed: int) -> None:
    rng = random.Random(seed)
    robots = [f"r{i}" for i in range(rng.randint(2, 6))]
    kinds = [frozenset(rng.sample(robots, rng.randint(1, len(robots)))) for _ in range(3)]
    plans = {f"t{i}": rng.uniform(10, 1000) for i in range(rng.randint(1, 12))}
    capable = {t: rng.choice(kinds) for t in plans}
    assert capable_bound(plans, capable, len(robots)) == pytest.approx(_brute(plans, capable, robots))
