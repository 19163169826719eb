"""Replay leaves out queries the recorded service stopped (time limit, a reader that died): their
outcome was the machine's, and replaying them in-process would run them without a limit."""

from __future__ import annotations

from schemas import ErrorCode, ErrorReply, ReplyTap, encode
from tosmnav.replay_check import _stopped


def _tap(code: ErrorCode) -> ReplyTap:
    return ReplyTap(qid="k1-1", key="tosm/knowledge/sparql", ok=False, service="knowledge", seq=3,
                    payload=encode(ErrorReply(code=code, message="x", key="tosm/knowledge/sparql")),
                    encoding="application/msgpack;tosm.ErrorReply")


def test_only_stopped_queries_are_left_out() -> None:
    assert _stopped(_tap(ErrorCode.TIMEOUT)) and _stopped(_tap(ErrorCode.UNAVAILABLE))
    assert not _stopped(_tap(ErrorCode.INVALID_SPARQL)) and not _stopped(_tap(ErrorCode.TOO_LARGE))
    ok = ReplyTap(qid="k1-2", key="tosm/knowledge/sparql", ok=True, payload=b"{}", encoding="application/json",
                  service="knowledge", seq=4)
    assert not _stopped(ok)
