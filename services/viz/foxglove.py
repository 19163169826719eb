"""Visualization channels in Foxglove's own schemas, beside the msgpack channels of a recording.

Foxglove does not decode msgpack, so a recording also carries `/viz/...` channels that it opens
without plugins: the explicit model as `foxglove.SceneUpdate` (places as filled polygons at their
floor's height, containers outlined, objects as cubes, doors coloured by state, labels), the blocked
places, each robot's current plan as a line through place centroids (from PlanReply or
BehaviorSequence), and robot poses as `foxglove.PoseInFrame` (from the gateway's RobotState, and from
ROBOT_LOCATED changes at the place's centroid).

Encoding: protobuf. The `foxglove-sdk` package builds the messages (`foxglove.messages.*`, encoded
by its Rust core) and carries each schema as a protobuf FileDescriptorSet (`get_schema()`); the
SDK's own MCAP writer (`foxglove.open_mcap`) owns its file and cannot add channels to one that our
`mcap.writer.Writer` owns, so `VizWriter` registers those schemas and channels on our writer.
Protobuf rather than JSON: it is what the SDK emits, the schema is exact (no hand-kept JSON Schema),
and the messages are smaller.

The converter learns geometry from the traffic (on-demand database replies) unless it is given a
model, so a recorder needs no site. Every viz topic starts with `/viz/`; replay re-publishes only
`<namespace>/...` topics and `replay --check` reads only `<namespace>/_tap/...`, so both ignore them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from typing import Any

import foxglove.messages as fm

from schemas import (
    BehaviorSequence,
    ChangeKind,
    DecodeError,
    MapChanged,
    OnDemandDatabase,
    PlaceInfo,
    PlanReply,
    ReplyTap,
)
from schemas.codec import decode_any
from schemas.robot import RobotState

from .render import SiteModel, centroid_of, merge_databases, place_colour, plan_track

__all__ = ["VizMessage", "VIZ_PREFIX", "FoxgloveViz", "VizWriter", "map_scene", "is_viz_topic"]

VIZ_PREFIX = "/viz/"
VizMessage = tuple[str, str, str, bytes, str, bytes]  # topic, schema name, schema encoding, schema data,
#                                                       message encoding, data
_PLAN_COLOURS = ((0.1, 0.35, 0.8, 1.0),)


def is_viz_topic(topic: str) -> bool:
    return topic.startswith(VIZ_PREFIX)


def _msg(topic: str, value: Any) -> VizMessage:
    schema = type(value).get_schema()
    return (topic, schema.name, schema.encoding, bytes(schema.data), "protobuf", bytes(value.encode()))


def _ts(ns: int) -> fm.Timestamp:
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _rgba(bgr: tuple[int, int, int], a: float = 1.0) -> fm.Color:
    return fm.Color(r=bgr[2] / 255, g=bgr[1] / 255, b=bgr[0] / 255, a=a)


def _triangulate(poly: Sequence[tuple[float, float]]) -> list[tuple[int, int, int]]:
    """Ear clipping of a simple polygon (either winding)."""
    idx = list(range(len(poly)))
    area = sum(poly[i][0] * poly[(i + 1) % len(poly)][1] - poly[(i + 1) % len(poly)][0] * poly[i][1] for i in idx)
    sign = 1.0 if area >= 0 else -1.0
    out: list[tuple[int, int, int]] = []

    def inside(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> bool:
        d = [(b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]),
             (c[0] - b[0]) * (p[1] - b[1]) - (c[1] - b[1]) * (p[0] - b[0]),
             (a[0] - c[0]) * (p[1] - c[1]) - (a[1] - c[1]) * (p[0] - c[0])]
        return all(x * sign >= 0 for x in d)

    guard = 0
    while len(idx) > 3 and guard < 10_000:
        guard += 1
        for k in range(len(idx)):
            i, j, m = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = poly[i], poly[j], poly[m]
            cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
            if cross * sign <= 0:
                continue
            if any(inside(poly[q], a, b, c) for q in idx if q not in (i, j, m)):
                continue
            out.append((i, j, m))
            idx.pop(k)
            break
        else:
            break  # degenerate: give up on the rest
    if len(idx) == 3:
        out.append((idx[0], idx[1], idx[2]))
    return out


@dataclasses.dataclass
class FoxgloveViz:
    """Converts decoded bus messages to Foxglove visualization messages. Not thread-safe: the
    recorder's single writer thread calls it."""

    model: SiteModel | None = None
    frame_id: str = "map"
    _dbs: dict[str, OnDemandDatabase] = dataclasses.field(default_factory=dict)
    _blocked: set[str] = dataclasses.field(default_factory=set)
    _door_state: dict[str, str] = dataclasses.field(default_factory=dict)

    # ------------------------------------------------------------------ the map
    def map_scene(self, log_time_ns: int = 0) -> list[VizMessage]:
        """The explicit model: `/viz/map/places` and `/viz/map/objects` (empty without a model)."""
        m = self.model
        if m is None:
            return []
        ts = _ts(log_time_ns)
        places = [e for p in m.places if (e := self._place_entity(m, p, ts)) is not None]
        objects = [self._object_entity(o, ts) for o in m.objects if o.x is not None and o.y is not None]
        return [_msg(VIZ_PREFIX + "map/places", fm.SceneUpdate(entities=places)),
                _msg(VIZ_PREFIX + "map/objects", fm.SceneUpdate(entities=objects)),
                self._blocked_scene(ts)]

    def _z(self, p: PlaceInfo) -> float:
        return float(p.z or 0.0)

    def _place_entity(self, m: SiteModel, p: PlaceInfo, ts: fm.Timestamp) -> fm.SceneEntity | None:
        if not p.boundary:
            return None
        z = self._z(p)
        pts = [fm.Point3(x=x, y=y, z=z) for x, y in p.boundary]
        outline = fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineLoop, thickness=0.05, points=pts,
                                   color=fm.Color(r=0.25, g=0.25, b=0.25, a=1.0))
        cx, cy = centroid_of(p)
        meta = [fm.KeyValuePair(key="classes", value=",".join(p.classes)),
                fm.KeyValuePair(key="inside", value=",".join(p.inside))]
        if not p.is_leaf:
            return fm.SceneEntity(timestamp=ts, frame_id=self.frame_id, id=f"place/{p.name}", metadata=meta,
                                  lines=[outline])
        tri = [fm.Point3(x=p.boundary[i][0], y=p.boundary[i][1], z=z - 0.01)
               for t in _triangulate(p.boundary) for i in t]
        fill = fm.TriangleListPrimitive(points=tri, color=_rgba(place_colour(m, p), 0.8))
        label = fm.TextPrimitive(pose=fm.Pose(position=fm.Vector3(x=cx, y=cy, z=z + 0.3),
                                              orientation=fm.Quaternion(w=1.0)),
                                 billboard=True, font_size=12.0, scale_invariant=True,
                                 color=fm.Color(r=0.1, g=0.1, b=0.1, a=1.0), text=p.name)
        return fm.SceneEntity(timestamp=ts, frame_id=self.frame_id, id=f"place/{p.name}", metadata=meta,
                              triangles=[fill], lines=[outline], texts=[label])

    def _object_entity(self, o: Any, ts: fm.Timestamp) -> fm.SceneEntity:
        door = any(k.endswith("Door") or k == "Gate" for k in o.classes)
        state = self._door_state.get(o.name, o.state)
        colour = {"open": (0.15, 0.65, 0.15), "closed": (0.85, 0.1, 0.1)}.get(state or "", (0.95, 0.65, 0.0)) \
            if door else (0.3, 0.3, 0.35)
        size = fm.Vector3(x=0.3, y=0.3, z=2.0) if door else fm.Vector3(x=0.5, y=0.5, z=0.5)
        cube = fm.CubePrimitive(pose=fm.Pose(position=fm.Vector3(x=o.x, y=o.y, z=float(o.z or 0.0)),
                                             orientation=fm.Quaternion(w=1.0)),
                                size=size, color=fm.Color(r=colour[0], g=colour[1], b=colour[2], a=1.0))
        meta = [fm.KeyValuePair(key="classes", value=",".join(o.classes)),
                fm.KeyValuePair(key="inside", value=o.inside or "")]
        if state:
            meta.append(fm.KeyValuePair(key="state", value=state))
        return fm.SceneEntity(timestamp=ts, frame_id=self.frame_id, id=f"object/{o.name}", metadata=meta,
                              cubes=[cube])

    def _blocked_scene(self, ts: fm.Timestamp) -> VizMessage:
        m = self.model
        ents = []
        for name in sorted(self._blocked):
            p = m.place(name) if m else None
            if p is None:
                continue
            x, y = centroid_of(p)
            xs, ys = [q[0] for q in p.boundary] or [x], [q[1] for q in p.boundary] or [y]
            cube = fm.CubePrimitive(pose=fm.Pose(position=fm.Vector3(x=x, y=y, z=self._z(p) + 0.5),
                                                 orientation=fm.Quaternion(w=1.0)),
                                    size=fm.Vector3(x=max(xs) - min(xs) or 1.0, y=max(ys) - min(ys) or 1.0, z=1.0),
                                    color=fm.Color(r=0.9, g=0.0, b=0.0, a=0.5))
            ents.append(fm.SceneEntity(timestamp=ts, frame_id=self.frame_id, id=f"blocked/{name}", cubes=[cube]))
        # replace the whole set: delete all, then add the current ones
        return _msg(VIZ_PREFIX + "map/blocked", fm.SceneUpdate(
            deletions=[fm.SceneEntityDeletion(timestamp=ts, type=fm.SceneEntityDeletionType.All)], entities=ents))

    # ------------------------------------------------------------------ traffic
    def viz_messages(self, topic: str, message: Any, log_time_ns: int = 0) -> list[VizMessage]:
        """Viz messages for one decoded bus message on `topic` (taps are unwrapped)."""
        if isinstance(message, ReplyTap):
            if not message.ok or not message.payload:
                return []
            try:
                inner = decode_any(message.payload)
            except DecodeError:
                return []  # SPARQL JSON and other non-message replies
            return self.viz_messages(message.key, inner, log_time_ns)
        ts = _ts(log_time_ns)
        if isinstance(message, OnDemandDatabase):
            return self._learn(message, log_time_ns)
        if isinstance(message, PlanReply | BehaviorSequence):
            return [self._plan(message.robot, message.behaviors, ts)]
        if isinstance(message, MapChanged):
            return self._changes(message, ts)
        if isinstance(message, RobotState):
            return [self._pose(message.robot, message.x, message.y, message.z, message.yaw, ts)]
        return []

    def _learn(self, db: OnDemandDatabase, log_time_ns: int) -> list[VizMessage]:
        old = self._dbs.get(db.robot)
        if old is not None and old.revision == db.revision:
            return []
        self._dbs[db.robot] = db
        before = self.model
        merged = merge_databases([*([] if before is None else [_as_db(before)]), db])
        self.model = merged
        self._blocked |= {p.name for p in db.places if p.blocked}
        if before is not None and {p.name for p in before.places} >= {p.name for p in db.places}:
            return []  # nothing new to draw
        return self.map_scene(log_time_ns)

    def _changes(self, ev: MapChanged, ts: fm.Timestamp) -> list[VizMessage]:
        out: list[VizMessage] = []
        blocked_changed = False
        for c in ev.changes:
            if c.kind is ChangeKind.PLACE_BLOCKED:
                self._blocked.add(c.subject)
                blocked_changed = True
            elif c.kind is ChangeKind.PLACE_CLEARED:
                self._blocked.discard(c.subject)
                blocked_changed = True
            elif c.kind is ChangeKind.DOOR_STATE and c.state:
                self._door_state[c.subject] = c.state
                obj = next((o for o in (self.model.objects if self.model else ()) if o.name == c.subject), None)
                if obj is not None:
                    out.append(_msg(VIZ_PREFIX + "map/objects", fm.SceneUpdate(entities=[self._object_entity(obj, ts)])))
            elif c.kind is ChangeKind.ROBOT_LOCATED and c.place and self.model is not None:
                p = self.model.place(c.place)
                if p is not None:
                    x, y = centroid_of(p)
                    out.append(self._pose(c.subject, x, y, self._z(p), 0.0, ts))
        if blocked_changed:
            out.append(self._blocked_scene(ts))
        return out

    def _plan(self, robot: str, behaviors: Iterable[Sequence[str]], ts: fm.Timestamp) -> VizMessage:
        track = plan_track(behaviors)
        m = self.model
        pts = []
        for name in track.places:
            p = m.place(name) if m else None
            if p is not None:
                x, y = centroid_of(p)
                pts.append(fm.Point3(x=x, y=y, z=self._z(p) + 0.2))
        colour = _PLAN_COLOURS[0]
        line = fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, thickness=0.3, points=pts,
                                color=fm.Color(r=colour[0], g=colour[1], b=colour[2], a=colour[3]))
        ent = fm.SceneEntity(timestamp=ts, frame_id=self.frame_id, id=f"plan/{robot}", lines=[line],
                             metadata=[fm.KeyValuePair(key="places", value=" ".join(track.places))])
        return _msg(f"{VIZ_PREFIX}plan/{robot}", fm.SceneUpdate(entities=[ent]))

    def _pose(self, robot: str, x: float, y: float, z: float, yaw: float, ts: fm.Timestamp) -> VizMessage:
        import math

        q = fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
        return _msg(f"{VIZ_PREFIX}robots/{robot}", fm.PoseInFrame(
            timestamp=ts, frame_id=self.frame_id, pose=fm.Pose(position=fm.Vector3(x=x, y=y, z=z), orientation=q)))


