"""Which read replica a client asks (services/common/replica_reads.py), over real liveliness tokens:
replicas come and go with their tokens, each robot has one replica while any is live (its
rendezvous owner), and one that let a read time out is passed over for `suspect_s`, then used again."""

from __future__ import annotations

from typing import Any

from schemas import Keys
from schemas.replica import REPLICA_SERVICE
from services.common.replica_reads import ReplicaReads
from services.domain.rendezvous import owner

ROBOTS = ("kirobot1", "nrlab02_1", "nrlab04_1", "smartcookie1")


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _wait_live(reads: ReplicaReads, want: tuple[str, ...]) -> None:
    with reads._cond:
        assert reads._cond.wait_for(lambda: tuple(sorted(reads._live)) == want, 20), reads.live()


def test_replicas_follow_their_tokens_and_a_timed_out_one_is_passed_over(
        server_session: Any, client_session: Any, keys: Keys) -> None:
    clock = Clock()
    reads = ReplicaReads(client_session, keys, suspect_s=10.0, clock=clock)
    try:
        assert reads.choose("kirobot1") is None  # no replica: the primary
        a = server_session.liveliness().declare_token(keys.alive(REPLICA_SERVICE, "rep-a"))
        b = server_session.liveliness().declare_token(keys.alive(REPLICA_SERVICE, "rep-b"))
        assert reads.wait(2, 20)
        _wait_live(reads, ("rep-a", "rep-b"))
        assert {r: reads.choose(r) for r in ROBOTS} == {r: owner(r, ("rep-a", "rep-b")) for r in ROBOTS}
        assert reads.ondemand_key("rep-a", "kirobot1") == f"{keys.namespace}/knowledge/replica/rep-a/ondemand/kirobot1"
        reads.timed_out("rep-a")
        assert all(reads.choose(r) == "rep-b" for r in ROBOTS) and reads.live() == ("rep-a", "rep-b")
        clock.now += 10.5  # past suspect_s: asked again (a slow replica is not dropped for good)
        assert {reads.choose(r) for r in ROBOTS} == {owner(r, ("rep-a", "rep-b")) for r in ROBOTS}
        b.undeclare()
        _wait_live(reads, ("rep-a",))
        assert all(reads.choose(r) == "rep-a" for r in ROBOTS)
        a.undeclare()
        _wait_live(reads, ())
        assert reads.choose("kirobot1") is None
    finally:
        reads.undeclare()
