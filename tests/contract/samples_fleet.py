"""One sample of every fleet dispatcher message (schemas/fleet.py)."""

from __future__ import annotations

from typing import Any

from schemas import TaskKind
from schemas.fleet import (
    AllocateReply,
    AllocateRequest,
    AllocationMethod,
    Candidate,
    FleetCancelReply,
    FleetCancelRequest,
    FleetEvent,
    FleetTask,
    FleetTaskState,
    Obstacle,
    RobotOrder,
    Slot,
    StateChange,
    StoredFleetTask,
    SubmitReply,
    SubmitRequest,
    SubmitStatus,
    TaskList,
    TasksRequest,
    Unassignable,
)

_SUBMIT = SubmitRequest(task=TaskKind.DELIVERY, goal="corridor32", stuff="stuff1", priority=2, id="order-17",
                        deadline=900.0)
_NO_ROBOT = Candidate(robot="kirobot1", feasible=False, obstacle=Obstacle.AREA, subject="road8",
                      reason="kirobot1 cannot work at goal road8: road8 is outside kirobot1's working area")

FLEET_SAMPLES: list[Any] = [
    _SUBMIT,
    SubmitReply(task_id="t-3", status=SubmitStatus.ASSIGNED, robot="nrlab04_1", estimate_start=120.0,
                estimate_finish=540.5, reason="nrlab04_1 finishes soonest (540.5 s)",
                candidates=(Candidate(robot="nrlab04_1", feasible=True, start=120.0, finish=540.5, duration=420.5,
                                      from_place="corridor11"), _NO_ROBOT)),
    AllocateRequest(tasks=(_SUBMIT, SubmitRequest(task=TaskKind.GUIDANCE, goal="room311")), robots=("nrlab04_1",)),
    AllocateReply(orders=(RobotOrder(robot="nrlab04_1", available=12.0,
                                     slots=(Slot(task="order-17", start=12.0, finish=432.5, duration=420.5,
                                                 from_place="corridor11", to_place="corridor32"),)),),
                  makespan=432.5, total=432.5, method=AllocationMethod.EXACT, plans=4, now=12.0,
                  unassignable=(Unassignable(task="#1", reason="no robot can do it", candidates=(_NO_ROBOT,)),)),
    TasksRequest(states=(FleetTaskState.EXECUTING,)),
    TaskList(tasks=(FleetTask(task_id="t-3", request=_SUBMIT, state=FleetTaskState.EXECUTING, robot="nrlab04_1",
                              submitted_at=10.0, updated_at=120.0, estimate_start=120.0, estimate_finish=540.5,
                              attempts=1,
                              history=(StateChange(state=FleetTaskState.ASSIGNED, at=10.0, robot="nrlab04_1"),
                                       StateChange(state=FleetTaskState.EXECUTING, at=120.0, robot="nrlab04_1"))),),
             now=130.0, robots=("nrlab04_1", "smartcookie1")),
    StoredFleetTask(number=3, task=FleetTask(task_id="t-3", request=_SUBMIT, state=FleetTaskState.ASSIGNED,
                                             robot="nrlab04_1", submitted_at=10.0, updated_at=10.0, attempts=1,
                                             history=(StateChange(state=FleetTaskState.ASSIGNED, at=10.0,
                                                                  robot="nrlab04_1"),)),
                    excluded=("kirobot1",), from_place="corridor32", end_place="corridor32", seq=2),
    FleetEvent(task_id="t-3", seq=4, state=FleetTaskState.ASSIGNED, at=300.0, robot="smartcookie1",
               previous_robot="nrlab04_1", reason="nrlab04_1 left the bus", estimate_start=300.0,
               estimate_finish=420.0),
    FleetCancelRequest(task_id="t-3", reason="no longer needed"),
    FleetCancelReply(task_id="t-3", cancelled=True, state=FleetTaskState.CANCELLED),
]
