"""Rendezvous ownership of robots over live planner replicas: one owner each, minimal movement."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from services.planner.ownership import assign, owned_by, owner, weight

names = st.text(alphabet="abcdefghijklmnopqrstuvwxyz0123456789_-.", min_size=1, max_size=12)
robots_st = st.sets(names, min_size=1, max_size=60)
replicas_st = st.sets(names, min_size=1, max_size=8)


@given(robots_st, replicas_st)
def test_every_robot_has_exactly_one_owner_among_the_replicas(robots: set[str], replicas: set[str]) -> None:
    table = assign(robots, replicas)
    assert set(table) == robots
    assert set(table.values()) <= replicas
    # each replica's own view partitions the robots: no robot is owned twice or by nobody
    shares = [owned_by(r, robots, replicas) for r in replicas]
    assert sum(len(s) for s in shares) == len(robots)
    assert set().union(*shares) == robots


@given(robots_st, replicas_st)
def test_the_answer_does_not_depend_on_the_order_replicas_are_listed(robots: set[str], replicas: set[str]) -> None:
    order = sorted(replicas)
    assert assign(robots, order) == assign(robots, list(reversed(order)))


@given(robots_st, st.sets(names, min_size=2, max_size=8), st.data())
def test_removing_a_replica_moves_only_its_robots(robots: set[str], replicas: set[str], data: st.DataObject) -> None:
    gone = data.draw(st.sampled_from(sorted(replicas)))
    before = assign(robots, replicas)
    after = assign(robots, replicas - {gone})
    for robot in robots:
        if before[robot] != gone:
            assert after[robot] == before[robot]
        else:
            assert after[robot] != gone


@given(robots_st, replicas_st, names)
def test_adding_a_replica_moves_robots_only_to_it(robots: set[str], replicas: set[str], new: str) -> None:
    before = assign(robots, replicas)
    after = assign(robots, replicas | {new})
    moved = {r for r in robots if before[r] != after[r]}
    assert all(after[r] == new for r in moved)


@settings(max_examples=20)
@given(st.integers(min_value=1, max_value=7))
def test_adding_one_of_n_plus_one_moves_about_a_share(n: int) -> None:
    robots = [f"robot{i}" for i in range(2000)]
    replicas = {f"host-{i}" for i in range(n)}
    before = assign(robots, replicas)
    after = assign(robots, replicas | {"host-new"})
    moved = sum(before[r] != after[r] for r in robots)
    expected = len(robots) / (n + 1)
    assert 0.75 * expected < moved < 1.25 * expected


def test_no_replica_owns_nothing_and_weights_are_stable() -> None:
    assert owner("kirobot1", ()) is None
    assert assign(["kirobot1"], []) == {}
    # pinned: the same on every host and run (a hash that changed would move every robot at upgrade)
    assert weight("host-1", "kirobot1") == 9777119324539786593
    assert weight("host-1", "kirobot1") != weight("host-1", "kirobot2")
    assert weight("a", "bc") != weight("ab", "c")  # the separator keeps pairs apart


def test_owned_by_counts_me_among_the_replicas() -> None:
    robots = {f"r{i}" for i in range(50)}
    assert owned_by("only", robots, ()) == frozenset(robots)
    mine = owned_by("p1", robots, {"p2"})
    assert mine == owned_by("p1", robots, {"p1", "p2"})
    assert 0 < len(mine) < len(robots)
