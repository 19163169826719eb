"""The load's clients read each reply's status from the front of its msgpack map: the same status
as the decoded reply, for every status, and a clear error for what is not a PlanReply."""

from __future__ import annotations

import pytest

from bench.bench_load import reply_status
from schemas import PlanReply, PlanRequest, PlanStatus, TaskKind, UpdateAck, encode


@pytest.mark.parametrize("status", list(PlanStatus))
def test_the_status_read_from_the_front_is_the_decoded_replys(status: PlanStatus) -> None:
    reply = PlanReply(status=status, robot="r1", task=TaskKind.PATROL, behaviors=(("check", "r1", "p1"),) * 40,
                      reason="why", timings_ms={"planning": 1.0})
    assert reply_status(encode(reply)) == status.value


def test_what_is_not_a_plan_reply_is_refused() -> None:
    with pytest.raises(ValueError, match="expected a tosm.PlanReply"):
        reply_status(encode(PlanRequest(robot="r1", task=TaskKind.GUIDANCE, goal="g")))
    with pytest.raises(ValueError, match="expected a tosm.PlanReply"):
        reply_status(encode(UpdateAck(applied=1, revision=2)))


def test_a_reply_without_a_string_status_is_refused() -> None:
    import msgpack

    with pytest.raises(ValueError, match="without a status"):
        reply_status(msgpack.packb({"_type": PlanReply.TYPE, "robot": "r1"}))
    with pytest.raises(ValueError, match="status is a string"):
        reply_status(msgpack.packb({"_type": PlanReply.TYPE, "status": 3}))
