"""The dispatcher's request handlers (no bus): bad input is a typed error, never a crash."""

from __future__ import annotations

import pytest

from schemas import DecodeError, Keys, TaskKind, TosmError, decode, encode
from schemas.codec import pack
from schemas.errors import ErrorCode
from schemas.fleet import (
    FleetCancelRequest,
    SubmitReply,
    SubmitRequest,
    SubmitStatus,
    TaskList,
    fleet_key,
)
from services.common.bus import Request, call
from services.dispatcher.handlers import DispatcherHandlers
from tests.dispatcher.test_core import _core


def _handlers() -> tuple[DispatcherHandlers, list[object]]:
    core, _clock = _core()
    ran: list[object] = []
    return DispatcherHandlers(core, Keys("t"), run=ran.append), ran


def test_routes_are_the_fleet_keys() -> None:
    h, _ = _handlers()
    assert set(h.routes()) == {fleet_key("t", k) for k in ("submit", "allocate", "tasks", "cancel")}


def test_a_plain_map_submits_and_lists() -> None:
    h, ran = _handlers()
    rep = h.submit(Request(key="t/fleet/submit", payload=pack({"task": "guidance", "goal": "b"})))
    msg = decode(rep.payload, SubmitReply)
    assert msg.status is SubmitStatus.ASSIGNED and msg.robot == "r0" and len(ran) == 1
    tl = decode(h.tasks(Request(key="t/fleet/tasks")).payload, TaskList)
    assert [t.task_id for t in tl.tasks] == [msg.task_id] and tl.robots == ("r0", "r1")


@pytest.mark.parametrize("payload", [b"", b"\xc1", pack({"task": "fly"}), pack({"goal": "b"}), pack([1, 2]),
                                     pack({"task": "guidance", "goal": "b", "bogus": 1})])
def test_bad_submissions_are_decode_errors(payload: bytes) -> None:
    h, ran = _handlers()
    with pytest.raises(DecodeError):
        h.submit(Request(key="t/fleet/submit", payload=payload))
    reply = call(h.submit, Request(key="t/fleet/submit", payload=payload))  # what the queryable answers
    assert not reply.ok and not ran


def test_unknown_task_cancel_is_not_found() -> None:
    h, _ = _handlers()
    with pytest.raises(TosmError) as ei:
        h.cancel(Request(key="t/fleet/cancel", payload=encode(FleetCancelRequest(task_id="t-7"))))
    assert ei.value.code is ErrorCode.NOT_FOUND


def test_reusing_a_client_id_for_another_task_is_a_bad_request() -> None:
    h, _ = _handlers()
    h.submit(Request(key="t/fleet/submit", payload=encode(SubmitRequest(task=TaskKind.GUIDANCE, goal="b", id="x"))))
    reply = call(h.submit, Request(key="t/fleet/submit",
                                   payload=encode(SubmitRequest(task=TaskKind.GUIDANCE, goal="c", id="x"))))
    assert not reply.ok


def test_allocate_answers_a_batch_from_a_plain_map() -> None:
    from schemas.fleet import AllocateReply

    h, ran = _handlers()
    batch = {"tasks": [{"task": "guidance", "goal": "b", "id": "x"}, {"task": "guidance", "goal": "c"}]}
    rep = decode(h.allocate(Request(key="t/fleet/allocate", payload=pack(batch))).payload, AllocateReply)
    assert sorted(s.task for o in rep.orders for s in o.slots) == ["#1", "x"] and not ran
    assert rep.method.value == "exact" and rep.objective.value == "deadlines_makespan_total"
