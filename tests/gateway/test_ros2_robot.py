"""End to end: `tosmnav gateway --driver ros2 --ros2-config FILE` with the knowledge and planner
services, and the stand-in robot (tests/ros2_robot) as its own process on the bus. A delivery
through an elevator and a door: the robot appears only after the task started (the pose comes
from its publisher's cache; the gateway waits and says so), AMCL is silent during one goal (the
states come from Nav2's feedback), the RMF door opens and closes, the lift is called, ridden and
released. Then a goal that does not end is cancelled through the gateway, which cancels it on the
robot."""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest

from schemas import Keys, PlanRequest, TaskKind, decode
from schemas.robot import CancelRequest, RobotState, TaskEvent, TaskEventKind, TaskOutcome, TaskReply
from services.common.client import request
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tests.system.procs import wait_alive

CONFIG = """
[defaults]
pose_wait = 0.2

[robots.kirobot1]
namespace = "/kirobot1"

[rmf]
timeout = 20.0
floors = { "1" = "L1", "2" = "L2", "3" = "L3" }
"""


@pytest.fixture(scope="module")
def paper_db() -> Any:
    from services.knowledge.core import KnowledgeCore
    from tests.gateway.fixtures import paper_turtle

    return KnowledgeCore(paper_turtle(), site_name="paper").ondemand("kirobot1")


def _spawn(tmp: Path, name: str, *argv: str) -> subprocess.Popen[bytes]:
    with open(tmp / f"{name}.log", "ab") as log:
        return subprocess.Popen([sys.executable, "-m", "tosmnav", name, *argv], stdout=log, stderr=subprocess.STDOUT)


