"""Zenoh adapter of the fleet dispatcher.

Declares the queryables `<ns>/fleet/submit` (tosm.SubmitRequest -> tosm.SubmitReply),
`<ns>/fleet/allocate` (tosm.AllocateRequest -> tosm.AllocateReply), `<ns>/fleet/tasks`
(tosm.TasksRequest -> tosm.TaskList), `<ns>/fleet/cancel` (tosm.FleetCancelRequest ->
tosm.FleetCancelReply), the reservation service's `<ns>/fleet/reserve` (tosm.ReserveRequest ->
tosm.ReserveReply), `<ns>/fleet/release` (tosm.ReleaseRequest -> tosm.ReleaseReply) and
`<ns>/fleet/resources` (-> tosm.ResourcesReply), and `<ns>/info/dispatcher/<instance>`; puts
`<ns>/fleet/events/<task_id>` (tosm.FleetEvent) and `<ns>/fleet/reservations/<robot>`
(tosm.ReservationEvent); logs the plans' latencies (`latency.py`) when it stops. A plan's cost includes the expected waits for the shared places it passes. It asks `<ns>/planner/plan/<robot>` (the robot's planner replica; `<ns>/planner/plan` when none declares it) for every cost, `<ns>/knowledge/sparql` for the
site's robots and places, `<ns>/robot/<robot>/task` and `<ns>/robot/<robot>/cancel` to run tasks
(every gateway answers those keys for any robot name; the answer of the gateway that has the robot,
known by its session's zid from `<ns>/info/gateway/*`, is the one that counts),
and follows `<ns>/robot/*/events`, `<ns>/robot/*/state`, `<ns>/knowledge/events` and the
liveliness of `<ns>/alive/gateway/*` (a gateway's robots are lost with its token; when a gateway
comes, `<ns>/robot/*/state` is asked for where its robots stand, which a put before this
dispatcher subscribed would not tell).

With `DispatcherConfig.store` the tasks are kept in a SQLite file (`store.py`) and taken back at
start: a restarted dispatcher lists the same tasks, and re-queues those that were running.

Callbacks never wait on the core: they queue work for one worker thread, which also sends the
tasks to the gateways, so no zenoh thread is held while another waits for a reply. A submission's
plans go out `DispatcherConfig.plan_width` at a time from a thread pool, without the core's lock
(`handlers.py`).
"""

from __future__ import annotations

import functools
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from schemas import (
    ErrorCode,
    Keys,
    MapChanged,
    PlanReply,
    PlanRequest,
    PlanStatus,
    ServiceInfo,
    TosmError,
    decode,
    encode,
)
from schemas.fleet import (
    ReleaseRequest,
    ReservationEvent,
    ReserveRequest,
    fleet_events_key,
    fleet_key,
    reservation_events_key,
)
from schemas.robot import CancelRequest, RobotState, TaskEvent, TaskEventKind, TaskReply
from services.common.bus import Publisher, Reply, Request, msgpack_encoding, serve, serve_info
from services.common.client import (
    SPARQL_QUERY,
    KnowledgeClient,
    NoReply,
    raise_error_reply,
    request_bytes,
    request_plan,
)
from services.common.logs import get_logger, kv
from services.common.replica_reads import ReplicaReads

from .bounds import Geometry, geometry_of
from .config import DispatcherConfig
from .core import DispatcherCore
from .handlers import DispatcherHandlers
from .latency import PlanLatency
from .obstacles import PlaceKinds
from .resources import shared_resources
from .sharing import ResourceService, planning_with_waits
from .site import PLACES_QUERY, changes_places, place_kinds, stuff_place, stuff_query
from .store import TaskStore
from .table import Effects

__all__ = ["dispatcher_setup"]

log = get_logger("dispatcher")


