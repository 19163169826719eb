"""Record all traffic under a namespace to MCAP.

One channel per key expression (topic = key), message encoding from the Zenoh encoding
(`application/msgpack` -> `msgpack`), schema = the message type carried in the encoding's schema
suffix (`application/msgpack;tosm.MapChanged`) with its JSON Schema as the schema data. Deletes go
to the same channel with an empty payload and `kind=delete` in the channel's envelope channel.
Queries and replies arrive as taps (`<ns>/_tap/...`), liveliness changes on `@liveliness/<key>`.

Callbacks only enqueue; one writer thread owns the MCAP writer. Chunks are small so that a recorder
killed with -9 leaves a file readable up to its last complete chunk.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

from mcap.writer import CompressionType, Writer

from schemas import DecodeError, Keys, decode_any
from schemas.jsonschema import schema_for

__all__ = ["McapRecorder", "mcap_encoding", "RecordedSample"]

CHUNK_SIZE = 32 * 1024


def mcap_encoding(zenoh_encoding: str) -> tuple[str, str]:
    """(MCAP message encoding, schema name) of a Zenoh encoding string."""
    mime, _, schema = zenoh_encoding.partition(";")
    mime = mime.strip()
    table = {"application/msgpack": "msgpack", "application/json": "json", "application/cdr": "cdr",
             "application/sparql-results+json": "json"}
    return table.get(mime, mime or "zenoh/bytes"), schema.strip()


class RecordedSample:
    __slots__ = ("log_time", "topic", "encoding", "payload", "kind")

    def __init__(self, log_time: int, topic: str, encoding: str, payload: bytes, kind: str) -> None:
        self.log_time = log_time
        self.topic = topic
        self.encoding = encoding
        self.payload = payload
        self.kind = kind


class McapRecorder:
    """`with McapRecorder(path, keys).attach(session): ...` records until the block ends."""

    def __init__(self, path: Path | str, keys: Keys, *, clock: Callable[[], int] = time.time_ns,
                 metadata: dict[str, str] | None = None, viz: bool = True) -> None:
        self.path = Path(path)
        self.keys = keys
        self.clock = clock
        self.metadata = dict(metadata or {})
        self._queue: queue.Queue[RecordedSample | None] = queue.Queue()
        self._thread: threading.Thread | None = None
        self._subs: list[Any] = []
        self._file: BinaryIO | None = None
        self._writer: Writer | None = None
        self._channels: dict[tuple[str, str, str], int] = {}
        self._schemas: dict[str, int] = {}
        self._seq = 0
        self.count = 0
        self._viz_enabled = viz
        self._viz: Any = None
        self._conv: Any = None
        self._bus_views: Any = None

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in stop()
        self._writer = Writer(self._file, compression=CompressionType.ZSTD, chunk_size=CHUNK_SIZE)
        self._writer.start(profile="", library="tosmnav")
        meta = {"namespace": self.keys.namespace, **self.metadata}
        self._writer.add_metadata("tosmnav", meta)
        if self._viz_enabled:
            # Foxglove's own schemas (protobuf) beside the msgpack channels, so a recording opens in
            # Foxglove without plugins; replay ignores them (their topics start with /viz/)
            # and the bus's messages as JSON, task events as logs, robots as transforms (viz/bus_json.py)
            from services.viz.bus_json import bus_views
            from services.viz.foxglove import FoxgloveViz, VizWriter

            self._bus_views = bus_views
            self._viz = VizWriter(self._writer)
            self._conv = FoxgloveViz()
        self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        self._thread.start()

    def attach(self, session: Any) -> McapRecorder:
        import zenoh

        self.start()

        def on_sample(s: Any) -> None:
            kind = "delete" if s.kind == zenoh.SampleKind.DELETE else "put"
            self.submit(str(s.key_expr), str(s.encoding), s.payload.to_bytes(), kind)

        def on_token(s: Any) -> None:
            alive = s.kind == zenoh.SampleKind.PUT
            self.submit("@liveliness/" + str(s.key_expr), "application/json",
                        json.dumps({"key": str(s.key_expr), "alive": alive}).encode(), "put")

        self._subs.append(session.declare_subscriber(self.keys.all, on_sample))
        self._subs.append(session.liveliness().declare_subscriber(self.keys.all, on_token, history=True))
        return self

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def viz_count(self) -> int:
        """Foxglove view messages written beside the bus samples (`count`)."""
        return self._viz.count if self._viz is not None else 0

    @property
    def written(self) -> int:
        """Every message in the file: the bus samples and the Foxglove views made from them."""
        return self.count + self.viz_count

    def summary(self) -> str:
        return (f"{self.written} messages ({self.count} from the bus"
                + (f", {self.viz_count} Foxglove views" if self.viz_count else "") + ")")

    def submit(self, topic: str, encoding: str, payload: bytes, kind: str = "put") -> None:
        self._queue.put(RecordedSample(self.clock(), topic, encoding, payload, kind))

    def stop(self) -> None:
        for sub in self._subs:
            try:
                sub.undeclare()
            except Exception:  # noqa: BLE001 - the session may already be closed
                pass
        self._subs.clear()
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        if self._writer is not None:
            self._writer.finish()
            self._writer = None
        if self._file is not None:
            self._file.close()
            self._file = None

    # ------------------------------------------------------------------ writer thread
    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            self._write(item)

    def _channel(self, topic: str, encoding: str, kind: str) -> int:
        assert self._writer is not None
        key = (topic, encoding, kind)
        ch = self._channels.get(key)
        if ch is not None:
            return ch
        msg_enc, schema_name = mcap_encoding(encoding)
        schema_id = 0
        if schema_name:
            schema_id = self._schemas.get(schema_name, 0)
            if not schema_id:
                data = schema_for(schema_name)
                schema_id = self._writer.register_schema(schema_name, "jsonschema" if data else "",
                                                         json.dumps(data).encode() if data else b"")
                self._schemas[schema_name] = schema_id
        ch = self._writer.register_channel(topic, msg_enc, schema_id,
                                           {"zenoh.encoding": encoding, "zenoh.kind": kind})
        self._channels[key] = ch
        return ch

    def _write(self, item: RecordedSample) -> None:
        assert self._writer is not None
        ch = self._channel(item.topic, item.encoding, item.kind)
        self._seq += 1
        self._writer.add_message(ch, log_time=item.log_time, data=item.payload, publish_time=item.log_time,
                                 sequence=self._seq)
        self.count += 1
        if self._viz is not None and item.payload and item.encoding.startswith("application/msgpack"):
            try:
                msg = decode_any(item.payload)
            except DecodeError:
                return
            self._viz.write(self._conv.viz_messages(item.topic, msg, item.log_time), item.log_time)
            self._viz.write(self._bus_views(item.topic, msg, item.log_time), item.log_time)
