"""Replay checks: golden recordings replay to zero differences; an altered reply is caught."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer

from schemas import PlanReply, QueryTap, ReplyTap, decode, encode
from tests.replay.flows import GOLDEN, record_flows
from tosmnav.replay_check import check_recording


def test_golden_recordings_replay_without_differences() -> None:
    files = sorted(GOLDEN.glob("*.mcap"))
    assert files, "no golden recordings: python -m tests.replay.flows"
    for path in files:
        result = check_recording(path)
        assert result.differences == (), "\n".join(map(str, result.differences))
        assert result.checked >= 20 and not result.skipped


def test_a_fresh_recording_replays_without_differences(tmp_path: Path) -> None:
    path = tmp_path / "now.mcap"
    assert record_flows(path) > 40
    result = check_recording(path)
    assert result.ok, "\n".join(map(str, result.differences))


DROP = b""  # what `alter` returns to leave a message out


def _rewrite(src: Path, dst: Path, alter: Callable[[str, bytes], bytes | None]) -> int:
    changed = 0
    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        w = Writer(out)
        w.start()
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, msg in reader.iter_messages(log_time_order=True):
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                          schemas.get(channel.schema_id, 0), channel.metadata)
            data = msg.data
            new = alter(channel.topic, data)
            if new == DROP:
                changed += 1
                continue
            if new is not None:
                data, changed = new, changed + 1
            w.add_message(channels[channel.id], log_time=msg.log_time, data=data, publish_time=msg.publish_time)
        for m in reader.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        w.finish()
    return changed


def test_an_altered_reply_is_caught_with_a_readable_diff(tmp_path: Path) -> None:
    src = sorted(GOLDEN.glob("*.mcap"))[0]
    dst = tmp_path / "altered.mcap"
    done: list[float] = []

    def alter(topic: str, data: bytes) -> bytes | None:
        if done or "/_tap/reply/planner/plan" not in topic:
            return None
        tap = decode(data, ReplyTap)
        if not tap.ok:
            return None
        reply = decode(tap.payload, PlanReply)
        forged = PlanReply(**{**reply.__dict__, "duration": reply.duration + 1.0})
        done.append(reply.duration)
        return encode(ReplyTap(**{**tap.__dict__, "payload": encode(forged)}))

    assert _rewrite(src, dst, alter) == 1
    result = check_recording(dst)
    assert len(result.differences) == 1
    (d,) = result.differences
    assert d.key.endswith("planner/plan") and "$.duration" in d.detail
    assert f"{done[0] + 1.0}" in d.detail and f"{done[0]}" in d.detail


def _mid_session(src: Path, dst: Path, revision: int = 21) -> None:
    """The golden recording as if the recorder had joined after `revision` map changes."""
    from schemas import ServiceInfo

    def alter(topic: str, data: bytes) -> bytes | None:
        if "/_tap/reply/" not in topic or "/info/knowledge/" not in topic:
            return None
        tap = decode(data, ReplyTap)
        info = decode(tap.payload, ServiceInfo)
        return encode(ReplyTap(**{**tap.__dict__, "payload": encode(ServiceInfo(**{**info.__dict__,
                                                                                   "revision": revision}))}))

    assert _rewrite(src, dst, alter) >= 1


def test_a_recording_started_mid_session_is_refused_with_the_reason(tmp_path: Path) -> None:
    dst = tmp_path / "late.mcap"
    _mid_session(sorted(GOLDEN.glob("*.mcap"))[0], dst)
    result = check_recording(dst)
    assert not result.ok and result.differences == () and result.checked == 0
    assert "starts mid-session, at knowledge revision 21" in result.refused
    assert "tosmnav record right after" in result.refused


def test_replay_check_exits_3_on_a_recording_it_cannot_check(tmp_path: Path) -> None:
    import subprocess
    import sys

    dst = tmp_path / "late.mcap"
    _mid_session(sorted(GOLDEN.glob("*.mcap"))[0], dst)
    out = subprocess.run([sys.executable, "-m", "tosmnav", "replay", "--check", str(dst)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 3, out
    assert out.stdout == "" and "DIFF" not in out.stderr
    assert out.stderr.startswith(f"tosmnav replay: cannot check {dst}: the recording starts mid-session")


def _sparql_qids(src: Path) -> list[tuple[str, int]]:
    """(instance, number) of the knowledge service's SPARQL queries in `src`, in order."""
    with open(src, "rb") as f:
        qids = [decode(m.data, QueryTap).qid for _s, ch, m in make_reader(f).iter_messages(log_time_order=True)
                if ch.topic.endswith("/_tap/query/knowledge/sparql")]
    return [(q.rpartition("-")[0], int(q.rpartition("-")[2])) for q in qids]


def test_a_read_asked_before_the_recorder_attached_is_skipped_and_a_lost_one_is_a_difference(tmp_path: Path) -> None:
    """A reply whose query the service numbered before the first query in the recording was in flight
    when recording began: skipped. A reply whose query is missing from the middle was lost: a difference."""
    src = sorted(GOLDEN.glob("*.mcap"))[0]
    qids = _sparql_qids(src)
    assert len(qids) >= 3, qids
    (instance, first), (_i, middle) = qids[0], qids[len(qids) // 2]

    def drop_up_to_first(topic: str, data: bytes) -> bytes | None:
        """Every query the knowledge process received up to its first SPARQL query, on any key."""
        if "/_tap/query/" not in topic:
            return None
        head, _, n = decode(data, QueryTap).qid.rpartition("-")
        return DROP if head == instance and int(n) <= first else None

    early = tmp_path / "early.mcap"
    assert _rewrite(src, early, drop_up_to_first) >= 1
    result = check_recording(early)
    assert result.differences == (), "\n".join(map(str, result.differences))
    assert any(k.endswith("knowledge/sparql") for k in result.skipped), result.skipped

    def drop_middle(topic: str, data: bytes) -> bytes | None:
        if topic.endswith("/_tap/query/knowledge/sparql") and decode(data, QueryTap).qid.endswith(f"-{middle}"):
            return DROP
        return None

    lost = tmp_path / "lost.mcap"
    assert _rewrite(src, lost, drop_middle) == 1
    (d,) = check_recording(lost).differences
    assert d.key.endswith("knowledge/sparql") and "without its query" in d.detail
