"""The executive: plan, act, keep the map current, re-plan on failure (the paper's sections 4.2, 5.3).

Pure: the planner, the knowledge update and the on-demand database are injected callables, so
tests run it over the real cores in-process and the adapter wires the same code to
`<ns>/planner/plan`, `<ns>/knowledge/update` and `<ns>/knowledge/ondemand/<robot>`.

    result = Executive(driver, plan=planner.plan, update=knowledge_update, ondemand=db_of,
                       region_nodes=region_nodes).run(request, "t1")

For each behavior of the plan, in order, its actions (`PlanReply.plan[i].actions`, with the
navigation parameters of their places) go to the driver one by one; results go up action ->
behavior -> task. After each behavior a `MapUpdate` tells the knowledge service where the robot
is and what its sensing saw (door states). When an action fails, the failure goes to the map
(PLACE_BLOCKED, DOOR_STATE closed), the robot backs out to the behavior's start place, and
`services.domain.replan.apply_failure` turns the request into the next one from there, until
the task succeeds, the planner explains why there is no plan, or `max_replans` is spent.
Every step is a `TaskEvent`; `cancel()` stops the task between or inside actions.

Shared places (elevator cars, narrow doorways, single-robot places) are reserved stretch by
stretch through the injected `reservations` (`reserve.py`): the robot waits for them where it
stands, in free space, and gives them back after leaving them. A wait past its timeout makes the
robot re-plan from where it waited with the expected wait of the busy places (`PlanRequest.waits`,
the reservation service's last estimate), so the planner chooses between waiting longer and a
detour (another elevator, say); with no estimate the busy places are avoided, and when there is
no way around them the robot asks for them again. Without `reservations` the robot moves as if alone.
"""

from __future__ import annotations

import dataclasses
import enum
import itertools
import math
import threading
from collections.abc import Callable, Sequence

from schemas.errors import TosmError
from schemas.fleet import ReserveStatus
from schemas.messages import (
    ActionStep,
    BehaviorPlan,
    ChangeKind,
    MapChange,
    MapUpdate,
    OnDemandDatabase,
    PlanReply,
    PlanRequest,
    PlanStatus,
    UpdateAck,
)
from schemas.robot import (
    ActionResult,
    ActionStatus,
    EventStatus,
    FailureReason,
    RobotState,
    TaskEvent,
    TaskEventKind,
    TaskOutcome,
    TaskResult,
)
from services.domain.replan import Failure, FailureKind, RegionNodes, apply_failure
from services.domain.taxonomy import is_a

from .driver import Driver
from .reserve import Keeper, Reservations

__all__ = ["Executive", "failure_of", "start_place_of"]

SOLVED = (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING, PlanStatus.SOLVED_PARTIAL)
MOVING = ("goto_place", "goto_place_through_doorway", "goto_place_through_doorways", "move_floor_using_elevator")
ELEVATOR_ACTIONS = ("find_elevator", "wait_until_opened", "call_elevator", "push_button", "enter_elevator",
                    "select_floor", "wait_until_arrived")


def start_place_of(behavior: Sequence[str], here: str) -> str:
    """Where a behavior starts: its `from` for moving behaviors, else where the robot is."""
    return behavior[2] if behavior and behavior[0] in MOVING and len(behavior) > 2 else here


def failure_of(behavior: Sequence[str], result: ActionResult) -> Failure:
    """The re-planner's view of a failed action."""
    if result.reason is FailureReason.OCCUPIED:  # another robot in a single-robot place: go another way
        return Failure(kind=FailureKind.BLOCKED, subject=result.subject)
    if result.reason is FailureReason.DOOR_CLOSED:
        return Failure(kind=FailureKind.DOOR_CLOSED, subject=result.subject)
    elevator = behavior[6] if behavior[0] == "move_floor_using_elevator" and len(behavior) > 6 else ""
    if result.reason is FailureReason.ELEVATOR_UNREACHABLE or \
            (result.reason is FailureReason.TIMEOUT and result.action in ELEVATOR_ACTIONS and elevator):
        return Failure(kind=FailureKind.ELEVATOR_UNAVAILABLE, subject=result.subject or elevator)
    return Failure(kind=FailureKind.BLOCKED, subject=result.subject)


