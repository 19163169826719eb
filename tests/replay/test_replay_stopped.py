"""Replay and the reader processes: queries the recorded service stopped (time limit, a reader that
died) are left out, their outcome was the machine's and replaying them in-process would run them
without a limit; rows of a query without ORDER BY compare as a multiset (a reader's copy of the
store gives them in another order than the store itself)."""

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


def test_rows_of_a_query_without_order_by_compare_as_a_multiset() -> None:
    import json

    from schemas import Keys, QueryTap
    from services.common.bus import Reply
    from tosmnav.replay_check import _unordered, compare

    def rows(*names: str) -> Reply:
        body = {"head": {"vars": ["r"]}, "results": {"bindings": [{"r": {"type": "literal", "value": n}}
                                                                   for n in names]}}
        return Reply(ok=True, payload=json.dumps(body).encode(), encoding="application/sparql-results+json")

    # the reader processes hold copies of the store whose rows come in another order
    assert compare(rows("a", "b"), rows("b", "a"), unordered=True) is None
    assert compare(rows("a", "b"), rows("b", "a")) is not None
    assert compare(rows("a", "b"), rows("a", "c"), unordered=True) is not None  # other rows still differ
    keys = Keys("tosm")
    q = lambda text: QueryTap(qid="k1-1", key=keys.sparql, parameters="", payload=text, encoding="", service="knowledge")  # noqa: E731
    assert _unordered(q(b"SELECT ?r WHERE { ?r ?p ?o }"), keys)
    assert not _unordered(q(b"SELECT ?r WHERE { ?r ?p ?o } order  by ?r"), keys)
