"""A whole fleet run through the bus: many robots, many tasks submitted without robots, shared places.

    res = run_fleet("paper", robots=12, tasks=60, speedup=60, kill="kirobot1_c2")

In one process, each service on its own Zenoh session over loopback (the knowledge service on the
site with its robots copied, `bench_fleet.fleet_site`, and crosswalk5 marked `tosm:singleRobot`;
the planner; the dispatcher with its reservation service; two robot gateways): every task is
submitted to `<ns>/fleet/submit` and followed on `<ns>/fleet/events/*` to its end. The two gateways
drive robots of ONE simulated world (the `fleetrun` driver below), so the simulator sees every
robot when it refuses a second one in a car, a narrow doorway or a single-robot place. `kill`
names a robot put alone on the second gateway, which is stopped (liveliness token gone, tasks
cancelled) while that robot executes a task (after the last submit): the dispatcher must hand its
tasks to others.
The dead robot is taken out of the world (it would otherwise stand in a shared place for ever).

Measured: tasks finished per simulated hour (dispatcher clock, the gateways' simulated seconds)
against a bound (the plans the robots ran, each from where its robot was, summed over the robots,
and never less than the longest: the makespan if no robot ever waited or stood idle), the waits per shared place (every wait must come with its reason), refusals by
the simulator (with reservations: must be 0), and, with `reservations=False` and the simulator in
counting mode, how many times two robots were in one shared place at once.
"""

from __future__ import annotations

import random
import statistics
import threading
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from typing import Any

from schemas import Keys, TaskKind, decode
from schemas.fleet import (
    FleetEvent,
    FleetTaskState,
    ReservationEvent,
    ReserveStatus,
    SubmitReply,
    SubmitRequest,
    SubmitStatus,
    fleet_key,
)
from schemas.messages import OnDemandDatabase
from schemas.robot import TaskEvent, TaskEventKind
from services.common.client import request
from services.common.lifecycle import open_session
from services.common.matching import wait_linked, wait_queryable
from services.common.zconfig import ZenohSettings
from services.dispatcher.adapter import dispatcher_setup
from services.dispatcher.config import DispatcherConfig
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.planner.adapter import planner_setup
from services.planner.tasks import region_nodes
from services.robot_gateway import driver as drivers
from services.robot_gateway.adapter import gateway_setup
from services.robot_gateway.config import GatewayConfig
from services.robot_gateway.sim.fleet import SimFleet, robot_rng
from services.robot_gateway.sim.kinematics import Kinematics
from services.robot_gateway.sim.robot import SimConfig, SimRobot
from services.robot_gateway.sim.world import Exclusive, SiteMap, World

from .bench_fleet import fleet_site
from .fleet_time import STATES, Mark, breakdown, capable_bound

__all__ = ["run_fleet", "FleetRun", "SINGLE_ROBOT"]

_T = "https://w3id.org/tosmnav/tosm#"
#: the paper site's crosswalk between road4 and road5, taken in single file
SINGLE_ROBOT = {"paper": "crosswalk5"}
_NON_GOALS = ("Doorway", "PassengerElevator", "FreightElevator", "Elevator")


@dataclass
class _Shared:
    """The one simulated world the run's gateways drive robots in, and where each robot starts."""

    world: World | None = None
    starts: dict[str, str] = field(default_factory=dict)
    drivers: dict[str, SimRobot] = field(default_factory=dict)


_RUN = _Shared()  # the current run's world (one run at a time per process)


def shared_sim_fleet(*, databases: list[OnDemandDatabase], seed: int = 0, config: SimConfig | None = None,
                     **_kw: Any) -> SimFleet:
    """Driver `fleetrun`: simulated robots of the current run's shared world."""
    world = _RUN.world
    if world is None:
        raise RuntimeError("no fleet run is set up")
    out = {}
    for db in databases:
        kin = Kinematics.from_classes(db.robot_classes, float(db.velocity), db.footprint)
        out[db.robot] = SimRobot(db.robot, kin, world, place=_RUN.starts.get(db.robot) or str(db.located_at),
                                 rng=robot_rng(seed, db.robot), config=config or SimConfig())
    _RUN.drivers.update(out)
    return SimFleet(drivers=out, world=world)


drivers.DRIVERS.setdefault("fleetrun", "bench.fleet_run:shared_sim_fleet")