class Executive:
    def __init__(self, driver: Driver, *, plan: Callable[[PlanRequest], PlanReply],
                 update: Callable[[MapUpdate], UpdateAck], ondemand: Callable[[str], OnDemandDatabase],
                 region_nodes: RegionNodes, emit: Callable[[TaskEvent], None] = lambda _e: None,
                 on_state: Callable[[RobotState], None] | None = None, max_replans: int = 10,
                 reservations: Reservations | None = None, reservation_timeout: float = 600.0) -> None:
        self.driver = driver
        self.reservations = reservations
        self.reservation_timeout = reservation_timeout
        self.region_nodes = region_nodes
        self.plan = plan
        self.update = update
        self.ondemand = ondemand
        self.emit = emit
        self.on_state = on_state
        self.max_replans = max_replans
        self._cancel = threading.Event()
        self.finished = threading.Event()  # set before the final event goes out

    def cancel(self) -> None:
        self._cancel.set()
        self.driver.cancel()

    # ------------------------------------------------------------------ the loop
    def run(self, request: PlanRequest, task_id: str) -> TaskResult:
        run = _Run(self, request, task_id)
        try:
            result = run.execute()
        except TosmError as exc:  # misuse below (an action the driver does not know, a corrupt map)
            result = run.result(TaskOutcome.FAILED, f"{exc.code.value}: {exc.message}")
        finally:
            try:
                run.keeper.release()
            except TosmError as exc:  # the service went away: its holds go with the robot's liveliness
                run.event(TaskEventKind.RELEASED, status=EventStatus.FAILED, reason=exc.message)
        self.finished.set()
        run.event(TaskEventKind.FINISHED, status=result.outcome, reason=result.reason, final=True, result=result)
        return result


def _without(req: PlanRequest, places: set[str]) -> PlanRequest:
    """The request with the places avoided for being busy allowed again."""
    return dataclasses.replace(req, blocked=tuple(p for p in req.blocked if p not in places),
                               blocked_why=tuple((p, w) for p, w in req.blocked_why if p not in places))


@dataclasses.dataclass(frozen=True)
class _Busy:
    """A reservation waited past its timeout, at `at` (a leaf place in free space)."""

    at: str
    resources: tuple[str, ...]
    reason: str
    expected_wait: float = 0.0  # the service's estimate of the wait still ahead (0: none)
    busy: tuple[str, ...] = ()  # the resources held by others, that wait is for (empty: all of them)