def _site(session: Any, keys: Keys, cfg: DispatcherConfig, stop: threading.Event
          ) -> tuple[tuple[str, ...], PlaceKinds] | None:
    """The site's robots and place kinds, waiting for the knowledge service to come up (None: asked
    to stop while waiting)."""
    deadline = time.monotonic() + cfg.startup_timeout
    knowledge = KnowledgeClient(session, keys, timeout=cfg.timeout)
    while True:
        try:
            body, _enc = request_bytes(session, keys.sparql, PLACES_QUERY.encode(), SPARQL_QUERY, cfg.timeout)
            return knowledge.robots(), place_kinds(body)
        except TosmError as exc:
            if exc.code not in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT) or time.monotonic() > deadline:
                raise
            log.info("waiting for the knowledge service", extra=kv(error=exc.message))
            if stop.wait(0.5):
                return None


def _ask_gateways(session: Any, key: str, msg: Any, timeout: float) -> list[tuple[str, TaskReply]]:
    """Ask every gateway that answers `key` (each gateway answers for any robot name: only the one that
    has the robot can accept), with the zid of each replier. Error replies are raised when nobody
    answered well; no answer at all is NoReply (UNAVAILABLE)."""
    import zenoh

    ok: list[tuple[str, TaskReply]] = []
    errs: list[bytes] = []
    for r in session.get(key, payload=encode(msg), encoding=zenoh.Encoding(msgpack_encoding(msg.TYPE)),
                         target=zenoh.QueryTarget.ALL, consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout):
        zid = str(r.replier_id) if r.replier_id is not None else ""
        if r.ok is not None:
            try:
                ok.append((zid, decode(bytes(r.ok.payload.to_bytes()), TaskReply)))
            except TosmError:
                continue
        else:
            errs.append(bytes(r.err.payload.to_bytes()))
    if not ok and errs:
        raise_error_reply(key, errs[0], timeout)
    if not ok:
        raise NoReply(f"no robot gateway answers {key}: is it running?", ErrorCode.UNAVAILABLE)
    return ok


def _robot_places(session: Any, keys: Keys, robots: set[str], timeout: float) -> dict[str, str]:
    """Where each of these robots stands, from its gateway's latest state (`<ns>/robot/*/state`
    answers it): the state a gateway put before this dispatcher subscribed is not heard again until
    the robot's first task, and without its place a robot has no lower bound and is planned for
    every task."""
    import zenoh

    out: dict[str, str] = {}
    for r in session.get(keys.robot("*", "state"), timeout=timeout, consolidation=zenoh.ConsolidationMode.NONE):
        if r.ok is None:
            continue
        try:
            s = decode(bytes(r.ok.payload.to_bytes()), RobotState)
        except TosmError:
            continue
        if s.robot in robots and s.place:
            out[s.robot] = s.place
    return out


def _pick(replies: list[tuple[str, TaskReply]], owner: str) -> TaskReply:
    """The reply that counts: an acceptance, else the refusal of the gateway that has the robot."""
    accepted = [m for _z, m in replies if m.accepted]
    mine = [m for z, m in replies if owner and z == owner]
    return (accepted or mine or [m for _z, m in replies])[0]


def _sharing(knowledge: KnowledgeClient, robots: tuple[str, ...], clock: Callable[[], float]) -> ResourceService:
    """The reservation service over the site's shared places (read once, from every robot's database)."""
    dbs = []
    for r in robots:
        try:
            dbs.append(knowledge.ondemand(r))
        except TosmError as exc:
            log.warning("no database for the shared places", extra=kv(robot=r, error=exc.message))
    shared = shared_resources(dbs)
    log.info("shared places", extra=kv(count=len(shared), places=sorted(shared)))
    return ResourceService(shared, clock)


