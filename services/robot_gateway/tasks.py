"""Tasks of a fleet: one executive thread per busy robot, so robots run tasks at the same time.

Each robot has at most one task; a second one is refused with the reason. Task ids are the
request's `request_id`, or `<robot>-<n>` counted per robot (deterministic). A request whose
`start` differs from where an idle simulated robot is puts the robot there first.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable

from schemas.messages import MapUpdate, OnDemandDatabase, PlanReply, PlanRequest, UpdateAck
from schemas.robot import CancelRequest, RobotState, TaskEvent, TaskReply, TaskResult
from services.domain.replan import RegionNodes

from .driver import Fleet
from .executive import Executive
from .reserve import Reservations

__all__ = ["TaskRunner"]


@dataclasses.dataclass
class _Task:
    task_id: str
    executive: Executive
    thread: threading.Thread


class TaskRunner:
    def __init__(self, fleet: Fleet, *, plan: Callable[[PlanRequest], PlanReply],
                 update: Callable[[MapUpdate], UpdateAck], ondemand: Callable[[str], OnDemandDatabase],
                 region_nodes: RegionNodes, emit: Callable[[TaskEvent], None] = lambda _e: None,
                 on_state: Callable[[RobotState], None] | None = None, max_replans: int = 10,
                 reservations: Reservations | None = None, reservation_timeout: float = 600.0) -> None:
        self.fleet = fleet
        self._make = lambda driver: Executive(driver, plan=plan, update=update, ondemand=ondemand,
                                              region_nodes=region_nodes, emit=emit, on_state=on_state,
                                              max_replans=max_replans, reservations=reservations,
                                              reservation_timeout=reservation_timeout)
        self._tasks: dict[str, _Task] = {}  # robot -> current or last task
        self._counts: dict[str, int] = {}
        self._results: dict[str, TaskResult] = {}
        self._lock = threading.Lock()
        self._closed = False

    def start(self, request: PlanRequest) -> TaskReply:
        robot = request.robot
        driver = self.fleet.drivers.get(robot)
        if driver is None:
            return TaskReply(robot=robot, task_id=request.request_id, accepted=False,
                             reason=f"no robot {robot} in this gateway (robots: {', '.join(sorted(self.fleet.drivers))})")
        with self._lock:
            if self._closed:
                return TaskReply(robot=robot, task_id=request.request_id, accepted=False,
                                 reason="the gateway is shutting down")
            cur = self._tasks.get(robot)
            if cur is not None and not cur.executive.finished.is_set():
                return TaskReply(robot=robot, task_id=request.request_id, accepted=False,
                                 reason=f"{robot} is busy with task {cur.task_id}; cancel it first")
            n = self._counts.get(robot, 0) + 1
            self._counts[robot] = n
            task_id = request.request_id or f"{robot}-{n}"
            if request.start is not None and request.start != driver.state().place:
                why = self.fleet.place_robot(robot, request.start)
                if why:
                    return TaskReply(robot=robot, task_id=task_id, accepted=False, reason=why)
            ex = self._make(driver)
            thread = threading.Thread(target=self._run, args=(task_id, ex, request), name=f"task-{task_id}",
                                      daemon=True)
            self._tasks[robot] = _Task(task_id, ex, thread)
            thread.start()
        return TaskReply(robot=robot, task_id=task_id, accepted=True)

    def _run(self, task_id: str, ex: Executive, request: PlanRequest) -> None:
        result = ex.run(request, task_id)
        with self._lock:
            self._results[task_id] = result

    def cancel(self, req: CancelRequest) -> TaskReply:
        with self._lock:
            cur = self._tasks.get(req.robot)
        if cur is None or cur.executive.finished.is_set():
            return TaskReply(robot=req.robot, task_id=req.task_id, accepted=False,
                             reason=f"{req.robot} has no running task")
        if req.task_id and req.task_id != cur.task_id:
            return TaskReply(robot=req.robot, task_id=req.task_id, accepted=False,
                             reason=f"{req.robot} is running {cur.task_id}, not {req.task_id}")
        cur.executive.cancel()
        return TaskReply(robot=req.robot, task_id=cur.task_id, accepted=True)

    def wait(self, robot: str, timeout: float | None = None) -> TaskResult | None:
        """Join the robot's current task (tests, the bench, shutdown)."""
        with self._lock:
            cur = self._tasks.get(robot)
        if cur is None:
            return None
        cur.thread.join(timeout)
        return self.result(cur.task_id)

    def result(self, task_id: str) -> TaskResult | None:
        with self._lock:
            return self._results.get(task_id)

    def busy(self) -> list[str]:
        with self._lock:
            return sorted(r for r, t in self._tasks.items() if not t.executive.finished.is_set())

    def shutdown(self, timeout: float = 2.0) -> list[str]:
        """Refuse new tasks, cancel the running ones and join them, all within `timeout` seconds
        (not per robot); returns the robots whose task had not ended by then."""
        with self._lock:
            self._closed = True
        for robot in self.busy():
            self.cancel(CancelRequest(robot=robot))
        deadline = time.monotonic() + timeout
        for robot in list(self._tasks):
            self.wait(robot, max(0.0, deadline - time.monotonic()))
        return self.busy()