@dataclass
class FleetRun:
    site: str
    robots: int
    tasks: int
    reservations: bool
    refused: int = 0  # submitted tasks no robot can do (each with its reasons)
    succeeded: int = 0
    failed: list[tuple[str, str, str]] = field(default_factory=list)  # (task, robot, reason) of feasible tasks
    unfinished: int = 0  # feasible tasks without a final event by the timeout (a deadlock would show here)
    makespan: float = 0.0  # dispatcher seconds from the first submit to the last finish
    bound: float = 0.0  # the makespan without waiting: max(longest plan, sum of the plans run / robots)
    capable_bound: float = 0.0  # the same within each group of robots able to do the tasks (`fleet_time`)
    shares: dict[str, float] = field(default_factory=dict)  # fleet_time.STATES -> share of robot time
    critical: str = ""  # the robot executing the longest (the one the makespan waits for)
    critical_shares: dict[str, float] = field(default_factory=dict)
    waits: dict[str, list[float]] = field(default_factory=dict)  # shared place -> each wait (s)
    unexplained_waits: int = 0
    timeouts: int = 0  # reservations that waited past their timeout (the robot re-planned)
    refusals: int = 0  # moves the simulator refused (a second robot in a shared place)
    refusal_reasons: tuple[str, ...] = ()  # the simulator's words for each: who was in which place when
    violations: int = 0  # counting mode: times a second robot was let into a shared place
    still_held: int = 0  # reservations held or waiting when the run ended
    moved: int = 0  # tasks re-assigned from the killed robot
    kept_up: float = 0.0  # robots' simulated seconds per dispatcher second while executing (< 1: the simulation
    # lagged behind the speed-up under load, and the dispatcher's clock, which tasks per hour use, ran ahead)
    busy_share: float = 0.0  # executing time over robots x makespan (what is left: idle, or queued work not sent)
    killed: str = ""
    wall_s: float = 0.0

    @property
    def per_hour(self) -> float:
        return round(self.succeeded / (self.makespan / 3600.0), 2) if self.makespan > 0 else 0.0

    @property
    def bound_per_hour(self) -> float:
        return round(self.succeeded / (self.bound / 3600.0), 2) if self.bound > 0 else 0.0

    @property
    def capable_bound_per_hour(self) -> float:
        return round(self.succeeded / (self.capable_bound / 3600.0), 2) if self.capable_bound > 0 else 0.0

    def mean_waits(self) -> dict[str, float]:
        return {k: round(statistics.mean(v), 1) for k, v in sorted(self.waits.items())}


def tasks_for(kc: KnowledgeCore, n: int, seed: int, avoid: tuple[str, ...] = ()) -> list[SubmitRequest]:
    """n seeded tasks of all four kinds over the leaf places of the site's original robots."""
    rng = random.Random(seed)
    dbs = [kc.ondemand(r) for r in kc.robots()]
    leaves = sorted({p.name for db in dbs for p in db.places if p.is_leaf and p.name in db.can_working_at
                     and not any(c in _NON_GOALS for c in p.classes) and p.name not in avoid})
    out = []
    for i in range(n):
        k = list(TaskKind)[i % 4]
        if k is TaskKind.GUIDANCE:
            out.append(SubmitRequest(task=k, goal=rng.choice(leaves), id=f"task{i}"))
        elif k is TaskKind.DELIVERY:
            out.append(SubmitRequest(task=k, goal=rng.choice(leaves), stuff="stuff1", id=f"task{i}"))
        else:
            out.append(SubmitRequest(task=k, places=tuple(rng.sample(leaves, 2)), id=f"task{i}",
                                     return_home=k is TaskKind.PATROL))
    return out


