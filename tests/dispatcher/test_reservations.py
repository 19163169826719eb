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


def test_asking_again_soon_after_a_timeout_keeps_the_place_in_the_queue() -> None:
    tab, clock = _table()
    tab.request("a", {"elevator1"}, expected=100, timeout=999)
    b = tab.request("b", {"elevator1", "doorway1"}, expected=50, timeout=20)
    c = tab.request("c", {"elevator1"}, expected=50, timeout=999)
    clock.t = 20
    [gone] = tab.expire()
    assert gone is b and [t.robot for t in tab.waiting] == ["c"]
    clock.t = 25  # b re-planned and still needs the elevator (from another doorway)
    b2 = tab.request("b", {"elevator1", "doorway2"}, expected=50, timeout=999)
    assert b2.number > c.number and b2.rank == b.rank < c.rank  # a new ticket with the old place
    assert b2.asked == 0 and [t.robot for t in tab.waiting] == ["b", "c"]
    assert "held by a" in b2.reason and "request(s) ahead" not in b2.reason and "1 request(s) ahead for the same resources (b)" in c.reason
    assert tab.expected_wait({"elevator1"})[0] == pytest.approx(100 + 50 + 50 - 25)
    clock.t = 100
    assert [t.robot for t in tab.release("a")] == ["b"]  # before c, who asked after b first did
    clock.t = 150
    assert [t.robot for t in tab.release("b")] == ["c"]


def test_asking_again_late_or_for_other_resources_or_after_leaving_queues_anew() -> None:
    for late, chain, forget in ((True, {"elevator1"}, False), (False, {"elevator2"}, False),
                                (False, {"elevator1"}, True)):
        tab, clock = _table()
        tab.request("a", {"elevator1", "elevator2"}, expected=100, timeout=999)
        tab.request("b", {"elevator1"}, expected=50, timeout=10)
        c = tab.request("c", {"elevator1", "elevator2"}, expected=50, timeout=999)
        clock.t = 10
        assert [t.robot for t in tab.expire()] == ["b"]
        if forget:
            tab.forget("b")  # it left the bus, or withdrew: what it asks later is a new trip
        clock.t = 10 + (tab.reask_grace + 1 if late else 1)
        b2 = tab.request("b", chain, expected=50, timeout=999)
        assert b2.rank == b2.number > c.rank and [t.robot for t in tab.waiting] == ["c", "b"], (late, chain, forget)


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


@pytest.mark.parametrize("seed", range(40))
def test_random_fleets_that_time_out_and_ask_again_never_deadlock_or_share(seed: int) -> None:
    """Short timeouts, robots asking again (soon or late, for the same chain or another): one robot
    per resource always, whoever waits waits for a holder, the queue in rank order, every trip done."""
    _fleet_with_timeouts(seed)


def test_those_fleets_keep_places_in_the_queue() -> None:
    assert sum(_fleet_with_timeouts(seed) > 0 for seed in range(40)) >= 20  # the rule was exercised


def _fleet_with_timeouts(seed: int) -> int:
    """One random fleet (the checks as it runs); how many asks kept a place."""
    rng = random.Random(seed)
    tab, clock = _table()
    resources = [f"r{i}" for i in range(rng.randint(1, 4))]
    robots = [f"bot{i}" for i in range(rng.randint(2, 7))]
    todo = {r: rng.randint(1, 4) for r in robots}
    events: list[tuple[float, int, str, str]] = []
    n = 0
    for r in robots:
        heapq.heappush(events, (rng.uniform(0, 5), n := n + 1, "ask", r))
    held_for: dict[str, float] = {}
    kept = 0

    def granted(ts: list[Ticket]) -> None:
        nonlocal n
        for t in ts:
            heapq.heappush(events, (clock.t + held_for[t.robot], n := n + 1, "leave", t.robot))

    while events:
        clock.t, _, kind, robot = heapq.heappop(events)
        before = list(tab.waiting)
        for t in tab.expire():  # timed out: ask again, mostly soon, sometimes after the grace
            later = rng.uniform(0, 2) if rng.random() < 0.8 else tab.reask_grace + rng.uniform(1, 5)
            heapq.heappush(events, (clock.t + later, n := n + 1, "ask", t.robot))
        granted([t for t in before if t.granted_at is not None])  # what the expiry freed
        if kind == "ask":
            if tab.held_by(robot) or any(t.robot == robot for t in tab.waiting):
                continue  # an earlier ask of this robot is still going
            held_for[robot] = rng.uniform(0.5, 4)
            t = tab.request(robot, rng.sample(resources, rng.randint(1, len(resources))), expected=held_for[robot],
                            timeout=rng.uniform(1, 6))
            kept += t.rank != t.number
            if t.granted_at is not None:
                granted([t])
        elif kind == "leave":
            granted(tab.release(robot))
            todo[robot] -= 1
            if todo[robot]:
                heapq.heappush(events, (clock.t + rng.uniform(0, 3), n := n + 1, "ask", robot))
        assert len({h.resource for h in tab.holds.values()}) == len(tab.holds)
        assert not tab.waiting or tab.holds
        assert [t.rank for t in tab.waiting] == sorted(t.rank for t in tab.waiting)
        if not events and tab.waiting:  # the last waiters: let time run to their grant or timeout
            heapq.heappush(events, (min(t.deadline for t in tab.waiting), n := n + 1, "tick", ""))
    assert not tab.waiting and not tab.holds and all(v == 0 for v in todo.values())
    return kept
