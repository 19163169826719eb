"""The bus's messages as Foxglove can read them: JSON channels, logs and transforms.

Foxglove cannot decode msgpack, so the live server (services/console) and the recorder give each
data-plane message a JSON twin on `/<key>` (`/tosm/robot/kirobot1/state`), with the type's JSON
Schema (schemas/json) as the channel's schema, so Foxglove can plot and list its fields. Task and
fleet events also become `foxglove.Log` lines on `/log`, robot states `foxglove.FrameTransforms`
(`map` -> robot) on `/tf`. Query and reply taps and sensor frames (images) get no twin: the first
are plumbing, the second are large and have Foxglove's own image types.
"""

from __future__ import annotations

import functools
import json
import math
from typing import Any

import foxglove.messages as fm

from schemas import Message
from schemas.codec import to_wire
from schemas.fleet import FleetEvent
from schemas.jsonschema import schema_for
from schemas.robot import RobotState, TaskEvent

from .foxglove import VizMessage

__all__ = ["bus_views", "jsonable", "message_json", "LOG_TOPIC", "TF_TOPIC"]

LOG_TOPIC, TF_TOPIC = "/log", "/tf"
_SKIP = ("/_tap/", "/sensors/")


def jsonable(value: Any) -> Any:
    """A plain value JSON can carry: non-finite floats become null, bytes their length."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, bytes):
        return {"bytes": len(value)}
    return value


def message_json(msg: Any) -> Any:
    """A message or record as JSON-ready data (its wire form: enums as values, tuples as lists)."""
    return jsonable(to_wire(msg))


def _proto(topic: str, value: Any) -> VizMessage:
    schema = type(value).get_schema()
    return (topic, schema.name, schema.encoding, bytes(schema.data), "protobuf", bytes(value.encode()))


def _ts(ns: int) -> fm.Timestamp:
    return fm.Timestamp(sec=ns // 10**9, nsec=ns % 10**9)


def _log(msg: TaskEvent | FleetEvent, ns: int) -> fm.Log:
    if isinstance(msg, TaskEvent):
        failed = msg.kind.value == "failure" or msg.status.value in ("failed", "no_plan", "unsolvable", "refused")
        text = (f"{msg.task_id} {msg.kind.value}" + (f" {' '.join(msg.behavior)}" if msg.behavior else "")
                + (f" {msg.status.value}" if msg.status.value else "") + (f" — {msg.reason}" if msg.reason else ""))
        return fm.Log(timestamp=_ts(ns), level=fm.LogLevel.Warning if failed else fm.LogLevel.Info, message=text,
                      name=msg.robot, file="", line=0)
    text = f"{msg.task_id} {msg.state.value}" + (f" {msg.robot}" if msg.robot else "") \
        + (f" — {msg.reason}" if msg.reason else "")
    level = fm.LogLevel.Warning if msg.state.value == "failed" else fm.LogLevel.Info
    return fm.Log(timestamp=_ts(ns), level=level, message=text, name="fleet", file="", line=0)


@functools.cache
def _schema_bytes(type_name: str) -> bytes:
    schema = schema_for(type_name)
    return json.dumps(schema).encode() if schema else b""


def bus_views(key: str, msg: Message, log_time_ns: int) -> list[VizMessage]:
    """The JSON twin of one bus message on `key`, and its log line or transform where it has one."""
    if any(s in key for s in _SKIP):
        return []
    out: list[VizMessage] = [("/" + key, msg.TYPE, "jsonschema", _schema_bytes(msg.TYPE), "json",
                              json.dumps(message_json(msg), allow_nan=False).encode())]
    if isinstance(msg, RobotState):
        q = fm.Quaternion(x=0.0, y=0.0, z=math.sin(msg.yaw / 2), w=math.cos(msg.yaw / 2))
        tf = fm.FrameTransform(timestamp=_ts(log_time_ns), parent_frame_id="map", child_frame_id=msg.robot,
                               translation=fm.Vector3(x=msg.x, y=msg.y, z=msg.z), rotation=q)
        out.append(_proto(TF_TOPIC, fm.FrameTransforms(transforms=[tf])))
    elif isinstance(msg, TaskEvent | FleetEvent):
        out.append(_proto(LOG_TOPIC, _log(msg, log_time_ns)))
    return out