class _Follow:
    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.final: dict[str, FleetEvent] = {}
        self.fleet: list[FleetEvent] = []
        self.reservations: list[ReservationEvent] = []
        self.refusals: list[TaskEvent] = []
        self.executing: dict[str, str] = {}  # robot -> the task it executes now
        self.planned: dict[str, float] = {}  # gateway task id -> the planned duration of its first plan
        self.marks: list[Mark] = []  # what each robot does when, on the dispatcher's clock
        self.where: dict[str, str] = {}  # task -> the robot whose queue it is in

    def on_fleet(self, sample: Any) -> None:
        e = decode(bytes(sample.payload.to_bytes()), FleetEvent)
        with self.cond:
            self.fleet.append(e)
            if e.final:
                self.final[e.task_id] = e
            if e.state is FleetTaskState.EXECUTING:
                self.executing[e.robot] = e.task_id
            else:  # it ended, or went back to the pool or to another robot
                for r in (e.robot, e.previous_robot):
                    if r and self.executing.get(r) == e.task_id:
                        del self.executing[r]
            self._mark(e)
            self.cond.notify_all()

    def _mark(self, e: FleetEvent) -> None:
        was = self.where.pop(e.task_id, "")
        if was and (was != e.robot or e.state is not FleetTaskState.ASSIGNED):
            self.marks.append(Mark(e.at, was, "dequeued", e.task_id))
        if e.state is FleetTaskState.ASSIGNED and e.robot:
            self.where[e.task_id] = e.robot
            self.marks.append(Mark(e.at, e.robot, "queued", e.task_id))
        elif e.state is FleetTaskState.EXECUTING:
            self.marks.append(Mark(e.at, e.robot, "start", e.task_id))
        elif e.final and e.robot and e.state is not FleetTaskState.QUEUED:
            self.marks.append(Mark(e.at, e.robot, "end", e.task_id))

    def on_reservation(self, sample: Any) -> None:
        e = decode(bytes(sample.payload.to_bytes()), ReservationEvent)
        with self.cond:
            self.reservations.append(e)
            if e.ticket and not e.released:
                self.marks.append(Mark(e.at, e.robot, "wait" if e.status is ReserveStatus.WAITING else "go"))

    def on_robot(self, sample: Any) -> None:
        e = decode(bytes(sample.payload.to_bytes()), TaskEvent)
        if e.kind is TaskEventKind.ACTION_DONE and e.subject == "occupied":
            with self.cond:
                self.refusals.append(e)
        if e.final and e.result is not None and e.result.outcome.value == "succeeded":
            with self.cond:
                self.planned[e.task_id] = e.result.planned_duration

    def wait(self, pred: Any, timeout: float) -> bool:
        with self.cond:
            return self.cond.wait_for(pred, timeout)


