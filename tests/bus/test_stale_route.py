"""A client that was asking `plan/<robot>` while the robot's owner changed still gets its plans.

With Zenoh 1.10.2 in peer mode, a session that asks a key while the queryable on it moves from one
peer to another (the new one declared, then the old one undeclared) can go on finding no queryable
on that exact key, while a fresh session, and the same session asking `<key>/**`, reach the new
one. A planner replica joining moves robots exactly so; `request_plan` falls back to the shared
`plan` key on every empty answer, so such a client is still answered. The test moves 32 robots'
keys while a client asks them, then asks every robot with `request_plan`.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from schemas import Keys, PlanReply, PlanRequest, PlanStatus, TaskKind, decode, encode
from services.common.bus import msgpack_encoding
from services.common.client import request_plan
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import wait_linked

ROBOTS = tuple(f"r{i}" for i in range(32))


def _answer(who: str) -> Any:
    import zenoh

    def on_query(query: Any) -> None:
        req = decode(query.payload.to_bytes(), PlanRequest)
        rep = PlanReply(status=PlanStatus.SOLVED_OPTIMAL, robot=req.robot, task=req.task, reason=who)
        query.reply(query.key_expr, encode(rep), encoding=zenoh.Encoding(msgpack_encoding(rep.TYPE)))

    return on_query


def _req(robot: str) -> PlanRequest:
    return PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal="corridor11")


def test_a_client_asking_while_owners_change_is_still_answered(
        endpoint: str, server_session: Any, client_session: Any, keys: Keys) -> None:
    import zenoh

    enc = zenoh.Encoding(msgpack_encoding(PlanRequest.TYPE))
    with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as a:
        wait_linked(a, server_session)
        old = {r: a.declare_queryable(keys.plan_robot(r), _answer("a"), complete=True) for r in ROBOTS}
        shared = a.declare_queryable(keys.plan, _answer("a-shared"), complete=True)
        try:
            for r in ROBOTS:  # the client sees every robot's owner
                assert request_plan(client_session, keys, _req(r), 5.0).reason == "a"
            stop = threading.Event()

            def ask(part: tuple[str, ...]) -> None:
                while not stop.is_set():
                    for r in part:
                        list(client_session.get(keys.plan_robot(r), payload=encode(_req(r)), encoding=enc,
                                                timeout=5.0))

            askers = [threading.Thread(target=ask, args=(ROBOTS[i::4],)) for i in range(4)]
            for t in askers:
                t.start()
            with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as b:
                try:
                    wait_linked(b, server_session)
                    moved = ROBOTS[::2]
                    new = {r: b.declare_queryable(keys.plan_robot(r), _answer("b"), complete=True) for r in moved}
                    for r in moved:  # the old owner lets go once the new one serves (as a joining replica)
                        old.pop(r).undeclare()
                    time.sleep(1.0)
                finally:
                    stop.set()
                    for t in askers:
                        t.join(10.0)
                stale = [r for r in moved if not list(client_session.get(keys.plan_robot(r), payload=encode(_req(r)),
                                                                         encoding=enc, timeout=5.0))]
                answers = {r: request_plan(client_session, keys, _req(r), 5.0).reason for r in ROBOTS}
                # every robot answered: the moved ones by the new owner, or by the shared key where
                # the client's route to their key went stale; the others by their owner
                for r in ROBOTS:
                    want = ("a-shared",) if r in stale else (("b",) if r in moved else ("a",))
                    assert answers[r] in want, (r, answers[r], stale)
                for q in new.values():
                    q.undeclare()
        finally:
            shared.undeclare()
            for q in old.values():
                q.undeclare()
