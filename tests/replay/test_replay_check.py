"""Replay checks: golden recordings replay to zero differences; an altered reply is caught."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer

from schemas import PlanReply, ReplyTap, decode, encode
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
