"""One sample of every robot gateway message (schemas/robot.py)."""

from __future__ import annotations

from typing import Any

from schemas.robot import (
                           CancelRequest,
                           EventStatus,
                           RobotState,
                           TaskEvent,
                           TaskEventKind,
                           TaskOutcome,
                           TaskReply,
                           TaskResult,
                           WorldAck,
                           WorldEvent,
                           WorldEventKind,
)

ROBOT_SAMPLES: list[Any] = [
    RobotState(robot="nrlab04_1", x=74.0, y=30.5, z=0.0, yaw=1.5708, place="road2", floor=0, sim_time=321.5),
    TaskReply(robot="nrlab04_1", task_id="nrlab04_1-1", accepted=True),
    CancelRequest(robot="nrlab04_1", task_id="nrlab04_1-1"),
    TaskEvent(robot="nrlab04_1", task_id="nrlab04_1-1", seq=42, kind=TaskEventKind.FINISHED, sim_time=639.2, round=1,
              status=EventStatus.SUCCEEDED, final=True,
              result=TaskResult(robot="nrlab04_1", task_id="nrlab04_1-1", outcome=TaskOutcome.SUCCEEDED, place="road17",
                                behaviors_done=(("goto_place", "nrlab04_1", "road2", "road8"),), plans=2, replans=1,
                                planned_duration=567.5, sim_duration=639.2, lost_time=15.0,
                                failures=(("blocked", "road3"),))),
    WorldEvent(kind=WorldEventKind.PLACE_BLOCKED, subject="road3", at=200.0, source="scenario"),
    WorldAck(applied=True, events=1),
]
