"""The saturated-elevator bench (bench/fleet_queue.py) on the dispatcher's reservation table."""

from __future__ import annotations

from bench.fleet_queue import elevator_queue, spread


def test_a_quiet_elevator_has_no_timeouts_and_the_rule_changes_nothing() -> None:
    kept, anew = elevator_queue(3, seed=1), elevator_queue(3, seed=1, grace=-1.0)
    assert kept["timeouts"] == anew["timeouts"] == 0
    assert kept == anew and kept["trips"] > 20


def test_at_a_saturated_elevator_keeping_the_place_shortens_the_longest_wait() -> None:
    for seed in (1, 2, 3):
        kept, anew = elevator_queue(15, seed=seed), elevator_queue(15, seed=seed, grace=-1.0)
        assert kept["trips"] == anew["trips"]  # the same work done: only who waits how long differs
        assert anew["timeouts"] > 0 and kept["timeouts"] > 0
        assert spread(kept["waits"])["wait_max_s"] < spread(anew["waits"])["wait_max_s"]


def test_spread() -> None:
    assert spread([]) == {"wait_p50_s": 0, "wait_p90_s": 0, "wait_max_s": 0}
    assert spread([float(x) for x in range(11)]) == {"wait_p50_s": 5, "wait_p90_s": 9, "wait_max_s": 10}
