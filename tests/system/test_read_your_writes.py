"""A plan asked right after an acknowledged map update is planned on that update (read-your-writes),
under a CPU burner, from two clients at once: CI's quick form of bench/bench_consistency.py (which
runs 5,000 interleavings). Before the planner asked for the change since what it held on every
request, this found stale plans (5 in 600 interleavings on a loaded 2-core machine)."""

from __future__ import annotations

from bench.bench_consistency import CLIENTS, stress


def test_no_plan_is_older_than_the_update_acknowledged_before_it() -> None:
    rounds = 150
    res = stress(rounds, burners=2)
    assert res.errors == []
    assert res.interleavings == rounds * len(CLIENTS)
    assert (res.stale_revision, res.stale_route) == (0, 0)
