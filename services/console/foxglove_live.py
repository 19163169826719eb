"""A live Foxglove WebSocket server fed from the bus (foxglove-sdk's server; Foxglove connects to
`ws://HOST:PORT`).

Channels:
- the recordings' `/viz/*` channels (protobuf, services/viz/foxglove.py): the explicit model
  (`/viz/map/places`, `/viz/map/objects`, `/viz/map/blocked`), each robot's plan
  (`/viz/plan/<robot>`) and pose (`/viz/robots/<robot>`);
- every bus message the console receives as JSON on its own key (`/<ns>/robot/<robot>/state`,
  `/<ns>/fleet/events/<task>`, ...), with the type's JSON Schema from schemas/json, so Foxglove
  can plot and list them (it cannot decode msgpack);
- `/log`: `foxglove.Log` lines for task and fleet events; `/tf`: `foxglove.FrameTransforms`, one
  frame per robot under `map`.

The map is re-sent whenever a client subscribes to a map channel, so a client that connects late
still sees it. Each server has its own foxglove Context, so two in one process do not share
channels.
"""

from __future__ import annotations

import json
import math
import threading
import time
from typing import Any

import foxglove
import foxglove.messages as fm

from schemas import Message
from schemas.fleet import FleetEvent
from schemas.robot import RobotState, TaskEvent
from services.viz.foxglove import FoxgloveViz, VizMessage
from services.viz.render import SiteModel

from .core import message_json

__all__ = ["FoxgloveLive", "SCHEMA_DIR"]

from pathlib import Path

SCHEMA_DIR = Path(__file__).parents[2] / "schemas" / "json"


def _now_ns() -> int:
    return time.time_ns()


class _Listener(foxglove.ServerListener):
    def __init__(self, owner: FoxgloveLive) -> None:
        self.owner = owner

    def on_subscribe(self, client: Any, channel: Any) -> None:
        if str(channel.topic).startswith("/viz/map/"):
            threading.Thread(target=self.owner.resend_map, daemon=True).start()  # not on the server's thread


class FoxgloveLive:
    """Thread-safe: bus callbacks from many threads call `on_message`."""

    def __init__(self, host: str, port: int, *, name: str = "tosmnav") -> None:
        self.context = foxglove.Context()
        self._lock = threading.Lock()
        self._viz = FoxgloveViz()
        self._channels: dict[str, foxglove.Channel] = {}
        self.server = foxglove.start_server(name=name, host=host, port=port, context=self.context,
                                            server_listener=_Listener(self))
        self.port = int(self.server.port)

    def _channel(self, topic: str, encoding: str, schema_name: str, schema_encoding: str, data: bytes) -> foxglove.Channel:
        ch = self._channels.get(topic)
        if ch is None:
            ch = foxglove.Channel(topic, message_encoding=encoding, context=self.context,
                                  schema=foxglove.Schema(name=schema_name, encoding=schema_encoding, data=data))
            self._channels[topic] = ch
        return ch

    def _log_viz(self, messages: list[VizMessage], ns: int) -> None:
        for topic, sname, senc, sdata, menc, data in messages:
            self._channel(topic, menc, sname, senc, sdata).log(data, log_time=ns)

    def _proto(self, topic: str, value: Any, ns: int) -> None:
        schema = type(value).get_schema()
        self._channel(topic, "protobuf", schema.name, schema.encoding, bytes(schema.data)).log(bytes(value.encode()),
                                                                                                log_time=ns)

    def set_model(self, model: SiteModel) -> None:
        with self._lock:
            self._viz.model = model
            self._log_viz(self._viz.map_scene(_now_ns()), _now_ns())

    def resend_map(self) -> None:
        with self._lock:
            if self._viz.model is not None:
                self._log_viz(self._viz.map_scene(_now_ns()), _now_ns())

    def on_message(self, key: str, msg: Message) -> None:
        ns = _now_ns()
        with self._lock:
            self._log_viz(self._viz.viz_messages(key, msg, ns), ns)
            schema = SCHEMA_DIR / f"{msg.TYPE}.schema.json"
            data = schema.read_bytes() if schema.is_file() and f"/{key}" not in self._channels else b""
            self._channel(f"/{key}", "json", msg.TYPE, "jsonschema", data).log(
                json.dumps(message_json(msg), allow_nan=False).encode(), log_time=ns)
            if isinstance(msg, RobotState):
                q = fm.Quaternion(x=0.0, y=0.0, z=math.sin(msg.yaw / 2), w=math.cos(msg.yaw / 2))
                tf = fm.FrameTransform(timestamp=fm.Timestamp(sec=ns // 10**9, nsec=ns % 10**9), parent_frame_id="map",
                                       child_frame_id=msg.robot, translation=fm.Vector3(x=msg.x, y=msg.y, z=msg.z),
                                       rotation=q)
                self._proto("/tf", fm.FrameTransforms(transforms=[tf]), ns)
            elif isinstance(msg, TaskEvent | FleetEvent):
                self._proto("/log", self._log(msg, ns), ns)

    def _log(self, msg: TaskEvent | FleetEvent, ns: int) -> fm.Log:
        ts = fm.Timestamp(sec=ns // 10**9, nsec=ns % 10**9)
        if isinstance(msg, TaskEvent):
            failed = msg.kind.value == "failure" or msg.status.value in ("failed", "no_plan", "unsolvable", "refused")
            text = f"{msg.task_id} {msg.kind.value}" + (f" {' '.join(msg.behavior)}" if msg.behavior else "") \
                + (f" {msg.status.value}" if msg.status.value else "") + (f" — {msg.reason}" if msg.reason else "")
            return fm.Log(timestamp=ts, level=fm.LogLevel.Warning if failed else fm.LogLevel.Info, message=text,
                          name=msg.robot, file="", line=0)
        text = f"{msg.task_id} {msg.state.value}" + (f" {msg.robot}" if msg.robot else "") \
            + (f" — {msg.reason}" if msg.reason else "")
        level = fm.LogLevel.Warning if msg.state.value == "failed" else fm.LogLevel.Info
        return fm.Log(timestamp=ts, level=level, message=text, name="fleet", file="", line=0)

    def stop(self) -> None:
        self.server.stop()
