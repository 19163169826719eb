"""The load benches' clients (`bench.bench_load.drive`): chains of requests over a real Zenoh link.

Each client has one request in flight and sends its next from the reply's end. Every request the
queryables answered is counted once, a robot key that nobody serves falls back to the shared key,
a reply the bench cannot read is an error and its client goes on, and with no queryable at all the
drive still ends at its time.
"""

from __future__ import annotations

import collections
import contextlib
import threading
import time
from collections.abc import Iterator
from typing import Any

from bench.bench_load import drive
from schemas import Keys, PlanReply, PlanRequest, PlanStatus, decode, encode
from services.common.bus import msgpack_encoding
from tests.conftest import wait_queryable

SERVED = ("r0", "r1", "r2", "r3")
ROBOTS = (*SERVED, "r4")  # r4: no queryable on its own key


class Server:
    """Answers PlanRequests, counting each query it got by (key, robot asked for)."""

    def __init__(self, reply: bytes | None = None) -> None:
        self.got: collections.Counter[tuple[str, str]] = collections.Counter()
        self.lock = threading.Lock()
        self.reply = reply

    def __call__(self, query: Any) -> None:
        import zenoh

        req = decode(query.payload.to_bytes(), PlanRequest)
        with self.lock:
            self.got[(str(query.key_expr), req.robot)] += 1
        rep = PlanReply(status=PlanStatus.SOLVED_OPTIMAL, robot=req.robot, task=req.task)
        query.reply(query.key_expr, self.reply if self.reply is not None else encode(rep),
                    encoding=zenoh.Encoding(msgpack_encoding(rep.TYPE)))


@contextlib.contextmanager
def _served(session: Any, keys: Keys, server: Server, client: Any) -> Iterator[None]:
    """`server` on SERVED's keys and the shared key while the block runs (the client sees them)."""
    qs = [session.declare_queryable(keys.plan_robot(r), server, complete=True) for r in SERVED]
    qs.append(session.declare_queryable(keys.plan, server, complete=True))
    try:
        for r in SERVED:
            wait_queryable(client, keys.plan_robot(r))
        wait_queryable(client, keys.plan)
        yield
    finally:
        for q in qs:
            q.undeclare()


def test_each_robot_asks_its_own_plans_and_every_answer_is_counted_once(
        server_session: Any, client_session: Any, keys: Keys) -> None:
    server = Server()
    with _served(server_session, keys, server, client_session):
        res = drive(client_session, keys.plan, clients=99, seconds=1.0, robot_key=keys.plan_robot,
                    robots=ROBOTS, per_robot=True)
    assert res["clients"] == len(ROBOTS)  # one per robot, whatever `clients` says
    assert res["error_count"] == 0, res["errors"]
    assert res["answered"] > 50
    assert res["statuses"] == {"solved_optimal": res["answered"]}
    # every query the server got was answered and counted, once
    assert sum(server.got.values()) == res["answered"]
    for robot in SERVED:  # a served robot's requests went to its own key only
        assert server.got[(keys.plan_robot(robot), robot)] > 0
        assert server.got[(keys.plan, robot)] == 0
    # r4's requests found no queryable on its key and were asked again on the shared key
    assert server.got[(keys.plan, "r4")] > 0
    assert res["fell_back"] == server.got[(keys.plan, "r4")]
    assert set(res["fell_back_robots"]) == {"r4"}
    assert res["seconds"] < 5.0


def test_clients_for_any_robot_spread_over_the_robots(server_session: Any, client_session: Any, keys: Keys) -> None:
    server = Server()
    with _served(server_session, keys, server, client_session):
        res = drive(client_session, keys.plan, clients=3, seconds=1.0, robot_key=keys.plan_robot, robots=SERVED)
    assert res["clients"] == 3
    assert res["error_count"] == 0 and res["fell_back"] == 0
    assert sum(server.got.values()) == res["answered"]
    assert {robot for (_key, robot) in server.got} == set(SERVED)


def test_a_reply_the_bench_cannot_read_is_an_error_and_the_client_goes_on(
        server_session: Any, client_session: Any, keys: Keys) -> None:
    server = Server(reply=b"\x81\xa5_type\xa3Odd")  # a msgpack map that is not a PlanReply
    with _served(server_session, keys, server, client_session):
        res = drive(client_session, keys.plan, clients=2, seconds=0.5, robot_key=keys.plan_robot, robots=SERVED)
    assert res["answered"] == 0
    assert res["errors"]["client_ValueError"] == sum(server.got.values())
    assert res["errors"]["client_ValueError"] > 10  # each client asked again after each unreadable reply
    assert res["seconds"] < 5.0


def test_with_no_queryable_the_drive_still_ends_at_its_time(client_session: Any, keys: Keys) -> None:
    t0 = time.perf_counter()
    res = drive(client_session, keys.plan, clients=2, seconds=0.5, robot_key=keys.plan_robot, robots=SERVED)
    assert time.perf_counter() - t0 < 5.0
    assert res["answered"] == 0
    assert res["errors"].get("no_reply", 0) > 0
    assert res["errors"].get("unfinished_clients", 0) == 0
    assert res["fell_back"] == res["errors"]["no_reply"]  # each asked on its robot's key, then on the shared key
