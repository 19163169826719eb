"""The campus run's pure parts: the reservation-overlap count, the task stream, the site's copies
and the memory read from /proc."""

from __future__ import annotations

import os

import pytest

from bench.campus_run import overlaps
from bench.campus_site import CampusFleet, campus_site, task_stream
from bench.procmem import tree_memory
from schemas import TaskKind
from schemas.fleet import ReservationEvent, ReserveStatus, SubmitRequest


def _ev(robot: str, at: float, res: str, released: bool = False,
        status: ReserveStatus = ReserveStatus.GRANTED) -> ReservationEvent:
    return ReservationEvent(robot=robot, ticket=1, status=status, at=at, resources=(res,), released=released)


def test_overlaps_counts_a_grant_while_another_robot_holds_the_place() -> None:
    ok = [_ev("a", 1, "lift"), _ev("a", 2, "lift", released=True), _ev("b", 3, "lift"),
          _ev("c", 3.5, "lift", status=ReserveStatus.WAITING), _ev("b", 4, "lift", released=True),
          _ev("c", 5, "lift"), _ev("d", 5, "door")]
    assert overlaps(ok) == 0
    bad = [_ev("a", 1, "lift"), _ev("b", 2, "lift"), _ev("a", 3, "lift", released=True)]
    assert overlaps(bad) == 1


def _fleet(n: int, pool: int) -> CampusFleet:
    return CampusFleet(robots=[f"r{i}" for i in range(n)], kinds={}, starts={},
                       tasks=[SubmitRequest(task=TaskKind.GUIDANCE, goal="g", id=f"t{i}") for i in range(pool)])


def test_stream_rate_is_per_robot_and_seeded() -> None:
    f = _fleet(20, 400)
    a = task_stream(f, sim_s=3600, interval=600, seed=3)
    assert a == task_stream(f, sim_s=3600, interval=600, seed=3)
    assert 80 <= len(a) <= 160  # 20 robots x 6 tasks each on average
    assert all(0 < x.at < 3600 for x in a) and [x.at for x in a] == sorted(x.at for x in a)
    assert len({x.task.id for x in a}) == len(a)


def test_stream_refuses_a_pool_too_small_and_a_bad_rate() -> None:
    with pytest.raises(ValueError, match="pool"):
        task_stream(_fleet(20, 5), sim_s=3600, interval=600)
    with pytest.raises(ValueError, match="interval"):
        task_stream(_fleet(2, 5), sim_s=3600, interval=0)


def test_copies_are_of_every_kind_and_start_apart() -> None:
    turtle, fleet = campus_site("paper", 12, seed=1, pool=8)
    assert len(fleet.robots) == 12 and len(set(fleet.robots)) == 12
    assert len(set(fleet.kinds.values())) >= 3  # mixed kinds
    copies = [r for r in fleet.robots if "_c" in r]
    assert len({fleet.starts[r] for r in copies}) == len(copies)  # none twice (the paper site has room)
    for r in copies:
        assert f"tosm#{r}> <https://w3id.org/tosmnav/tosm#isLocatedAt> <https://w3id.org/tosmnav/tosm#{fleet.starts[r]}>" \
            in turtle
    assert len(fleet.tasks) == 8 and {t.task for t in fleet.tasks} == set(TaskKind)


def test_memory_of_this_process() -> None:
    m = tree_memory(os.getpid())
    assert m["peak_mb"] >= m["rss_mb"] > 0
    assert tree_memory(2**22 + 12345) == {"peak_mb": 0.0, "rss_mb": 0.0}  # no such process
