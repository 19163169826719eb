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

import threading
import time
from typing import Any

import foxglove

from schemas import Message
from services.viz.bus_json import bus_views
from services.viz.foxglove import FoxgloveViz, VizMessage
from services.viz.render import SiteModel

__all__ = ["FoxgloveLive"]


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

    def __init__(self, host: str, port: int, *, name: str = "tosmnav", tls: tuple[bytes, bytes] | None = None) -> None:
        self.context = foxglove.Context()
        self._lock = threading.Lock()
        self._viz = FoxgloveViz()
        self._channels: dict[str, foxglove.Channel] = {}
        self.server = foxglove.start_server(name=name, host=host, port=port, context=self.context,
                                            server_listener=_Listener(self),
                                            tls_cert=tls[0] if tls else None, tls_key=tls[1] if tls else None)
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
            self._log_viz([*self._viz.viz_messages(key, msg, ns), *bus_views(key, msg, ns)], ns)

    def stop(self) -> None:
        self.server.stop()