@dataclasses.dataclass
class _Run:
    ex: Executive
    request: PlanRequest
    task_id: str

    def __post_init__(self) -> None:
        self.robot = self.ex.driver.robot
        self.seq = itertools.count(1)
        self.round = 0
        self.done: list[tuple[str, ...]] = []
        self.failures: list[tuple[str, str]] = []
        self.lost = 0.0
        self.plans = 0
        self.planned = 0.0
        self.t0 = self.now()
        self.extra: Failure | None = None  # a second failure met while backing out
        idle = getattr(self.ex.driver, "idle", None)
        self.keeper = Keeper(self.ex.reservations, self.robot, self.task_id, self._keeper_event,
                             idle if callable(idle) else (lambda _s: None), self.ex._cancel,
                             timeout=self.ex.reservation_timeout)

    def _keeper_event(self, kind: TaskEventKind, status: EventStatus | None, **kw: object) -> None:
        self.event(kind, status=status, **kw)

    def now(self) -> float:
        return self.ex.driver.state().sim_time

    def event(self, kind: TaskEventKind, status: enum.StrEnum | None = None, **kw: object) -> None:
        """Emit a TaskEvent; `status` is any of the enums EventStatus gathers (a PlanStatus, ...)."""
        self.ex.emit(TaskEvent(robot=self.robot, task_id=self.task_id, seq=next(self.seq), kind=kind,
                               sim_time=round(self.now(), 4), round=self.round,
                               status=EventStatus(status.value) if status is not None else EventStatus.NONE,
                               **kw))  # type: ignore[arg-type]

    def result(self, outcome: TaskOutcome, reason: str = "") -> TaskResult:
        return TaskResult(robot=self.robot, task_id=self.task_id, outcome=outcome, reason=reason,
                          place=self.ex.driver.state().place, behaviors_done=tuple(self.done), plans=self.plans,
                          replans=max(0, self.plans - 1), planned_duration=round(self.planned, 4),
                          sim_duration=round(self.now() - self.t0, 4), lost_time=round(self.lost, 4),
                          failures=tuple(self.failures))

    def report(self, changes: Sequence[MapChange]) -> None:
        if not changes:
            return
        try:
            ack = self.ex.update(MapUpdate(changes=tuple(changes), source=f"robot_gateway/{self.robot}",
                                           request_id=f"{self.task_id}-{self.round}-{len(self.done)}"))
            self.event(TaskEventKind.MAP_UPDATED, status=EventStatus.APPLIED, revision=ack.revision,
                       reason=", ".join(f"{c.kind.value} {c.subject}" for c in changes))
        except TosmError as exc:  # the map could not take it: say so, keep executing
            self.event(TaskEventKind.MAP_UPDATED, status=EventStatus.REFUSED, reason=f"{exc.code.value}: {exc.message}")

    def located(self, place: str) -> MapChange:
        return MapChange(kind=ChangeKind.ROBOT_LOCATED, subject=self.robot, place=place)

    def execute(self) -> TaskResult:
        d = self.ex.driver
        d.clear_cancel()
        here = d.state().place
        self.event(TaskEventKind.ACCEPTED, subject=here)
        if self.request.robot != self.robot:
            return self.result(TaskOutcome.FAILED, f"the request is for {self.request.robot}, not {self.robot}")
        if self.request.start is not None and self.request.start != here:
            return self.result(TaskOutcome.FAILED, f"{self.robot} is at {here}, not at the request's start "
                                                   f"{self.request.start}")
        req = dataclasses.replace(self.request, start=here)
        self.report([self.located(here)])
        busy: set[str] = set()  # places avoided since a reservation for them timed out
        for rnd in range(self.ex.max_replans + 1):
            self.round = rnd
            if self.ex._cancel.is_set():
                return self.result(TaskOutcome.CANCELLED, "cancelled before planning")
            try:
                reply = self.ex.plan(req)
                if busy and reply.status not in SOLVED:  # no way around the busy places: wait for them again
                    self.event(TaskEventKind.PLANNED, status=reply.status, reason=reply.reason,
                               subject="no way around the busy places; asking for them again")
                    req, busy = _without(req, busy), set()
                    reply = self.ex.plan(req)
            except TosmError as exc:
                return self.result(TaskOutcome.FAILED, f"the planner did not answer: {exc.message}")
            self.plans += 1
            self.event(TaskEventKind.PLANNED, status=reply.status, reason=reply.reason,
                       subject=f"{len(reply.plan)} behaviors, {reply.duration:.1f} s")
            if reply.status not in SOLVED:
                after = f" (after {self.round} re-plan{'s' if self.round != 1 else ''})" if self.round else ""
                return self.result(TaskOutcome.NO_PLAN, f"{reply.status.value}{after}: {reply.reason}")
            if self.round == 0:
                self.planned = reply.duration
            outcome = self.behaviors(reply.plan)
            if isinstance(outcome, TaskResult):
                return outcome
            if outcome is None:
                return self.result(TaskOutcome.SUCCEEDED)
            if isinstance(outcome, _Busy):
                if self.round == self.ex.max_replans:
                    break
                req = self.around(req, outcome)
                busy |= set(outcome.resources) & (set(req.blocked) - set(self.request.blocked))  # avoided, not weighed
                continue
            failed_at, failure = outcome
            if self.round == self.ex.max_replans:
                break
            try:
                db = self.ex.ondemand(self.robot)
                req = apply_failure(db, req, failed_at, failure, self.done, region_nodes=self.ex.region_nodes)
                if self.extra is not None:
                    req = apply_failure(db, req, failed_at, self.extra, self.done, region_nodes=self.ex.region_nodes)
                    self.extra = None
            except TosmError as exc:
                return self.result(TaskOutcome.FAILED, f"cannot re-plan: {exc.message}")
            self.event(TaskEventKind.REPLANNING, subject=failed_at,
                       reason=f"{failure.kind.value} {failure.subject}; re-planning from {failed_at}")
        return self.result(TaskOutcome.NO_PLAN, f"gave up after {self.ex.max_replans} re-plans; failures: "
                           + ", ".join(f"{r} {s}" for r, s in self.failures))

    def around(self, req: PlanRequest, busy: _Busy) -> PlanRequest:
        """After a reservation timeout: the request from here, with the busy places' expected wait
        (the planner weighs waiting against a detour), or without them when there is no estimate."""
        db = self.ex.ondemand(self.robot)
        base = apply_failure(db, req, busy.at, Failure(kind=FailureKind.BLOCKED, subject=busy.resources[0]), self.done,
                             region_nodes=self.ex.region_nodes)
        same = dataclasses.replace(base, blocked=req.blocked, blocked_why=req.blocked_why, cut=req.cut)
        self.failures.append(("reservation_timeout", ", ".join(busy.resources)))
        names = ", ".join(busy.resources)
        if busy.expected_wait > 0:
            wait = float(math.ceil(busy.expected_wait))
            waits = dict(req.waits)
            waits.update({r: max(wait, waits.get(r, 0.0)) for r in (busy.busy or busy.resources)})
            self.event(TaskEventKind.REPLANNING, subject=busy.at, status=EventStatus.TIMED_OUT,
                       reason=f"waited too long for {names} ({busy.reason}); re-planning from {busy.at} with "
                              f"about {wait:.0f} s more to wait there: waiting or a detour, whichever is sooner")
            return dataclasses.replace(same, waits=tuple(sorted(waits.items())))
        why = dict(req.blocked_why)
        why.update({r: f"{r} is busy: {busy.reason}" for r in busy.resources})
        self.event(TaskEventKind.REPLANNING, subject=busy.at, status=EventStatus.TIMED_OUT,
                   reason=f"waited too long for {names} ({busy.reason}); re-planning from {busy.at} without them "
                          "(no estimate of the wait)")
        return dataclasses.replace(same, blocked=tuple(sorted({*req.blocked, *busy.resources})),
                                   blocked_why=tuple(sorted(why.items())))

    def behaviors(self, plan: Sequence[BehaviorPlan]) -> None | tuple[str, Failure] | TaskResult | _Busy:
        """Run the behaviors; None when all succeeded, (start place, failure), a reservation that timed
        out, or a final result."""
        d = self.ex.driver
        self.keeper.plan(plan)
        for i, bp in enumerate(plan):
            here = d.state().place
            grant = self.keeper.before(i)
            if grant is not None and grant.status is ReserveStatus.WITHDRAWN:
                return self.result(TaskOutcome.CANCELLED, f"cancelled while waiting: {grant.reason}")
            if grant is not None and grant.status is ReserveStatus.TIMED_OUT:
                return _Busy(at=here, resources=grant.resources, reason=grant.reason,
                             expected_wait=grant.expected_wait, busy=grant.busy)
            tb = self.now()
            self.event(TaskEventKind.BEHAVIOR_STARTED, behavior_index=i, behavior=bp.behavior)
            seen: list[MapChange] = []
            failed: ActionResult | None = None
            for a in bp.actions:
                if self.ex._cancel.is_set():
                    return self.result(TaskOutcome.CANCELLED, f"cancelled before {a.name}")
                self.event(TaskEventKind.ACTION_STARTED, behavior_index=i, behavior=bp.behavior, action=a.name,
                           args=a.args)
                res = d.execute(a, self.ex.on_state)
                if self.ex.on_state is not None:  # where the action left it: a state during a move
                    self.ex.on_state(d.state())   # names the place it left, and may arrive late
                seen += res.observations
                self.event(TaskEventKind.ACTION_DONE, behavior_index=i, behavior=bp.behavior, action=a.name,
                           args=a.args, status=res.status, reason=res.message,
                           subject=res.reason.value if res.reason else "")
                if res.status is ActionStatus.FAILED:
                    failed = res
                    break
            if failed is None:
                self.done.append(bp.behavior)
                self.event(TaskEventKind.BEHAVIOR_DONE, behavior_index=i, behavior=bp.behavior, status=EventStatus.SUCCESS)
                self.keeper.after(i)
                self.report([self.located(d.state().place), *seen])
                continue
            if failed.reason is FailureReason.CANCELLED:
                self.report([self.located(d.state().place)])
                return self.result(TaskOutcome.CANCELLED, failed.message)
            return self.recover(i, bp, failed, here, tb, seen)
        return None

    def boxed_in(self, failure: Failure, failed: ActionResult, res: ActionResult, back: str, tb: float,
                 seen: list[MapChange]) -> tuple[str, Failure] | TaskResult:
        """Backing out failed too: re-plan from where the robot stands if it may stop there, else say
        why no plan can move it (both ways are cut)."""
        self.lost += self.now() - tb
        self.keeper.release()
        here = self.ex.driver.state().place
        changes = [self.located(here), *seen]
        if res.reason is FailureReason.CANCELLED:
            self.report(changes)
            return self.result(TaskOutcome.CANCELLED, res.message)
        blocked = [failure.subject] if failure.kind is FailureKind.BLOCKED else []
        if res.reason is FailureReason.BLOCKED:
            blocked.append(back)
            self.failures.append((res.reason.value, back))
        changes += [MapChange(kind=ChangeKind.PLACE_BLOCKED, subject=p) for p in dict.fromkeys(blocked)]
        self.report(changes)
        info = next((p for p in self.ex.ondemand(self.robot).places if p.name == here), None)
        stop_here = info is not None and not is_a(info.classes, "Doorway") and not is_a(info.classes, "Elevator")
        if res.reason is FailureReason.BLOCKED and stop_here and here not in (failure.subject, back):
            self.extra = Failure(kind=FailureKind.BLOCKED, subject=back)
            return here, failure
        return self.result(TaskOutcome.NO_PLAN, f"no plan can move {self.robot} out of {here}: {failed.message}; "
                                                f"backing out to {back}: {res.message}")

    def recover(self, i: int, bp: BehaviorPlan, failed: ActionResult, here: str, tb: float,
                seen: list[MapChange]) -> tuple[str, Failure] | TaskResult:
        d = self.ex.driver
        failure = failure_of(bp.behavior, failed)
        self.failures.append((failed.reason.value if failed.reason else "failed", failure.subject))
        self.event(TaskEventKind.BEHAVIOR_DONE, behavior_index=i, behavior=bp.behavior, status=EventStatus.FAILED,
                   reason=failed.message, subject=failure.subject)
        self.event(TaskEventKind.FAILURE, behavior_index=i, behavior=bp.behavior, action=failed.action,
                   args=failed.args, status=failure.kind, reason=failed.message, subject=failure.subject)
        back = start_place_of(bp.behavior, here)
        if d.state().place != back:  # backing out goes through what the robot holds: release after
            res = d.execute(ActionStep(name="move_to", args=(back,)), self.ex.on_state)
            self.event(TaskEventKind.ACTION_DONE, behavior_index=i, behavior=bp.behavior, action="move_to",
                       args=(back,), status=res.status, reason=res.message or f"backed out to {back}",
                       subject=res.reason.value if res.reason else "")
            if res.status is ActionStatus.FAILED:
                return self.boxed_in(failure, failed, res, back, tb, seen)
        self.lost += self.now() - tb
        self.keeper.release()
        changes = [self.located(d.state().place), *seen]
        if failure.kind is FailureKind.BLOCKED and failed.reason is not FailureReason.OCCUPIED:
            changes.append(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject=failure.subject))
        self.report(changes)
        return back, failure
