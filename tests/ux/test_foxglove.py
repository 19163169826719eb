"""Foxglove channels: every viz message decodes with the protobuf schema embedded in the MCAP file,
carries what the bus said, and replay ignores the channels."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from schemas import DecodeError, PlanReply, ReplyTap
from schemas.codec import decode_any
from services.common.replay import is_data_plane, read_recording
from services.viz.foxglove import VIZ_PREFIX, FoxgloveViz, VizWriter, _triangulate, is_viz_topic, map_scene
from services.viz.render import SiteModel, plan_track
from tosmnav.replay_check import check_recording

GOLDEN = Path(__file__).parents[1] / "replay" / "golden" / "paper_flows.mcap"


def _decoder(schema: Any) -> Any:
    """A message class built from nothing but the schema record of the file."""
    assert schema.encoding == "protobuf"
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    while pending:  # add files once their dependencies are in
        progress = False
        for f in list(pending):
            try:
                pool.Add(f)
            except TypeError:
                continue
            pending.remove(f)
            progress = True
        assert progress, [f.name for f in pending]
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def _read_viz(path: Path) -> list[tuple[str, Any, int]]:
    out: list[tuple[str, Any, int]] = []
    classes: dict[int, Any] = {}
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages(log_time_order=True):
            if not is_viz_topic(channel.topic):
                continue
            assert schema is not None, channel.topic
            assert channel.message_encoding == "protobuf"
            cls = classes.get(schema.id) or classes.setdefault(schema.id, _decoder(schema))
            decoded = cls.FromString(msg.data)
            assert decoded.SerializeToString() == msg.data  # nothing unknown, nothing lost
            out.append((channel.topic, decoded, msg.log_time))
    return out


@pytest.fixture(scope="module")
def augmented(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, FoxgloveViz]:
    """The golden recording of the bus flows, re-written the way the recorder writes, plus the viz
    channels that FoxgloveViz makes from its traffic (no site given: it learns the map)."""
    path = tmp_path_factory.mktemp("fox") / "flows_viz.mcap"
    viz = FoxgloveViz()
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="tosmnav-test")
        with open(GOLDEN, "rb") as g:
            reader = make_reader(g)
            for m in reader.iter_metadata():
                w.add_metadata(m.name, dict(m.metadata))
            channels: dict[int, int] = {}
            schemas: dict[int, int] = {}
            vw = VizWriter(w)
            for schema, channel, msg in reader.iter_messages(log_time_order=True):
                if schema is not None and schema.id not in schemas:
                    schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                if channel.id not in channels:
                    channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                              schemas.get(schema.id, 0) if schema else 0,
                                                              dict(channel.metadata))
                w.add_message(channels[channel.id], log_time=msg.log_time, data=msg.data,
                              publish_time=msg.publish_time, sequence=msg.sequence)
                if channel.message_encoding == "msgpack" and msg.data:
                    try:
                        decoded = decode_any(msg.data)
                    except DecodeError:
                        continue
                    vw.write(viz.viz_messages(channel.topic, decoded, msg.log_time), msg.log_time)
        w.finish()
    return path, viz


def test_every_viz_message_decodes_with_the_embedded_schema(augmented: Any) -> None:
    path, viz = augmented
    msgs = _read_viz(path)
    topics = {t for t, _, _ in msgs}
    assert {VIZ_PREFIX + "map/places", VIZ_PREFIX + "map/objects", VIZ_PREFIX + "plan/nrlab04_1"} <= topics
    assert viz.model is not None
    places = [m for t, m, _ in msgs if t == VIZ_PREFIX + "map/places"]
    last = places[-1]
    drawn = {e.id for e in last.entities}
    assert drawn == {f"place/{p.name}" for p in viz.model.places if p.boundary}
    corridor = next(e for e in last.entities if e.id == "place/corridor11")
    assert len(corridor.triangles[0].points) == 6  # a rectangle is two triangles
    assert corridor.texts[0].text == "corridor11"


def test_plan_lines_follow_the_recorded_plan(augmented: Any) -> None:
    path, viz = augmented
    replies: list[PlanReply] = []
    for r in read_recording(GOLDEN):
        if r.topic.endswith("_tap/reply/planner/plan"):
            tap = decode_any(r.data)
            assert isinstance(tap, ReplyTap)
            if tap.ok:
                reply = decode_any(tap.payload)
                assert isinstance(reply, PlanReply), reply
                replies.append(reply)
    assert replies
    viz_plans: dict[str, set[tuple[tuple[float, float], ...]]] = {}
    for t, m, _ in _read_viz(path):
        if t.startswith(VIZ_PREFIX + "plan/"):
            pts = tuple((p.x, p.y) for p in m.entities[0].lines[0].points)
            viz_plans.setdefault(t.rsplit("/", 1)[1], set()).add(pts)
    expected: dict[str, set[tuple[tuple[float, float], ...]]] = {}
    for reply in replies:
        track = plan_track(reply.behaviors)
        pts = tuple((viz.model.place(n).x, viz.model.place(n).y) for n in track.places)
        expected.setdefault(reply.robot, set()).add(pts)
    assert viz_plans == expected  # one line per plan (an unsolvable plan clears the line)
    assert any(len(p) > 10 for p in expected["nrlab04_1"])


def test_replay_ignores_the_viz_channels(augmented: Any) -> None:
    path, _ = augmented
    assert not any(is_data_plane(r.topic, "tosm") for r in read_recording(path) if is_viz_topic(r.topic))
    plain, with_viz = check_recording(GOLDEN), check_recording(path)
    assert with_viz.ok and with_viz.checked == plain.checked > 0


def test_map_scene_of_the_paper_site(paper_model: SiteModel, tmp_path: Path) -> None:
    msgs = map_scene(paper_model, 1_700_000_000_000_000_000)
    path = tmp_path / "map.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        VizWriter(w).write(msgs, 1_700_000_000_000_000_000)
        w.finish()
    decoded = {t: m for t, m, _ in _read_viz(path)}
    objects = decoded[VIZ_PREFIX + "map/objects"].entities
    assert len(objects) == len(paper_model.objects) == 114
    door = next(e for e in objects if e.id == "object/automaticdoor114")
    assert door.cubes[0].color.r > 0.5 and door.cubes[0].color.g < 0.5  # closed: red
    places = decoded[VIZ_PREFIX + "map/places"].entities
    assert len(places) == 152
    c31 = next(e for e in places if e.id == "place/corridor31")
    assert all(p.z == pytest.approx(8.0 - 0.01) for p in c31.triangles[0].points)  # floor 3 is 8 m up
    assert places[0].timestamp.seconds == 1_700_000_000


def test_blocked_places_and_robot_locations_from_map_events(paper_model: SiteModel) -> None:
    from schemas import ChangeKind, MapChange, MapChanged

    viz = FoxgloveViz(model=paper_model)
    ev = MapChanged(revision=3, changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),
                                         MapChange(kind=ChangeKind.ROBOT_LOCATED, subject="kirobot1",
                                                   place="corridor32")))
    out = {m[0]: m for m in viz.viz_messages("tosm/knowledge/events", ev, 5)}
    assert set(out) == {VIZ_PREFIX + "map/blocked", VIZ_PREFIX + "robots/kirobot1"}
    import foxglove.messages as fm  # the SDK's own classes decode too

    assert out[VIZ_PREFIX + "map/blocked"][1] == fm.SceneUpdate.get_schema().name
    assert out[VIZ_PREFIX + "robots/kirobot1"][1] == fm.PoseInFrame.get_schema().name


def test_robot_state_becomes_a_pose(paper_model: SiteModel, tmp_path: Path) -> None:
    from schemas.robot import RobotState

    state = RobotState(robot="kirobot1", x=20.0, y=12.0, z=8.0, yaw=math.pi / 2, place="corridor31", floor=3)
    msgs = FoxgloveViz(model=paper_model).viz_messages("tosm/robot/kirobot1/state", state, 7)
    path = tmp_path / "pose.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        VizWriter(w).write(msgs, 7)
        w.finish()
    ((topic, pose, _),) = _read_viz(path)
    assert topic == VIZ_PREFIX + "robots/kirobot1"
    assert (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) == (20.0, 12.0, 8.0)
    assert pose.pose.orientation.z == pytest.approx(math.sin(math.pi / 4))
    assert pose.frame_id == "map" and pose.timestamp.nanos == 7


def test_triangulation_covers_a_non_convex_place() -> None:
    ell = ((0.0, 0.0), (4.0, 0.0), (4.0, 1.0), (1.0, 1.0), (1.0, 3.0), (0.0, 3.0))  # area 6
    tris = _triangulate(ell)
    assert len(tris) == 4

    def area(t: tuple[int, int, int]) -> float:
        (ax, ay), (bx, by), (cx, cy) = (ell[i] for i in t)
        return abs((bx - ax) * (cy - ay) - (by - ay) * (cx - ax)) / 2

    assert sum(area(t) for t in tris) == pytest.approx(6.0)
