"""The benchmarks' bigger fleets: the paper site's robots copied, each copy like its original."""

from __future__ import annotations

from bench.bench_fleet import robot_copies
from services.knowledge.core import KnowledgeCore


def test_copies_are_added_until_there_are_enough_robots_and_start_where_their_originals_do() -> None:
    turtle, copies = robot_copies("paper", 10)
    kc = KnowledgeCore(turtle, site_name="paper+10")
    names = kc.robots()
    assert copies == 6 and len(names) == 10
    originals = [n for n in names if "_c" not in n]
    assert len(originals) == 4
    for n in names:
        if "_c" in n:
            src = n.split("_c")[0]
            a, b = kc.ondemand(n), kc.ondemand(src)
            assert a.located_at == b.located_at
            assert a.can_working_at == b.can_working_at


def test_no_copies_when_the_site_has_enough() -> None:
    turtle, copies = robot_copies("paper", 3)
    assert copies == 0 and len(KnowledgeCore(turtle, site_name="paper").robots()) == 4