class _Expiry:
    """Withdraws the reservation requests that waited past their timeout, a few times a second."""

    def __init__(self, tick: Callable[[], None], period: float = 0.2) -> None:
        self.stop = threading.Event()
        self.tick, self.period = tick, period
        self.thread = threading.Thread(target=self._loop, name="reservation-expiry", daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while not self.stop.wait(self.period):
            try:
                self.tick()
            except Exception as exc:  # noqa: BLE001 - the boundary: log it, keep expiring
                log.error("reservation expiry failed", extra=kv(error=repr(exc)))

    def undeclare(self) -> None:
        self.stop.set()
        self.thread.join(5.0)


class _Pool:
    """The threads a submission's plans are made on."""

    def __init__(self, width: int) -> None:
        self.executor = ThreadPoolExecutor(max_workers=max(1, width), thread_name_prefix="dispatcher-plan")

    def undeclare(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)


class _LatencyLog:
    """Logs the plan latencies when the dispatcher stops (`PlanLatency.summary`), with what the
    submissions' rounds did (`DispatcherHandlers.totals`)."""

    def __init__(self, latency: PlanLatency, totals: Callable[[], dict[str, int]]) -> None:
        self.latency, self.totals = latency, totals

    def undeclare(self) -> None:
        log.info("plan latency", extra=kv(**self.latency.summary(), **self.totals()))


class _Worker:
    """One thread that runs queued work in order (robot events, starts, cancels, liveliness)."""

    def __init__(self) -> None:
        self.q: queue.Queue[Callable[[], None] | None] = queue.Queue()
        self.thread = threading.Thread(target=self._loop, name="dispatcher-worker", daemon=True)
        self.thread.start()

    def put(self, fn: Callable[[], None]) -> None:
        self.q.put(fn)

    def _loop(self) -> None:
        while (fn := self.q.get()) is not None:
            try:
                fn()
            except Exception as exc:  # noqa: BLE001 - the boundary: log it, keep dispatching
                log.error("dispatcher work failed", extra=kv(error=repr(exc)))

    def undeclare(self) -> None:
        self.q.put(None)
        self.thread.join(10.0)


def dispatcher_setup(keys: Keys, cfg: DispatcherConfig, service: str = "dispatcher",
                     stop: threading.Event | None = None) -> Any:
    def setup(session: Any, instance: str) -> list[Any]:
        ns = keys.namespace
        pub = Publisher(session)
        store = TaskStore(cfg.store)  # the tasks of a previous run, and the clock goes on from their last change
        t0, speed, since = time.monotonic(), (cfg.speedup if cfg.speedup > 0 else 1.0), store.last_time()

        def clock() -> float:
            return round(since + (time.monotonic() - t0) * speed, 3)

        store.clock = clock
        latency = PlanLatency()

        def plan(req: PlanRequest) -> PlanReply:
            t_ask = time.perf_counter()
            try:
                rep = request_plan(session, keys, req, cfg.timeout)
            except TosmError as exc:
                latency.record(time.perf_counter() - t_ask, None, exc.message)
                return PlanReply(status=PlanStatus.ERROR, robot=req.robot, task=req.task,
                                 reason=f"the planner did not plan it: {exc.message}")
            latency.record(time.perf_counter() - t_ask, rep.timings_ms)
            return rep

        replicas = ReplicaReads(session, keys) if cfg.read_replicas else None
        knowledge = KnowledgeClient(session, keys, timeout=cfg.timeout)
        # the geometries' reads (a robot's whole database), through the read replicas when asked to:
        # each at least at the revision of the last map change heard (`saw` in on_map)
        reads = KnowledgeClient(session, keys, timeout=cfg.timeout, replicas=replicas) if replicas else knowledge

        def geometry(robot: str) -> Geometry | None:  # asked once per robot and map change
            try:
                return geometry_of(reads.ondemand(robot))
            except TosmError as exc:
                log.warning("no geometry for the lower bounds", extra=kv(robot=robot, error=exc.message))
                return None

        def locate(stuff: str) -> str | None:  # where the stuff is now: it bounds the robots of a delivery
            q = stuff_query(stuff)
            try:
                return stuff_place(request_bytes(session, keys.sparql, q.encode(), SPARQL_QUERY, cfg.timeout)[0]) \
                    if q else None
            except TosmError:
                return None  # no bound from it: the robots are planned

        site = _site(session, keys, cfg, stop or threading.Event())
        if site is None:
            return []  # stopped before the knowledge service came up
        robots, places = site
        sharing = _sharing(knowledge, robots, clock)

        plan_with_waits = planning_with_waits(plan, sharing)

        core = DispatcherCore(lambda req: plan_with_waits(req).reply, checked=plan_with_waits, clock=clock,
                              places=places, max_attempts=cfg.max_attempts, geometry=geometry, locate=locate,
                              waits=lambda: dict(sharing.waits()))
        core.know_robots(robots)
        worker = _Worker()
        stale = threading.Event()

        def refresh() -> None:
            if stale.is_set():
                stale.clear()
                try:
                    body, _e, _key = reads.sparql(PLACES_QUERY)
                    core.places = place_kinds(body)
                    core.forget_geometry()  # areas, widths and elevators may have changed: asked again when needed
                except TosmError as exc:
                    log.warning("could not refresh the site's places", extra=kv(error=exc.message))

        def run(eff: Effects) -> None:  # called with the core's lock held
            records = core.stored(eff)
            store.save(records)  # durable before anyone hears of it
            core.written(records)
            for ev in eff.events:
                pub.put(fleet_events_key(ns, ev.task_id), ev)
            for robot, tid in eff.starts:
                worker.put(functools.partial(start, robot, tid, core.start_request(tid)))
            for robot, tid in eff.cancels:
                worker.put(functools.partial(cancel, robot, tid))

        pool = _Pool(cfg.plan_width)
        handlers = DispatcherHandlers(core, keys, run, before=refresh, plans=pool.executor.map,
                                      width=max(1, cfg.plan_width))

        def start(robot: str, tid: str, req: PlanRequest) -> None:
            try:
                rep = _pick(_ask_gateways(session, keys.robot(robot, "task"), req, cfg.timeout), owners.get(robot, ""))
                ok, why = rep.accepted, rep.reason
            except TosmError as exc:
                ok, why = False, exc.message
            log.info("task sent", extra=kv(robot=robot, task=tid, accepted=ok, reason=why))
            handlers.apply(lambda: core.start_answer(robot, tid, ok, why))

        def cancel(robot: str, tid: str) -> None:
            try:
                _ask_gateways(session, keys.robot(robot, "cancel"), CancelRequest(robot=robot, task_id=tid), cfg.timeout)
            except TosmError as exc:
                log.warning("cancel not delivered", extra=kv(robot=robot, task=tid, error=exc.message))

        places_seen: dict[str, str] = {}
        gateways: dict[str, tuple[str, ...]] = {}  # gateway instance -> its robots
        owners: dict[str, str] = {}  # robot -> the zid of its gateway's session
        departed: set[str] = set()  # robots whose gateway's token went: a late state does not bring them back

        def on_state(sample: Any) -> None:
            try:
                s = decode(bytes(sample.payload.to_bytes()), RobotState)
            except TosmError:
                return
            if places_seen.get(s.robot) != s.place:
                places_seen[s.robot] = s.place
                worker.put(lambda: None if s.robot in departed else  # checked in turn, after any gateway_down
                           handlers.apply(lambda: core.robot_seen(s.robot, s.place)))

        def on_event(sample: Any) -> None:
            try:
                ev = decode(bytes(sample.payload.to_bytes()), TaskEvent)
            except TosmError:
                return
            if ev.final or ev.kind is TaskEventKind.ACCEPTED:
                worker.put(lambda: handlers.apply(lambda: core.robot_event(ev)))

        def gateway_up(inst: str) -> None:
            names: list[str] = []
            for r in session.get(keys.info("gateway", inst), timeout=cfg.timeout):
                if r.ok is None:
                    continue
                try:
                    info = decode(bytes(r.ok.payload.to_bytes()), ServiceInfo)
                except TosmError:
                    continue
                for robot in filter(None, info.site.split(",")):
                    names.append(robot)
                    owners[robot] = str(r.replier_id) if r.replier_id is not None else ""
            gateways[inst] = tuple(names)
            departed.difference_update(names)
            where = _robot_places(session, keys, set(names), cfg.timeout)
            for robot in names:
                handlers.apply(functools.partial(core.robot_seen, robot, where.get(robot, "")))

        def put_reservations(events: list[ReservationEvent]) -> None:
            for e in events:
                pub.put(reservation_events_key(ns, e.robot), e)
                log.info("reservation", extra=kv(robot=e.robot, status=e.status.value, resources=list(e.resources),
                                                 released=e.released, reason=e.reason))

        def gateway_down(inst: str) -> None:
            for r in gateways.pop(inst, ()):
                departed.add(r)
                places_seen.pop(r, None)
                put_reservations(sharing.robot_lost(r, f"{r} left the bus (gateway {inst}'s liveliness token is gone)"))
                handlers.apply(functools.partial(core.robot_lost, r,
                                                 f"left the bus (gateway {inst}'s liveliness token is gone)"))

        def on_token(sample: Any) -> None:
            import zenoh

            inst = str(sample.key_expr).rsplit("/", 1)[-1]
            if sample.kind == zenoh.SampleKind.PUT:
                worker.put(lambda: gateway_up(inst))
            else:
                worker.put(lambda: gateway_down(inst))

        def on_map(sample: Any) -> None:
            event: MapChanged | None = None
            try:
                event = decode(bytes(sample.payload.to_bytes()), MapChanged)
                changed = changes_places(event)
            except TosmError:
                changed = True  # unreadable: assume the worst
            if changed:
                if replicas is not None and event is not None:
                    reads.saw(event.revision)  # what is read again is at least as new as this change
                stale.set()

        handlers.apply(lambda: core.restore(store.load()))
        out: list[Any] = [
            store,  # closed last
            _LatencyLog(latency, lambda: dict(handlers.totals)),
            worker,
            pool,
            session.declare_subscriber(keys.events, on_map),
            session.declare_subscriber(keys.robot("*", "state"), on_state),
            session.declare_subscriber(keys.robot("*", "events"), on_event),
            session.liveliness().declare_subscriber(f"{ns}/alive/gateway/*", on_token, history=True),
        ]
        if replicas is not None:
            out.append(replicas)
        out += [serve(session, keys, key, fn, service=service, instance=instance)
                for key, fn in handlers.routes().items()]

        def reserve(req: Request) -> Reply:
            rep, evs = sharing.reserve(decode(req.payload, ReserveRequest))
            put_reservations(evs)
            return Reply(ok=True, payload=encode(rep), encoding=msgpack_encoding(rep.TYPE))

        def release(req: Request) -> Reply:
            rep, evs = sharing.release(decode(req.payload, ReleaseRequest))
            put_reservations(evs)
            return Reply(ok=True, payload=encode(rep), encoding=msgpack_encoding(rep.TYPE))

        def resources(_req: Request) -> Reply:
            rep = sharing.resources()
            return Reply(ok=True, payload=encode(rep), encoding=msgpack_encoding(rep.TYPE))

        out += [serve(session, keys, fleet_key(ns, leaf), fn, service=service, instance=instance)
                for leaf, fn in (("reserve", reserve), ("release", release), ("resources", resources))]
        out.append(_Expiry(lambda: put_reservations(sharing.expire())))

        def info() -> ServiceInfo:
            with handlers.lock:
                return ServiceInfo(service=service, instance=instance, site=",".join(core.live()))

        out.append(serve_info(session, keys, service, instance, info))
        log.info("dispatcher ready", extra=kv(robots=list(robots), places=len(places), speedup=speed))
        return out

    return setup
