"""The reservation table: one robot per resource, all-or-nothing chains in ticket order, no deadlock."""

from __future__ import annotations

import heapq
import random

import pytest

from services.dispatcher.reservations import ReservationTable, Ticket


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _table() -> tuple[ReservationTable, Clock]:
    c = Clock()
    return ReservationTable(clock=c), c


def test_crossed_chains_that_deadlock_per_resource_queues_are_served_in_order() -> None:
    tab, clock = _table()
    a = tab.request("a", {"X"}, expected=10, timeout=100)
    b = tab.request("b", {"X", "Y"}, expected=10, timeout=100)  # waits for X
    c = tab.request("c", {"Y", "X"}, expected=10, timeout=100)  # waits behind b
    d = tab.request("d", {"Y"}, expected=10, timeout=100)  # Y is free, but b asked for it first
    assert a.granted_at == 0 and b.granted_at is None and c.granted_at is None and d.granted_at is None
    assert "X held by a" in b.reason and "1 request(s) ahead" in c.reason and "(b" in d.reason
    clock.t = 10
    assert [t.robot for t in tab.release("a")] == ["b"]
    clock.t = 20
    assert [t.robot for t in tab.release("b")] == ["c"]  # c is before d on Y
    clock.t = 30
    assert [t.robot for t in tab.release("c")] == ["d"]


def test_a_robot_asks_only_while_holding_nothing() -> None:
    tab, _ = _table()
    tab.request("a", {"X"}, expected=1, timeout=1)
    with pytest.raises(ValueError, match="still holds X"):
        tab.request("a", {"Y"}, expected=1, timeout=1)
    tab.release("a", {"X"})
    tab.request("a", {"Y"}, expected=1, timeout=1)
    with pytest.raises(ValueError, match="does not hold"):
        tab.release("b", {"Y"})


def test_timeout_withdraws_with_the_reason() -> None:
    tab, clock = _table()
    tab.request("a", {"elevator1"}, expected=60, timeout=100)
    b = tab.request("b", {"elevator1", "doorway101"}, expected=30, timeout=20)
    clock.t = 19
    assert tab.expire() == []
    clock.t = 20
    [gone] = tab.expire()
    assert gone is b and "elevator1 held by a since 0 s" in b.withdrawn and b.granted_at is None
    assert not tab.waiting and tab.held_by("b") == []


def test_expected_wait_counts_holders_and_the_queue() -> None:
    tab, clock = _table()
    assert tab.expected_wait({"elevator1"}) == (0.0, "")
    tab.request("a", {"elevator1"}, expected=40, timeout=999)
    tab.request("b", {"elevator1"}, expected=25, timeout=999)
    clock.t = 10
    wait, why = tab.expected_wait({"elevator1"})
    assert wait == pytest.approx(40 + 25 - 10) and "held by a" in why and "b queued" in why
    assert tab.expected_wait({"elevator2"}) == (0.0, "")  # the other car is free: a plan can take it


@pytest.mark.parametrize("seed", range(60))
def test_random_fleets_never_deadlock_never_share_and_keep_ticket_order(seed: int) -> None:
    rng = random.Random(seed)
    tab, clock = _table()
    resources = [f"r{i}" for i in range(rng.randint(1, 5))]
    robots = [f"bot{i}" for i in range(rng.randint(2, 8))]
    todo = {r: rng.randint(1, 5) for r in robots}  # chains each robot will ask for
    events: list[tuple[float, int, str, str]] = []  # (time, order, kind, robot)
    n = 0
    for r in robots:
        heapq.heappush(events, (rng.uniform(0, 5), n := n + 1, "ask", r))
    tickets = []
    held_for: dict[str, float] = {}

    def granted(ts: list[Ticket]) -> None:
        nonlocal n
        for t in ts:
            heapq.heappush(events, (clock.t + held_for[t.robot], n := n + 1, "leave", t.robot))

    while events:
        clock.t, _, kind, robot = heapq.heappop(events)
        if kind == "ask":
            held_for[robot] = rng.uniform(0.5, 4)
            t = tab.request(robot, rng.sample(resources, rng.randint(1, len(resources))), expected=held_for[robot],
                            timeout=1e9)
            tickets.append(t)
            if t.granted_at is not None:
                granted([t])
        else:
            granted(tab.release(robot))
            todo[robot] -= 1
            if todo[robot]:
                heapq.heappush(events, (clock.t + rng.uniform(0, 3), n := n + 1, "ask", robot))
        # one robot per resource, always
        assert len({h.resource for h in tab.holds.values()}) == len(tab.holds)
        # no deadlock: whoever waits, waits for someone who holds something (and will leave)
        assert not tab.waiting or tab.holds
    assert all(t.granted_at is not None for t in tickets) and not tab.waiting and not tab.holds
    for a in tickets:  # fairness: a later ticket never gets a shared resource before an earlier one
        for b in tickets:
            if a.number < b.number and a.resources & b.resources:
                assert a.granted_at is not None and b.granted_at is not None and a.granted_at <= b.granted_at
