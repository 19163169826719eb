"""Planner load sharing with real processes: a router, a knowledge service and two planner replicas.

Every request on the shared `plan` is answered exactly once and served by its robot's owner (the
rendezvous owner over the live replica tokens), whichever replica Zenoh handed it to; the taps
(`<ns>/_tap/reply/planner/...`, each with the serving instance in its qid) say who served what.
Killing one replica (SIGKILL) moves its robots to the survivor within the liveliness lease, and
later requests for every robot are answered there.
"""

from __future__ import annotations

import os
import subprocess
import threading
import time
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest

from schemas import Keys, PlanReply, PlanRequest, ReplyTap, TaskKind, decode, encode
from services.common.client import KnowledgeClient
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings, free_endpoint
from services.planner.ownership import assign
from tests.system.procs import spawn, stop, wait_alive

LEASE_MS = 3000
NS = "t_replicas"
KEYS = Keys(NS)


class Taps:
    """The reply taps of the planner's keys: (key, serving instance, robot) in arrival order."""

    def __init__(self, session: Any) -> None:
        self.seen: list[tuple[str, str, str]] = []
        self._cond = threading.Condition()
        self._sub = session.declare_subscriber(f"{NS}/_tap/reply/planner/plan/*", self._on)
        self._sub_shared = session.declare_subscriber(f"{NS}/_tap/reply/planner/plan", self._on)

    def _on(self, sample: Any) -> None:
        tap = decode(sample.payload.to_bytes(), ReplyTap)
        robot = decode(tap.payload, PlanReply).robot if tap.ok else ""
        with self._cond:
            self.seen.append((tap.key, tap.qid.rsplit("-", 1)[0], robot))
            self._cond.notify_all()

    def drain(self, shared: int, owners: dict[str, str], timeout: float = 30.0,
              until: int = 0) -> list[tuple[str, str, str]]:
        """The taps of `shared` requests on `plan` and of the `plan/<robot>` requests they were
        forwarded as (one per `plan` reply by a replica not owning the robot; the two taps come
        from two processes, in either order), or of `until` direct `plan/<robot>` requests."""

        def complete() -> bool:
            plan = [(i, r) for k, i, r in self.seen if k == KEYS.plan]
            forwarded = sum(i != owners[r] for i, r in plan)
            return len(plan) >= shared and len(self.seen) - len(plan) >= max(forwarded, until)

        with self._cond:
            assert self._cond.wait_for(complete, timeout), sorted(Counter(self.seen).items())
            out, self.seen = self.seen, []
            return out


def _replicas(session: Any, want: int, timeout: float = 60.0) -> set[str]:
    """Until exactly `want` replica tokens are live; their instance ids."""
    live: set[str] = set()
    cond = threading.Condition()
    import zenoh

    def on_token(s: Any) -> None:
        with cond:
            inst = str(s.key_expr).rsplit("/", 1)[-1]
            (live.add if s.kind == zenoh.SampleKind.PUT else live.discard)(inst)
            cond.notify_all()

    sub = session.liveliness().declare_subscriber(KEYS.planner_replica("*"), on_token, history=True)
    try:
        with cond:
            assert cond.wait_for(lambda: len(live) == want, timeout), live
            return set(live)
    finally:
        sub.undeclare()


def _plan_all(session: Any, robots: tuple[str, ...], per_robot: int) -> dict[str, int]:
    """`per_robot` requests per robot on `plan`, 8 at a time; how many replies each robot got."""

    def one(robot: str) -> tuple[str, int]:
        req = PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal="corridor11")
        replies = list(session.get(KEYS.plan, payload=encode(req), timeout=60.0))
        assert all(r.ok is not None for r in replies), [bytes(r.err.payload.to_bytes()) for r in replies if r.err]
        for r in replies:
            assert decode(r.ok.payload.to_bytes(), PlanReply).robot == robot
        return robot, len(replies)

    counts = dict.fromkeys(robots, 0)
    with ThreadPoolExecutor(8) as pool:
        for robot, n in pool.map(one, [r for r in robots for _ in range(per_robot)]):
            assert n == 1, f"{robot}: {n} replies to one request"
            counts[robot] += n
    return counts


