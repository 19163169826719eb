"""Read MCAP recordings (also those whose recorder was killed) and re-publish them."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader

__all__ = ["Recorded", "read_recording", "read_metadata", "republish"]


class Recorded:
    __slots__ = ("log_time", "topic", "encoding", "kind", "data", "schema")

    def __init__(self, log_time: int, topic: str, encoding: str, kind: str, data: bytes, schema: str) -> None:
        self.log_time = log_time
        self.topic = topic
        self.encoding = encoding
        self.kind = kind
        self.data = data
        self.schema = schema


def _iter(path: Path) -> Iterator[tuple[Any, Any, Any]]:
    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            yield from reader.iter_messages(log_time_order=True)
            return
        except (McapError, EOFError, ValueError, AssertionError):
            pass
    # No summary (the recorder was killed): salvage every complete chunk, in file order.
    with open(path, "rb") as f:
        try:
            yield from NonSeekingReader(f).iter_messages(log_time_order=False)
        except (McapError, EOFError, ValueError, AssertionError):
            return


def read_recording(path: Path | str) -> list[Recorded]:
    out = []
    for schema, channel, msg in _iter(Path(path)):
        meta = channel.metadata or {}
        out.append(Recorded(msg.log_time, channel.topic, meta.get("zenoh.encoding", channel.message_encoding),
                            meta.get("zenoh.kind", "put"), bytes(msg.data), schema.name if schema else ""))
    out.sort(key=lambda r: r.log_time)
    return out


def read_metadata(path: Path | str) -> dict[str, str]:
    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            for m in reader.iter_metadata():
                if m.name == "tosmnav":
                    return dict(m.metadata)
        except (McapError, EOFError, ValueError, AssertionError):
            pass
    with open(path, "rb") as f:
        try:
            from mcap.records import Metadata
            from mcap.stream_reader import StreamReader

            for rec in StreamReader(f, skip_magic=False).records:
                if isinstance(rec, Metadata) and rec.name == "tosmnav":
                    return dict(rec.metadata)
        except (McapError, EOFError, ValueError, AssertionError):
            pass
    return {}


def is_data_plane(topic: str, namespace: str) -> bool:
    return topic.startswith(namespace + "/") and not topic.startswith(f"{namespace}/_tap/")


def republish(session: Any, path: Path | str, namespace: str, *, speed: float | None = 1.0,
              sleep: Callable[[float], None] = time.sleep) -> int:
    """Re-publish puts and deletes with their original spacing divided by `speed` (None: at once)."""
    import zenoh

    items = [r for r in read_recording(path) if is_data_plane(r.topic, namespace)]
    if not items:
        return 0
    t0 = items[0].log_time
    start = time.monotonic()
    for r in items:
        if speed:
            due = (r.log_time - t0) / 1e9 / speed
            lag = due - (time.monotonic() - start)
            if lag > 0:
                sleep(lag)
        if r.kind == "delete":
            session.delete(r.topic)
        else:
            session.put(r.topic, r.data, encoding=zenoh.Encoding(r.encoding),
                        congestion_control=zenoh.CongestionControl.BLOCK)
    return len(items)
