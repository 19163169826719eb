"""`tosmnav info FILE.mcap`: a recording's channels with counts, its span, and the tasks it saw end."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from schemas import Keys, encode
from schemas.fleet import FleetEvent, FleetTaskState
from schemas.robot import TaskEvent, TaskEventKind, TaskOutcome, TaskResult
from services.common.recorder import McapRecorder
from tosmnav.cmd_info import summary

GOLDEN = Path(__file__).parents[1] / "replay" / "golden" / "paper_flows.mcap"


def test_the_golden_recording() -> None:
    lines = summary(GOLDEN)
    assert lines[0].startswith(f"{GOLDEN}: 87 messages over ") and "namespace tosm" in lines[0]
    assert lines[1] == "channels (34):"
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
