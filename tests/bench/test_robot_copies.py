"""The benchmarks' bigger fleets: the paper site's robots copied, each copy like its original."""

from __future__ import annotations

from bench.bench_fleet import robot_copies
from services.knowledge.core import KnowledgeCore


def test_copies_are_added_until_there_are_enough_robots_and_start_where_their_originals_do() -> None:
    turtle, kc = robot_copies("paper", 10)
    names = kc.robots()
    assert len(names) == 10 and sorted(KnowledgeCore(turtle, site_name="paper+10").robots()) == sorted(names)
    originals = [n for n in names if "_c" not in n]
    assert len(originals) == 4 and len(names) - len(originals) == 6
    for n in names:
        if "_c" in n:
            src = n.split("_c")[0]
            a, b = kc.ondemand(n), kc.ondemand(src)
            assert a.located_at == b.located_at
            assert a.can_working_at == b.can_working_at


def test_no_copies_when_the_site_has_enough() -> None:
    turtle, kc = robot_copies("paper", 3)
    assert len(kc.robots()) == 4 and "_c" not in turtle
