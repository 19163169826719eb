"""The console's live Foxglove server, read by a plain WebSocket client speaking Foxglove's
protocol: every JSON channel (the bus's messages) decodes and validates against the JSON Schema it
advertises; the protobuf channels (/viz/map/places, /tf, /log) decode with the schemas they
advertise; a task's whole run is there, from robot poses to the fleet's final event."""

from __future__ import annotations

import base64
import json
import struct
import time
from typing import Any

import httpx
import jsonschema

from tests.console.conftest import Site
from tests.console.wsclient import WebSocket
from tests.ux.test_foxglove import _decoder


class _Schema:
    def __init__(self, name: str, data: bytes) -> None:
        self.name, self.data, self.encoding = name, data, "protobuf"


def test_a_live_session_decodes_channel_by_channel(site: Site) -> None:
    ws = WebSocket("127.0.0.1", site.foxglove_port, "foxglove.sdk.v1, foxglove.websocket.v1")
    try:
        channels: dict[int, dict[str, Any]] = {}
        subs: dict[int, int] = {}
        got: dict[str, list[bytes]] = {}
        task_id = ""
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            op, data = ws.recv()
            if op == 1:
                msg = json.loads(data)
                if msg.get("op") == "advertise":
                    new = []
                    for ch in msg["channels"]:
                        channels[ch["id"]] = ch
                        subs[len(subs) + 1] = ch["id"]
                        new.append({"id": len(subs), "channelId": ch["id"]})
                    ws.send_text(json.dumps({"op": "subscribe", "subscriptions": new}))
                    if not task_id and any(c["topic"] == "/viz/map/places" for c in channels.values()):
                        # subscribed to the map: now a task, so that poses, events and logs flow
                        rep = httpx.post(site.url + "/api/tasks", json={"task": "guidance", "robot": "nrlab04_1",
                                                                        "goal": "corridor12"}, timeout=120).json()
                        assert rep["status"] == "assigned", rep
                        task_id = rep["task_id"]
                continue
            assert data[0] == 0x01, data[:1]  # message data
            sub_id, _ts = struct.unpack_from("<IQ", data, 1)
            topic = channels[subs[sub_id]]["topic"]
            got.setdefault(topic, []).append(data[13:])
            final = f"/{site.keys.namespace}/fleet/events/{task_id}"
            if task_id and any(json.loads(p).get("final") for p in got.get(final, [])) and "/log" in got:
                break
        assert task_id, f"no map channel advertised: {sorted(c['topic'] for c in channels.values())}"
        by_topic = {c["topic"]: c for c in channels.values()}
        ns = site.keys.namespace
        assert f"/{ns}/robot/nrlab04_1/state" in got and f"/{ns}/robot/nrlab04_1/events" in got, sorted(got)
        assert f"/{ns}/fleet/events/{task_id}" in got, sorted(got)
        json_topics = [t for t in got if by_topic[t]["encoding"] == "json"]
        assert {f"/{ns}/robot/nrlab04_1/state", f"/{ns}/fleet/events/{task_id}"} <= set(json_topics)
        for t in json_topics:
            ch = by_topic[t]
            schema = json.loads(ch["schema"])
            for payload in got[t]:
                doc = json.loads(payload)
                jsonschema.validate(doc, schema)
                assert doc["_type"] == ch["schemaName"]
        states = [json.loads(p)["state"] for p in got[f"/{ns}/fleet/events/{task_id}"]]
        assert states[-1] == "succeeded", states
        for topic in ("/viz/map/places", "/tf", "/log", "/viz/robots/nrlab04_1"):
            ch = by_topic[topic]
            assert ch["encoding"] == "protobuf" and ch["schemaEncoding"] == "protobuf"
            cls = _decoder(_Schema(ch["schemaName"], base64.b64decode(ch["schema"])))
            decoded = [cls.FromString(p) for p in got[topic]]
            assert decoded, topic
        places = _decoder(_Schema(by_topic["/viz/map/places"]["schemaName"],
                                  base64.b64decode(by_topic["/viz/map/places"]["schema"]))).FromString(got["/viz/map/places"][-1])
        assert any(e.id == "place/corridor12" for e in places.entities)
        tf_cls = _decoder(_Schema(by_topic["/tf"]["schemaName"], base64.b64decode(by_topic["/tf"]["schema"])))
        frames = {t.child_frame_id for p in got["/tf"] for t in tf_cls.FromString(p).transforms}
        assert "nrlab04_1" in frames
        log_cls = _decoder(_Schema(by_topic["/log"]["schemaName"], base64.b64decode(by_topic["/log"]["schema"])))
        assert any(task_id in log_cls.FromString(p).message for p in got["/log"])
    finally:
        ws.close()