def _owner_counts(taps: list[tuple[str, str, str]], owners: dict[str, str]) -> tuple[dict[str, int], int, int]:
    """Per robot, the requests its owner served (on `plan` or `plan/<robot>`); the `plan` replies;
    the replies by a replica that does not own the robot on its `plan/<robot>` (must be 0)."""
    served = dict.fromkeys(owners, 0)
    shared = wrong = 0
    for key, inst, robot in taps:
        if key == KEYS.plan:
            shared += 1
            served[robot] += inst == owners[robot]
        else:
            robot = key.rsplit("/", 1)[-1]
            if inst == owners[robot]:
                served[robot] += 1
            else:
                wrong += 1
    return served, shared, wrong


@pytest.fixture
def site() -> Iterator[tuple[Any, list[subprocess.Popen[bytes]]]]:
    ep = free_endpoint()
    lease = f"transport/link/tx/lease:{LEASE_MS}"
    zen = ("--namespace", NS, "--cfg", lease)
    router = spawn("router", "--listen", ep, *zen)
    procs = [router]
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_alive(s, KEYS, "router", proc=router)
            procs.append(spawn("knowledge", "--site", "paper", "--mode", "peer", "--connect", ep, *zen))
            procs += [spawn("planner", "--mode", "peer", "--connect", ep, *zen) for _ in range(2)]
            wait_alive(s, KEYS, "knowledge", proc=procs[1])
            yield s, procs
    finally:
        for p in reversed(procs):
            stop(p)


def test_two_replicas_share_robots_answer_once_and_take_over_a_killed_one(
        site: tuple[Any, list[subprocess.Popen[bytes]]]) -> None:
    session, procs = site
    planners = procs[2:]
    host = os.uname().nodename.split(".")[0]
    by_instance = {f"{host}-{p.pid}": p for p in planners}
    taps = Taps(session)
    assert _replicas(session, 2) == set(by_instance)
    robots = KnowledgeClient(session, KEYS, timeout=30.0).robots()
    assert len(robots) == 4
    owners = assign(robots, by_instance)
    for robot in robots:  # each owner has declared its robots' keys (the map's robots, asked at start)
        _wait_reachable(session, KEYS.plan_robot(robot))

    per_robot = 6
    assert _plan_all(session, robots, per_robot) == dict.fromkeys(robots, per_robot)
    served, shared, wrong = _owner_counts(taps.drain(len(robots) * per_robot, owners), owners)
    assert shared == len(robots) * per_robot  # one reply on `plan` per request, none twice
    assert wrong == 0
    assert served == dict.fromkeys(robots, per_robot)  # every request served by its robot's owner

    # SIGKILL the replica owning the most robots: the survivor takes them within the lease
    victim = max(by_instance, key=lambda i: sum(o == i for o in owners.values()))
    (survivor,) = set(by_instance) - {victim}
    by_instance[victim].kill()
    by_instance[victim].wait(10)
    t0 = time.monotonic()
    assert _replicas(session, 1, timeout=LEASE_MS / 1e3 + 10) == {survivor}
    took = time.monotonic() - t0
    assert took < LEASE_MS / 1e3 + 2, f"the killed replica's token went after {took:.1f} s"
    moved = sorted(r for r, o in owners.items() if o == victim)
    for robot in moved:  # the survivor declares the moved robots' keys (nobody else can answer them)
        _wait_reachable(session, KEYS.plan_robot(robot))
        req = PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal="corridor11")
        (r,) = list(session.get(KEYS.plan_robot(robot), payload=encode(req), timeout=60.0))
        assert r.ok is not None and decode(r.ok.payload.to_bytes(), PlanReply).robot == robot
    took = time.monotonic() - t0
    assert took < LEASE_MS / 1e3 + 5, f"the killed replica's robots moved after {took:.1f} s"
    direct = taps.drain(0, {}, until=len(moved))
    assert sorted((k.rsplit("/", 1)[-1], i) for k, i, _r in direct) == [(r, survivor) for r in moved]
    assert _plan_all(session, robots, 2) == dict.fromkeys(robots, 2)
    after = taps.drain(len(robots) * 2, dict.fromkeys(robots, survivor))
    assert {inst for _key, inst, _robot in after} == {survivor}
    served, shared, wrong = _owner_counts(after, dict.fromkeys(robots, survivor))
    assert (shared, wrong) == (len(robots) * 2, 0)


def _wait_reachable(session: Any, key: str) -> None:
    from services.common.matching import wait_queryable

    wait_queryable(session, key, timeout=60.0)
