"""MCAP recording: channels per key, schemas from the encoding, salvage after a crash, republish."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from schemas import Keys, MapChanged, ServiceInfo, decode, encode
from services.common.bus import Publisher
from services.common.recorder import McapRecorder
from services.common.replay import read_metadata, read_recording, republish
from tests.conftest import wait_linked, wait_subscriber


def _wait_count(rec: McapRecorder, n: int, timeout: float = 10.0) -> None:
    done = threading.Event()
    # the writer thread counts; poll its counter on an event loop without sleeping blind
    for _ in range(int(timeout / 0.01)):
        if rec.count >= n:
            return
        done.wait(0.01)
    raise TimeoutError(f"recorded {rec.count} of {n}")


def test_records_puts_with_schema_and_liveliness(tmp_path: Path, server_session: Any, client_session: Any,
                                                 keys: Keys) -> None:
    path = tmp_path / "run.mcap"
    rec = McapRecorder(path, keys).attach(client_session)
    wait_subscriber(server_session, keys.events)  # the puts below are sent once
    token = server_session.liveliness().declare_token(keys.alive("knowledge", "i1"))
    pub = Publisher(server_session)
    for rev in range(1, 6):
        pub.put(keys.events, MapChanged(revision=rev))
    _wait_count(rec, 6)
    token.undeclare()
    rec.stop()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: c for c in summary.channels.values()}
        ch = topics[keys.events]
        assert ch.message_encoding == "msgpack"
        schema = summary.schemas[ch.schema_id]
        assert schema.name == "tosm.MapChanged" and schema.encoding == "jsonschema" and b"revision" in schema.data
        assert any(t.startswith("@liveliness/") for t in topics)
    items = [r for r in read_recording(path) if r.topic == keys.events]
    assert [decode(r.data, MapChanged).revision for r in items] == [1, 2, 3, 4, 5]
    assert read_metadata(path)["namespace"] == keys.namespace


def test_a_killed_recorder_leaves_a_readable_file(tmp_path: Path, keys: Keys) -> None:
    path = tmp_path / "killed.mcap"
    rec = McapRecorder(path, keys)
    rec.start()
    payload = encode(ServiceInfo(service="x" * 200, instance="i"))
    n = 3000
    for i in range(n):
        rec.submit(f"{keys.namespace}/k/{i % 7}", "application/msgpack;tosm.ServiceInfo", payload)
    # what kill -9 leaves: the writer never finishes; only what reached the file is there
    rec._queue.put(None)  # noqa: SLF001 - stop the writer thread without finish()
    assert rec._thread is not None  # noqa: SLF001
    rec._thread.join()  # noqa: SLF001
    assert rec._file is not None  # noqa: SLF001
    rec._file.close()  # noqa: SLF001
    salvaged = [r for r in read_recording(path) if r.topic.startswith(keys.namespace + "/")]  # not the JSON twins
    assert 0 < len(salvaged) < n  # complete chunks survive, the open one is lost
    assert all(r.data == payload for r in salvaged)
    assert read_metadata(path)["namespace"] == keys.namespace


def test_republish_is_byte_identical_and_ordered(tmp_path: Path, server_session: Any, client_session: Any,
                                                 keys: Keys, endpoint: str) -> None:
    path = tmp_path / "src.mcap"
    rec = McapRecorder(path, keys)
    rec.start()
    sent = [encode(MapChanged(revision=i)) for i in range(50)]
    for p in sent:
        rec.submit(keys.events, "application/msgpack;tosm.MapChanged", p)
    rec.submit(keys.tap("query", keys.sparql), "application/msgpack;tosm.QueryTap", b"not replayed")
    rec.stop()
    got: list[bytes] = []
    done = threading.Event()

    def on_sample(s: Any) -> None:
        got.append(s.payload.to_bytes())
        if len(got) == len(sent):
            done.set()

    sub = client_session.declare_subscriber(keys.all, on_sample)
    wait_linked(server_session, client_session)
    # a subscriber declared on another session becomes known to the publisher asynchronously
    wait_subscriber(server_session, keys.events)
    n = republish(server_session, path, keys.namespace, speed=None)
    assert n == len(sent)
    assert done.wait(10)
    assert got == sent
    sub.undeclare()


def test_the_count_printed_is_every_message_in_the_file(tmp_path: Path) -> None:
    """The recorder writes Foxglove views beside the bus samples; its total must be the file's."""
    golden = Path(__file__).parents[1] / "replay" / "golden" / "paper_flows.mcap"
    rec = McapRecorder(tmp_path / "again.mcap", Keys(read_metadata(golden).get("namespace", "tosm")))
    rec.start()
    for r in read_recording(golden):
        rec.submit(r.topic, r.encoding, r.data, r.kind)
    rec.stop()
    with open(tmp_path / "again.mcap", "rb") as f:
        in_file = sum(1 for _ in make_reader(f).iter_messages())
    assert rec.viz_count > 0 and rec.count == len(read_recording(golden))
    assert rec.written == in_file == rec.count + rec.viz_count
    assert rec.summary() == f"{in_file} messages ({rec.count} from the bus, {rec.viz_count} Foxglove views)"