@contextmanager
def _sessions(n: int, endpoint: str) -> Iterator[list[Any]]:
    with ExitStack() as stack:
        first = stack.enter_context(open_session(ZenohSettings(mode="peer", listen=(endpoint,))))
        rest = [stack.enter_context(open_session(ZenohSettings(mode="peer", connect=(endpoint,))))
                for _ in range(n - 1)]
        for s in rest:
            wait_linked(s, first)
        yield [first, *rest]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run_fleet(site: str = "paper", *, robots: int = 12, tasks: int = 60, seed: int = 1, speedup: float = 60.0,
              reservations: bool = True, kill: str = "", timeout: float = 900.0, tick: float = 2.0) -> FleetRun:
    import time

    single = SINGLE_ROBOT.get(site, "")
    extra = (f'<{_T}{single}> <{_T}singleRobot> "true"^^<http://www.w3.org/2001/XMLSchema#boolean> .\n'
             if single else "")
    kc, starts = fleet_site(site, robots, seed, turtle_extra=extra)
    todo = tasks_for(kc, tasks, seed, avoid=(single,) if single else ())
    names = kc.robots()
    dbs = [kc.ondemand(r) for r in names]
    exclusive = Exclusive.REFUSE if reservations else Exclusive.COUNT
    _RUN.world = World(SiteMap.from_databases(dbs), start_hour=float(dbs[0].assigned_at or 10.0),
                       exclusive=exclusive)
    _RUN.starts = starts
    _RUN.drivers = {}
    world = _RUN.world
    keys = Keys(f"fleetrun{seed}")
    ns = keys.namespace
    out = FleetRun(site=site, robots=len(names), tasks=len(todo), reservations=reservations, killed=kill)
    follow = _Follow()
    t_wall = time.monotonic()
    with _sessions(6, f"tcp/127.0.0.1:{_free_port()}") as (ks, ps, ga, gb, ds, cs):
        handles: list[Any] = []
        b_handles: list[Any] = []
        try:
            handles += knowledge_setup(kc, keys)(ks, "k1")
            handles += planner_setup(keys)(ps, "p1")
            wait_queryable(ga, keys.plan)
            common = dict(driver="fleetrun", speedup=speedup, tick=tick, reservations=reservations,
                          exclusive=exclusive.value, timeout=60.0)
            others = tuple(r for r in names if r != kill)
            handles += gateway_setup(keys, GatewayConfig(robots=others, **common),  # type: ignore[arg-type]
                                     region_nodes=region_nodes)(ga, "gA")
            handles.append(ga.liveliness().declare_token(keys.alive("gateway", "gA")))
            token_b = None
            if kill:
                b_handles += gateway_setup(keys, GatewayConfig(robots=(kill,), **common),  # type: ignore[arg-type]
                                           region_nodes=region_nodes)(gb, "gB")
                token_b = gb.liveliness().declare_token(keys.alive("gateway", "gB"))
            handles += dispatcher_setup(keys, DispatcherConfig(speedup=speedup, timeout=60.0))(ds, "d1")
            handles.append(cs.declare_subscriber(fleet_key(ns, "events/*"), follow.on_fleet))
            handles.append(cs.declare_subscriber(fleet_key(ns, "reservations/*"), follow.on_reservation))
            handles.append(cs.declare_subscriber(keys.robot("*", "events"), follow.on_robot))
            wait_queryable(cs, fleet_key(ns, "submit"))
            wait_queryable(cs, fleet_key(ns, "reserve"))
            replies: list[SubmitReply] = []
            t0: float | None = None
            for task in todo:
                rep = request(cs, fleet_key(ns, "submit"), task, SubmitReply, 120.0)
                replies.append(rep)
                if t0 is None:
                    t0 = rep.estimate_start or 0.0
            feasible = {r.task_id for r in replies if r.status is not SubmitStatus.REFUSED}
            capable = {r.task_id: frozenset(c.robot for c in r.candidates
                                            if c.feasible or (not c.planned and c.obstacle is None))
                       for r in replies}  # robots not planned but without an obstacle may do it
            out.refused = len(replies) - len(feasible)
            if kill and token_b is not None:
                follow.wait(lambda: kill in follow.executing, timeout)  # killed mid-task
                # the dead robot is taken out of the building first: when its token goes, the
                # dispatcher gives its places to others, who must not find it still inside
                world.remove(kill)
                token_b.undeclare()
                for h in reversed(b_handles):
                    h.undeclare()
                b_handles = []
            follow.wait(lambda: feasible <= set(follow.final), timeout)
        finally:
            for h in reversed(b_handles + handles):
                h.undeclare()
    out.wall_s = round(time.monotonic() - t_wall, 1)
    for tid in feasible:
        end = follow.final.get(tid)
        if end is None:
            out.unfinished += 1
        elif end.state is FleetTaskState.SUCCEEDED:
            out.succeeded += 1
        else:
            out.failed.append((tid, end.robot, end.reason))
    planned = list(follow.planned.values())  # each finished task's plan, from where its robot was, no waits
    out.bound = round(max(max(planned, default=0.0), sum(planned) / max(1, len(names))), 1)
    alive = [r for r in names if r != kill]
    out.capable_bound = round(capable_bound(follow.planned, {t: c - {kill} for t, c in capable.items()},
                                            len(alive)), 1)
    ends = [e.at for e in follow.final.values()]
    out.makespan = round(max(ends, default=0.0) - (t0 or 0.0), 1)
    spent = breakdown(follow.marks, t0 or 0.0, (t0 or 0.0) + out.makespan, alive)
    total = {s: sum(v[s] for r, v in spent.items() if r in alive) for s in STATES}
    whole = out.makespan * max(1, len(alive))
    out.shares = {s: round(total[s] / whole, 3) for s in STATES} if out.makespan > 0 else {}
    if spent and out.makespan > 0:
        out.critical = max((r for r in spent if r in alive), key=lambda r: (spent[r]["executing"] + spent[r]["waiting"], r),
                           default="")
        if out.critical:
            out.critical_shares = {s: round(spent[out.critical][s] / out.makespan, 3) for s in STATES}

    out.moved = sum(1 for e in follow.fleet if kill and e.previous_robot == kill)
    began: dict[str, float] = {}
    busy = 0.0
    for fe in follow.fleet:
        if fe.state is FleetTaskState.EXECUTING:
            began[fe.task_id] = fe.at
        elif fe.task_id in began:
            busy += fe.at - began.pop(fe.task_id)
    out.busy_share = round(busy / (len(names) * out.makespan), 3) if out.makespan > 0 else 0.0
    sims = sum(d.t for r, d in _RUN.drivers.items() if r != kill)  # a robot's clock runs only while it works
    out.kept_up = round(sims / busy, 3) if busy > 0 else 0.0
    for e in follow.reservations:
        if e.status is ReserveStatus.WAITING and not ("held by" in e.reason or "ahead" in e.reason):
            out.unexplained_waits += 1
        if e.status is ReserveStatus.GRANTED and not e.released:
            for r in e.resources:
                out.waits.setdefault(r, []).append(e.waited)
    out.timeouts = sum(1 for e in follow.reservations if e.status is ReserveStatus.TIMED_OUT)
    out.refusals = len(follow.refusals)
    out.refusal_reasons = tuple(f"{e.robot}: {e.reason}" for e in follow.refusals)
    out.violations = len(world.violations)
    granted = sum(1 for e in follow.reservations if e.status is ReserveStatus.GRANTED and not e.released)
    released = sum(1 for e in follow.reservations if e.released)
    out.still_held = max(0, granted - released)
    _RUN.world = None
    return out
