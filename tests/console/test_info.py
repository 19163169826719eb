"""`tosmnav info FILE.mcap`: a recording's channels with counts, its span, and the tasks it saw end."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader

from schemas import Keys, encode
from schemas.fleet import FleetEvent, FleetTaskState
from schemas.robot import TaskEvent, TaskEventKind, TaskOutcome, TaskResult
from services.common.recorder import McapRecorder
from tosmnav.cmd_info import summary

GOLDEN = Path(__file__).parents[1] / "replay" / "golden" / "paper_flows.mcap"


def test_the_golden_recording() -> None:
    lines = summary(GOLDEN)
    with GOLDEN.open("rb") as f:  # what the file itself holds, read by mcap's own reader
        reader = make_reader(f)
        held = sum(1 for _ in reader.iter_messages())
        channels = len(reader.get_summary().channels)  # type: ignore[union-attr]
    assert lines[0].startswith(f"{GOLDEN}: {held} messages over ") and "namespace tosm" in lines[0]
    assert lines[1] == f"channels ({channels}):"
    assert any(ln.split() == ["8", "tosm/_tap/query/planner/plan", "tosm.QueryTap"] for ln in lines)
    assert lines[-1] == "tasks that ended (0):"


def test_tasks_of_a_recording(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    clock = iter(range(10**9, 10**10, 10**9))
    rec = McapRecorder(path, Keys(), clock=lambda: next(clock), metadata={"site": "paper"}, viz=False)
    rec.start()
    result = TaskResult(robot="kirobot1", task_id="t-1", outcome=TaskOutcome.SUCCEEDED, behaviors_done=(("goto_place",),),
                        replans=1, sim_duration=42.0)
    done = TaskEvent(robot="kirobot1", task_id="t-1", seq=9, kind=TaskEventKind.FINISHED, final=True, result=result)
    step = TaskEvent(robot="kirobot1", task_id="t-1", seq=3, kind=TaskEventKind.BEHAVIOR_STARTED)
    fleet = FleetEvent(task_id="t-1", seq=4, state=FleetTaskState.SUCCEEDED, at=50.0, robot="kirobot1", final=True,
                       reason="kirobot1 finished it")
    for topic, msg in (("tosm/robot/kirobot1/events", step), ("tosm/robot/kirobot1/events", done),
                       ("tosm/fleet/events/t-1", fleet)):
        rec.submit(topic, f"application/msgpack;{msg.TYPE}", encode(msg))
    rec.stop()
    out = subprocess.run([sys.executable, "-m", "tosmnav", "info", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert "3 messages over 2.0 s" in lines[0] and "site paper" in lines[0]
    assert lines[-3] == "tasks that ended (2):"
    assert lines[-2].split() == ["t-1", "kirobot1", "succeeded", "(fleet)", "—", "kirobot1", "finished", "it"]
    assert lines[-1].split() == ["t-1", "kirobot1", "succeeded", "1", "behaviors,", "1", "re-plans,", "42", "s", "simulated"]
    missing = subprocess.run([sys.executable, "-m", "tosmnav", "info", str(tmp_path / "none.mcap")],
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and "no recording" in missing.stderr


def test_every_channel_of_a_new_recording_decodes_with_the_schemas_in_the_file(tmp_path: Path) -> None:
    import json

    import jsonschema
    from mcap.reader import make_reader

    from schemas import decode_any
    from schemas.robot import RobotState
    from tests.ux.test_foxglove import _decoder

    path = tmp_path / "viz.mcap"
    rec = McapRecorder(path, Keys(), metadata={"site": "paper"})
    rec.start()
    msgs = (("tosm/robot/kirobot1/state", RobotState(robot="kirobot1", x=1.0, y=2.0, z=0.0, yaw=1.2, place="corridor11")),
            ("tosm/robot/kirobot1/events", TaskEvent(robot="kirobot1", task_id="t-1", seq=1,
                                                     kind=TaskEventKind.FAILURE, reason="corridor12 is blocked")),
            ("tosm/fleet/events/t-1", FleetEvent(task_id="t-1", seq=1, state=FleetTaskState.EXECUTING, at=3.0)))
    for topic, msg in msgs:
        rec.submit(topic, f"application/msgpack;{msg.TYPE}", encode(msg))
    rec.stop()
    seen: dict[str, list[object]] = {}
    with open(path, "rb") as f:
        for schema, channel, m in make_reader(f).iter_messages():
            assert schema is not None, channel.topic
            if channel.message_encoding == "msgpack":
                doc: object = decode_any(m.data)
            elif channel.message_encoding == "json":
                assert schema.encoding == "jsonschema"
                doc = json.loads(m.data)
                jsonschema.validate(doc, json.loads(schema.data))
            else:
                assert channel.message_encoding == "protobuf"
                doc = _decoder(schema).FromString(m.data)
            seen.setdefault(channel.topic, []).append(doc)
    assert {"/tosm/robot/kirobot1/state", "/tosm/robot/kirobot1/events", "/tosm/fleet/events/t-1", "/log", "/tf",
            "/viz/robots/kirobot1"} <= set(seen), sorted(seen)
    assert seen["/tosm/robot/kirobot1/state"][0] == {**json.loads(json.dumps(seen["/tosm/robot/kirobot1/state"][0])),
                                                     "place": "corridor11", "yaw": 1.2}
    logs = [str(getattr(x, "message", "")) for x in seen["/log"]]
    assert logs == ["t-1 failure — corridor12 is blocked", "t-1 executing"]
    tf = seen["/tf"][0]
    assert [t.child_frame_id for t in tf.transforms] == ["kirobot1"]  # type: ignore[attr-defined]