def _as_db(m: SiteModel) -> OnDemandDatabase:
    return OnDemandDatabase(robot="", robot_classes=(), revision=0, velocity=0.0, places=m.places,
                            objects=m.objects, connections=m.connections)


def map_scene(model: SiteModel, log_time_ns: int = 0) -> list[VizMessage]:
    """One-shot: the explicit model of `model` as viz messages (write them once, at the start)."""
    return FoxgloveViz(model=model).map_scene(log_time_ns)


class VizWriter:
    """Adds viz messages to an MCAP file that an `mcap.writer.Writer` owns (schemas and channels are
    registered on first use, on the same writer as the msgpack channels)."""

    def __init__(self, writer: Any) -> None:
        self._writer = writer
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.count = 0

    def write(self, messages: Iterable[VizMessage], log_time_ns: int) -> None:
        for topic, sname, senc, sdata, menc, data in messages:
            sid = self._schemas.get(sname)
            if sid is None:
                sid = self._schemas[sname] = self._writer.register_schema(sname, senc, sdata)
            ch = self._channels.get(topic)
            if ch is None:
                ch = self._channels[topic] = self._writer.register_channel(topic, menc, sid, {"tosmnav.viz": "1"})
            self._writer.add_message(ch, log_time=log_time_ns, data=data, publish_time=log_time_ns)
            self.count += 1
