"""The dispatcher's pure core: which robot does which task, when, and what happens when one fails.

    core = DispatcherCore(planner=planner_core.plan, clock=lambda: sim_seconds)
    reply, effects = core.submit(SubmitRequest(task=TaskKind.GUIDANCE, goal="room311"))

No I/O: the planner is injected, and every call returns the `Effects` the adapter carries out
(events to put, tasks to start on robots, tasks to cancel). Decisions:

- A submitted task goes to the live robot that finishes it soonest (fewest missed deadlines
  first, then the earliest finish, then the least delay it causes to lower-priority tasks behind
  it), at its place in that robot's queue: after every task of the same or a higher priority.
  Assigned tasks stay on their robot (no re-shuffling of the queues when new tasks arrive).
- Its cost is the planner's optimal duration from where the robot will be when the tasks ahead
  are done. The reply lists every robot of the site with its cost, its obstacle, or (a live robot
  whose straight-line lower bound is past the chosen finish) why it was not planned; a refusal
  has asked every robot.
- A robot that leaves the bus gives all its tasks back; a task its robot fails (or refuses) goes
  back without that robot; each is placed again, highest priority first, with an event saying why.
  No live robot able: `queued` until one comes; no robot at all (or `max_attempts`): `failed`.
- Estimates are kept per task and reused while the task's start place is unchanged; they are
  estimates: the robot plans again when it starts the task, on the map of that moment.
- A submission can be placed in rounds (`try_submit` with a `Prefetch`): each round runs the
  placement on the state of that moment with the plans made so far that still hold, and lists
  the plans it lacks instead of making them, so that the adapter makes them concurrently and
  without holding the lock that robot events and other submissions wait on. The round that
  lacks none places the task: the same choice as `submit` makes on that state.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

from schemas.fleet import (
    AllocateReply,
    AllocateRequest,
    Candidate,
    FleetCancelReply,
    FleetCancelRequest,
    FleetTaskState,
    Obstacle,
    StoredFleetTask,
    SubmitReply,
    SubmitRequest,
    SubmitStatus,
    TaskList,
    TasksRequest,
)
from schemas.messages import PlanRequest
from schemas.robot import TaskEvent, TaskOutcome

from .batch import allocate_batch
from .bounds import Distances, Geometry
from .costs import CheckedPlanner, NoLeg, Planned, Planner, Prefetch, plan_request
from .obstacles import PlaceKinds
from .placement import Option, Placement, RobotView, secs
from .table import TERMINAL, Effects, Entry, TaskTable

__all__ = ["DispatcherCore", "RobotView"]

_S = FleetTaskState


class DispatcherCore(Placement):
    def __init__(self, planner: Planner, *, clock: Callable[[], float], places: PlaceKinds | None = None,
                 prefix: str = "t", max_attempts: int = 3,
                 geometry: Callable[[str], Geometry | None] = lambda _r: None,
                 locate: Callable[[str], str | None] = lambda _s: None,
                 checked: CheckedPlanner | None = None,
                 waits: Callable[[], Mapping[str, float]] = dict) -> None:
        self.planner = planner
        # the planner whose replies say whether they still hold (the reservations they were weighed
        # with); without one, a plan holds until the round that uses it
        self.checked: CheckedPlanner = checked or (lambda req: Planned(planner(req)))
        self.locate = locate  # where the map has a delivery's stuff now (None: unknown), for the bounds
        self.geometry = geometry  # a robot's velocity and place coordinates (static), for lower bounds
        # the shared places' expected waits now, as the checked planner asks plans with them: the
        # bounds add the car waits every plan of a task pays (rides between parts of the map)
        self.waits = waits
        self._geo: dict[str, Geometry | None] = {}
        self._graphs: dict[str, Mapping[str, tuple[tuple[str, float], ...]]] = {}
        self._dist: dict[tuple[str, str], tuple[Mapping[str, tuple[tuple[str, float], ...]], Distances]] = {}
        self._islands: dict[str, tuple[Mapping[str, tuple[tuple[str, float], ...]], dict[str, int]]] = {}
        self.clock = clock
        self.places: PlaceKinds = places or {}
        self.table = TaskTable(prefix)
        self._saved: dict[str, tuple[object, ...]] = {}  # task -> its mark when `stored` last gave it
        self.robots: dict[str, RobotView] = {}
        self.max_attempts = max_attempts

    # ------------------------------------------------------------------------------ robots

    def know_robots(self, names: list[str] | tuple[str, ...]) -> None:
        """Robots of the site (from the map), live or not: they are considered and explained."""
        for n in names:
            self.robots.setdefault(n, RobotView(robot=n))

    def robot_seen(self, robot: str, place: str = "") -> Effects:
        v = self.robots.setdefault(robot, RobotView(robot=robot))
        if place and v.current is None:
            v.place = place
        if place and not v.home:
            v.home = place
        if v.live:
            return Effects()
        v.live = True
        return self._retry_pool(f"{robot} joined the fleet")

    def robot_lost(self, robot: str, reason: str) -> Effects:
        v = self.robots.get(robot)
        eff = Effects()
        if v is None or not v.live:
            return eff
        v.live = False
        back = ([v.current] if v.current else []) + v.queue
        if v.current:
            eff.cancels.append((robot, v.current))
        v.current, v.queue = None, []
        for tid in self._by_priority(back):
            self._place(self.table.get(tid), eff, why=f"{robot} {reason}", previous=robot)
        return eff.extend(self._dispatch())

    def forget_geometry(self) -> None:
        """The map changed: the robots' geometries (their graphs and what bars them) are asked again."""
        self._geo, self._dist, self._graphs, self._islands = {}, {}, {}, {}

    def live(self) -> list[str]:
        return sorted(r for r, v in self.robots.items() if v.live)

    # ------------------------------------------------------------------------- durability

    def restore(self, stored: Iterable[StoredFleetTask]) -> Effects:
        """Take back the tasks of a previous run (from a durable store). Finished ones stay as they
        ended; queued ones wait for robots again; a task that was assigned to or running on a robot
        goes back to the pool, with an event saying why (a running one is also cancelled on its
        robot: this dispatcher plans it again, from where the robots are now)."""
        eff = Effects()
        now = self.clock()
        for e in self.table.load(stored):
            if e.state in TERMINAL or e.state is _S.QUEUED:
                continue
            was, robot = e.state, e.robot
            if was is _S.EXECUTING and robot:
                eff.cancels.append((robot, e.task_id))
            e.estimate_start = e.estimate_finish = None
            e.cancelling = False
            eff.events.append(self.table.move(e, _S.QUEUED, now, robot="", previous=robot,
                                              reason=f"the dispatcher restarted: back in the pool (it was {was.value}"
                                                     f"{' on ' + robot if robot else ''})"))
        return eff

    def stored(self, eff: Effects, *also: str) -> list[StoredFleetTask]:
        """What a durable store must write after a call with effects `eff`: every task the call
        touched (events, starts, cancels, `also`) and every unfinished one that changed since it was
        last written (estimates move silently: `Entry.mark` tells). A call without effects or `also`
        changed no task (a robot seen at a new place, an answer already heard): nothing to write.
        Writing every unfinished task then too made the dispatcher fall seconds behind the robots'
        events when many robots moved at once; writing every unfinished one after each call that
        changed a task cost it a third of a core with hundreds of tasks queued for the elevators
        (the 10x campus). Tell `written` what was saved."""
        touched = {ev.task_id for ev in eff.events} | {t for _r, t in eff.starts} | {t for _r, t in eff.cancels}
        touched |= set(also)
        if not touched:
            return []
        saved = self._saved
        return [e.stored() for e in self.table.entries.values()
                if e.task_id in touched or (e.state not in TERMINAL and saved.get(e.task_id) != e.mark())]

    def written(self, records: list[StoredFleetTask]) -> None:
        """`records` (from `stored`) are in the durable store: later calls write them only if they change."""
        for r in records:
            e = self.table.entries.get(r.task.task_id)
            if e is None or e.state in TERMINAL:  # a finished task is written once more only if a call touches it
                self._saved.pop(r.task.task_id, None)
            else:
                self._saved[e.task_id] = e.mark()

    # ----------------------------------------------------------------------------- submit

    def submit(self, req: SubmitRequest, prefetch: Prefetch | None = None) -> tuple[SubmitReply, Effects]:
        """Place a task now, making every plan it lacks (those of `prefetch` that still hold are used)."""
        if prefetch is not None:
            prefetch.collecting, prefetch.wanted = False, []
        got = self._submit(req, prefetch)
        assert got is not None  # a round that does not collect makes the plans it lacks
        return got

    def try_submit(self, req: SubmitRequest, prefetch: Prefetch) -> tuple[SubmitReply, Effects] | None:
        """One round of a submission: placed with the plans of `prefetch` that still hold, or None
        with the plans it lacks in `prefetch.wanted` (nothing changed: make them and call again)."""
        prefetch.collecting = True
        prefetch.wanted = []
        prefetch.rounds += 1
        return self._submit(req, prefetch)

    def _submit(self, req: SubmitRequest, prefetch: Prefetch | None) -> tuple[SubmitReply, Effects] | None:
        old = self.table.known(req)
        if old is not None and old.reply is not None:
            r = old.reply
            return SubmitReply(task_id=r.task_id, status=r.status, robot=old.robot, estimate_start=old.estimate_start,
                               estimate_finish=old.estimate_finish, reason=r.reason, candidates=r.candidates,
                               duplicate=True), Effects()
        now = self.clock()
        if prefetch is not None:
            if prefetch.arrived is None:
                prefetch.arrived = now
            now = prefetch.arrived
        entry = self.table.draft(req, now)
        eff = Effects()
        placed = self._place(entry, eff, why="submitted", prefetch=prefetch)
        if placed is None:
            return None  # the draft is dropped: nothing changed
        status, cands = placed
        entry.reply = SubmitReply(task_id=entry.task_id, status=status, robot=entry.robot,
                                  estimate_start=entry.estimate_start, estimate_finish=entry.estimate_finish,
                                  reason=entry.reason, candidates=cands)
        return entry.reply, eff.extend(self._dispatch())

    def _place(self, entry: Entry, eff: Effects, *, why: str, previous: str = "",
               prefetch: Prefetch | None = None) -> tuple[SubmitStatus, tuple[Candidate, ...]] | None:
        """Choose a robot for a task and put it in that robot's queue (or the pool, or fail it).
        None (a collecting `prefetch` only): plans are lacking, listed in `prefetch.wanted`, and
        nothing changed. A draft entry goes into the table once it is placed."""
        now = self.clock()
        if entry.attempts >= self.max_attempts:
            self.table.insert(entry)
            entry.estimate_start = entry.estimate_finish = None
            eff.events.append(self.table.move(entry, _S.FAILED, now, robot="", previous=previous,
                                              reason=f"{why}: given up after {entry.attempts} attempts"))
            return SubmitStatus.REFUSED, ()
        costs = self._costs({entry.task_id: entry.request}, prefetch)
        options = self._options(entry, costs, now)
        if costs.pending:
            return None
        self.table.insert(entry)
        cands = tuple(o.cand for o in options)
        ok = [o for o in options if o.cand.feasible]
        if ok:
            dl = entry.request.deadline

            def key(o: Option) -> tuple[bool, float, float, str]:
                fin = o.cand.finish or 0.0
                return (dl is not None and fin > dl + 1e-9, fin, o.delay, o.cand.robot)

            best = min(ok, key=key)
            robot = best.cand.robot
            v = self.robots[robot]
            old_times = {tid: self.table.get(tid).estimate_finish for tid in v.queue}
            v.queue = list(best.queue)
            self._apply_times(best.times)
            reason = f"{why}: " + self._explain(best, cands)
            if dl is not None and (best.cand.finish or 0.0) > dl + 1e-9:
                reason += f"; misses its deadline {secs(dl)} by {secs((best.cand.finish or 0.0) - dl)}: no robot finishes sooner"
            eff.events.append(self.table.move(entry, _S.ASSIGNED, now, robot=robot, reason=reason, previous=previous))
            for tid, old in old_times.items():
                e = self.table.get(tid)
                if old is not None and e.estimate_finish is not None and abs(e.estimate_finish - old) > 1e-6:
                    eff.events.append(self.table.move(e, _S.ASSIGNED, now, reason=f"estimates moved: {entry.task_id} "
                                                      f"(priority {entry.request.priority}) goes ahead"))
            return SubmitStatus.ASSIGNED, cands
        entry.estimate_start = entry.estimate_finish = None
        offline = [o for o in options if o.cand.obstacle is Obstacle.ROBOT and o.cand.duration is not None]
        if offline:
            names = ", ".join(o.cand.robot for o in offline)
            reason = f"{why}: waiting for a robot that can do it to come back ({names})"
            if entry.state is not _S.QUEUED or entry.reason != reason or not entry.history:
                eff.events.append(self.table.move(entry, _S.QUEUED, now, robot="", reason=reason, previous=previous))
            return SubmitStatus.QUEUED, cands
        reason = f"{why}: no robot can do it: " + self._obstacles(cands)
        eff.events.append(self.table.move(entry, _S.FAILED, now, robot="", reason=reason, previous=previous))
        return SubmitStatus.REFUSED, cands

    def _by_priority(self, tids: list[str]) -> list[str]:
        order = {tid: i for i, tid in enumerate(self.table.entries)}
        return sorted(tids, key=lambda t: (-self.table.get(t).request.priority, order[t]))

    def _retry_pool(self, why: str) -> Effects:
        eff = Effects()
        for tid in self._by_priority([e.task_id for e in self.table.select(states=(_S.QUEUED,))]):
            self._place(self.table.get(tid), eff, why=why)
        return eff.extend(self._dispatch())

    # --------------------------------------------------------------------------- execution

    def _dispatch(self) -> Effects:
        eff = Effects()
        for r in sorted(self.robots):
            v = self.robots[r]
            if v.live and v.current is None and v.queue:
                tid = v.queue.pop(0)
                v.current = tid
                e = self.table.get(tid)
                e.attempts += 1
                eff.starts.append((r, tid))
        return eff

    def start_request(self, task_id: str) -> PlanRequest:
        """What to send to the robot's task key: the task, planned by the robot from where it is."""
        e = self.table.get(task_id)
        return plan_request(e.request, e.robot, None, self.robots[e.robot].home or None, request_id=task_id)

    def start_answer(self, robot: str, task_id: str, accepted: bool, reason: str = "") -> Effects:
        e = self.table.get(task_id)
        v = self.robots.get(robot)
        if v is None or v.current != task_id or e.robot != robot:
            return Effects()
        now = self.clock()
        if accepted:
            if e.state is _S.EXECUTING:
                return Effects()
            dur = (e.estimate_finish or now) - (e.estimate_start or now)
            e.estimate_start, e.estimate_finish = now, now + dur
            return Effects(events=[self.table.move(e, _S.EXECUTING, now, reason=f"{robot} started it")])
        v.current = None
        e.excluded.add(robot)
        eff = Effects()
        self._place(e, eff, why=f"{robot} refused it ({reason})", previous=robot)
        return eff.extend(self._dispatch())

    def robot_event(self, ev: TaskEvent) -> Effects:
        """Follow the robot's task events: started, and how it ended."""
        e = self.table.entries.get(ev.task_id)
        v = self.robots.get(ev.robot)
        if e is None or v is None or v.current != ev.task_id or e.robot != ev.robot:
            return Effects()  # not ours, or a task that has moved on to another robot
        if not ev.final:
            if e.state is _S.ASSIGNED:
                return self.start_answer(ev.robot, ev.task_id, True)
            return Effects()
        now = self.clock()
        res = ev.result
        outcome = res.outcome if res is not None else TaskOutcome.FAILED
        v.current = None
        if res is not None and res.place:
            v.place = res.place
        eff = Effects()
        why = res.reason if res is not None and res.reason else ev.reason
        if outcome is TaskOutcome.SUCCEEDED:
            e.estimate_finish = now
            eff.events.append(self.table.move(e, _S.SUCCEEDED, now, reason=f"{ev.robot} finished it at {v.place}"))
        elif outcome is TaskOutcome.CANCELLED:
            eff.events.append(self.table.move(e, _S.CANCELLED, now, reason="cancelled by request" if e.cancelling
                                              else f"cancelled on {ev.robot}: {why}"))
        else:
            e.excluded.add(ev.robot)
            self._place(e, eff, why=f"{ev.robot} could not finish it ({outcome.value}: {why})", previous=ev.robot)
        self._reestimate(v, eff)
        return eff.extend(self._dispatch())

    def _reestimate(self, v: RobotView, eff: Effects) -> None:
        if not v.queue:
            return
        now = self.clock()
        times = self._timeline(v, v.queue, self._costs({}), now)
        if isinstance(times, NoLeg):
            return  # the robot will plan each task when it starts it; keep the estimates
        for tid, s, f, frm, end, _d in times:
            e = self.table.get(tid)
            moved = e.estimate_start is None or abs(s - e.estimate_start) > 1.0
            e.estimate_start, e.estimate_finish, e.from_place, e.end_place = s, f, frm, end
            if moved:
                eff.events.append(self.table.move(e, _S.ASSIGNED, now, reason=e.reason))

    # ------------------------------------------------------------------------ cancel, list

    def cancel(self, req: FleetCancelRequest) -> tuple[FleetCancelReply, Effects]:
        e = self.table.get(req.task_id)
        now = self.clock()
        why = req.reason or "cancelled by request"
        if e.state in TERMINAL:
            return FleetCancelReply(task_id=e.task_id, cancelled=False, state=e.state,
                                    reason=f"the task is already {e.state.value}"), Effects()
        v = self.robots.get(e.robot)
        if v is not None and v.current == e.task_id:
            e.cancelling = True
            return (FleetCancelReply(task_id=e.task_id, cancelled=True, state=e.state,
                                     reason=f"{e.robot} was asked to stop; the final event follows"),
                    Effects(cancels=[(e.robot, e.task_id)]))
        eff = Effects()
        if v is not None and e.task_id in v.queue:
            v.queue.remove(e.task_id)
            self._reestimate(v, eff)
        eff.events.append(self.table.move(e, _S.CANCELLED, now, reason=why))
        return FleetCancelReply(task_id=e.task_id, cancelled=True, state=e.state, reason=why), eff

    def tasks(self, req: TasksRequest) -> TaskList:
        return TaskList(tasks=tuple(e.record() for e in self.table.select(req.task_ids, req.states, req.robot)),
                        now=self.clock(), robots=tuple(self.live()))

    def allocate(self, req: AllocateRequest) -> AllocateReply:
        """A dry run over a batch: nothing in the table or the queues changes."""
        now = self.clock()
        names = list(req.robots) or self.live()
        frees = []
        for r in names:
            v = self.robots.get(r, RobotView(robot=r))
            t, place = now, v.place
            if not req.idle:
                tl = self._timeline(v, v.queue, self._costs({}), now)
                if not isinstance(tl, NoLeg) and tl:
                    t, place = tl[-1][2], tl[-1][4]
                elif v.current is not None:
                    cur = self.table.get(v.current)
                    t, place = max(now, cur.estimate_finish or now), cur.end_place or place
            frees.append((r, t, place))
        return allocate_batch(self._costs(dict(enumerate(req.tasks))), req.tasks, frees, now=now)