def _stop(proc: subprocess.Popen[Any], timeout: float = 20.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


class StandIn:
    """The stand-in robot's process: its JSON lines in a queue, commands to its stdin."""

    def __init__(self, ep: str, x: float, y: float) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "tests.ros2_robot", "--connect", ep, "--x", str(x),
                                      "--y", str(y), "--steps", "8"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)
        self.lines: queue.Queue[dict[str, Any]] = queue.Queue()
        self.seen: list[dict[str, Any]] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(json.loads(line))

    def until(self, pred: Any, timeout: float = 30.0) -> dict[str, Any]:
        while True:
            e = self.lines.get(timeout=timeout)
            self.seen.append(e)
            if pred(e):
                return e

    def say(self, cmd: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(cmd + "\n")
        self.proc.stdin.flush()
        self.until(lambda e: e == {"event": "ok", "cmd": cmd})

    def drain(self) -> list[dict[str, Any]]:
        while not self.lines.empty():
            self.seen.append(self.lines.get())
        return self.seen

    def close(self) -> int:
        assert self.proc.stdin is not None
        self.proc.stdin.close()  # its end of input: it undeclares and exits 0
        try:
            return self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()


def test_a_delivery_through_an_elevator_and_a_door_then_a_cancel(tmp_path: Path, paper_db: Any) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    (tmp_path / "robots.toml").write_text(CONFIG)
    keys = Keys()
    procs = [_spawn(tmp_path, "knowledge", "--listen", ep)]
    procs += [_spawn(tmp_path, "planner", "--connect", ep),
              _spawn(tmp_path, "gateway", "--driver", "ros2", "--ros2-config", str(tmp_path / "robots.toml"),
                     "--connect", ep)]
    robot: StandIn | None = None
    events: queue.Queue[TaskEvent] = queue.Queue()
    states: list[RobotState] = []
    try:
        with open_session(ZenohSettings(connect=(ep,))) as s:
            for name, proc in zip(("knowledge", "planner", "gateway"), procs, strict=True):
                wait_alive(s, keys, name, timeout=120, proc=proc)
            subs = [s.declare_subscriber(keys.robot("kirobot1", "events"),
                                         lambda x: events.put(decode(x.payload.to_bytes(), TaskEvent))),
                    s.declare_subscriber(keys.robot("kirobot1", "state"),
                                         lambda x: states.append(decode(x.payload.to_bytes(), RobotState)))]

            def until(kind: TaskEventKind, action: str = "", timeout: float = 60.0) -> TaskEvent:
                while True:
                    e = events.get(timeout=timeout)
                    if e.kind is kind and (not action or e.action == action):
                        return e

            reply = request(s, keys.robot("kirobot1", "task"), PlanRequest(
                robot="kirobot1", task=TaskKind.DELIVERY, stuff="stuff1", goal="room311", request_id="d1"),
                TaskReply, 30.0)
            assert reply.accepted, reply
            until(TaskEventKind.ACTION_STARTED, "move_to")  # the gateway waits: there is no robot yet
            c11 = next(p for p in paper_db.places if p.name == "corridor11")
            robot = StandIn(ep, c11.x, c11.y)
            robot.until(lambda e: e["event"] == "ready")
            robot.say("silent")  # AMCL quiet during the first goal
            done = until(TaskEventKind.FINISHED, timeout=120)
            assert done.result is not None and done.result.outcome is TaskOutcome.SUCCEEDED, done

            # the door is let close after the last move: that request may still be on its way
            robot.until(lambda e: e["event"] == "door" and e["mode"] == 0)
            seen = robot.drain()
            goals = [e for e in seen if e["event"] == "goal"]
            room311 = next(p for p in paper_db.places if p.name == "room311")
            assert (goals[-1]["x"], goals[-1]["y"]) == (room311.x, room311.y)
            assert all(g["key"].startswith("0/kirobot1/navigate_to_pose/_action/send_goal/"
                                           "nav2_msgs::action::dds_::NavigateToPose_SendGoal_/RIHS01_") for g in goals)
            assert len({g["seq"] for g in goals}) == len(goals)
            assert [(e["door"], e["mode"]) for e in seen if e["event"] == "door"] == \
                [("hingeddoor302", 2), ("hingeddoor302", 0)]  # opened, then let close behind the robot
            lifts = [(e["lift"], e["type"], e["floor"], e["session"]) for e in seen if e["event"] == "lift"]
            assert lifts[0] == ("elevator2", 1, "L1", "kirobot1") and ("elevator2", 1, "L3", "kirobot1") in lifts
            assert lifts[-1][:2] == ("elevator2", 0)  # the session ended after leaving the cabin
            silent = [(e["x"], e["y"]) for e in seen if e["event"] == "feedback" and e["silent"]]
            # AMCL never published these points: a state there came from Nav2's feedback
            assert silent and any((st.x, st.y) in silent for st in states), "no state from Nav2's feedback"
            assert any(st.floor == 3 and st.place == "room311" for st in states)

            # a goal that does not end: the task's cancel reaches Nav2 as a cancel_goal
            robot.say("stall")
            reply = request(s, keys.robot("kirobot1", "task"), PlanRequest(
                robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor33", request_id="g2"), TaskReply, 30.0)
            assert reply.accepted, reply
            robot.until(lambda e: e["event"] == "goal" and e["stall"])
            robot.until(lambda e: e["event"] == "feedback")
            cancel = request(s, keys.robot("kirobot1", "cancel"), CancelRequest(robot="kirobot1", task_id="g2"),
                             TaskReply, 30.0)
            assert cancel.accepted, cancel
            assert robot.until(lambda e: e["event"] == "cancel") == {"event": "cancel", "ok": True, "hash_ok": True}
            end = until(TaskEventKind.FINISHED)
            assert end.result is not None and end.result.outcome is TaskOutcome.CANCELLED, end
            for sub in subs:
                sub.undeclare()
    finally:
        codes = [robot.close() if robot is not None else 0] + [_stop(p) for p in reversed(procs)]
    log = (tmp_path / "gateway.log").read_text()
    assert codes == [0, 0, 0, 0], log[-3000:]
    assert "waiting for the robot's pose" in log and "is AMCL running" in log
