"""A campus run: a fleet of simulated robots of mixed kinds on a big site, every service its own
OS process, tasks arriving as a stream over simulated time, to the end of the last feasible task.

    res = run_campus(CampusConfig(site="x10", robots=100, speedup=10))

Processes (`tosmnav.processes`, stopped by pid; every one a peer of one router on loopback, multicast
off): the router; the knowledge primary, loading the site with its robots copied (`campus_site`);
`replicas` knowledge read replicas; `planners` planner replicas (robots shared by rendezvous
hashing on `plan/<robot>`); the dispatcher with its reservation service; `gateways` robot gateways,
each simulating its share of the robots (round robin over the robots, so kinds are mixed in each).
This process only submits tasks to `<ns>/fleet/submit` at their arrival times (`local_stream`:
each robot its own stream of one task per `interval` simulated seconds, drawn from the places it
reaches from its start within `reach_s` simulated seconds, for `sim_s` simulated seconds; simulated
time runs `speedup` times the wall clock, as on the dispatcher's and the gateways' clocks) and
follows `<ns>/fleet/events/*`, `<ns>/fleet/reservations/*` and `<ns>/robot/*/events`.

Measured: tasks submitted, refused (by reason), succeeded, failed, unfinished; how late the
submits went against their arrival times (the machine keeping up with the speed-up, or not);
the dispatcher's plan latencies (the round trip to the planner replicas over the bus, and the
planners' own time, logged by the dispatcher when it stops); reservation violations (two robots
holding one shared place at once, from the grant and release events) and the simulators'
refusals (a robot moved into a shared place another robot of its gateway held); where the robots'
time went (`fleet_time.breakdown`); the peak resident memory (VmHWM) of every process and of the
children it started (the knowledge service's SPARQL readers), read from /proc at the end.
"""

from __future__ import annotations

import json
import os
import tempfile
import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from schemas import Keys, PlanRequest, TaskKind, decode
from schemas.fleet import FleetTaskState, ReserveStatus, SubmitReply, SubmitStatus, fleet_key
from schemas.replica import REPLICA_SERVICE, ReplicaStatus, replica_key
from services.common.client import request, request_bytes, request_plan, service_infos
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings, free_endpoint
from tosmnav.processes import ProcessGroup, wait_for_services

from .campus_site import campus_site
from .campus_tasks import Arrival, local_stream, robot_reach
from .fleet_run import _Follow
from .fleet_time import STATES, breakdown
from .procmem import cpu_seconds, tree_memory

__all__ = ["CampusConfig", "CampusRun", "run_campus", "overlaps"]


@dataclass(frozen=True, kw_only=True)
class CampusConfig:
    site: str = "x10"
    robots: int = 100
    sim_s: float = 3600.0  # tasks arrive over this many simulated seconds
    interval: float = 600.0  # simulated seconds between one robot's tasks, on average
    reach_s: float = 150.0  # a robot's tasks are at places it reaches from its start in this many simulated s
    speedup: float = 10.0  # simulated seconds per wall second
    tick: float = 5.0  # simulated seconds between the robots' state reports
    planners: int = 2
    replicas: int = 1
    gateways: int = 2
    plan_width: int = 8  # the dispatcher's --plan-width: a task's plans in flight at once
    submitters: int = 8  # threads submitting the stream: submits in flight at once
    seed: int = 1
    sparql_timeout: float = 60.0  # the primary's --sparql-timeout (the replica's snapshot pages are queries)
    start_timeout: float = 400.0  # wall seconds for every process to come up (x100: the knowledge load)
    finish_timeout: float = 1800.0  # wall seconds after the last submit for the last task to end
    log_dir: Path | None = None  # each process's log here (default: a temporary directory)


@dataclass
class CampusRun:
    config: dict[str, Any]
    kinds: dict[str, int] = field(default_factory=dict)  # robot class -> how many
    near_places: dict[str, int] = field(default_factory=dict)  # task places per robot within reach_s: min/p50/max
    task_kinds: dict[str, int] = field(default_factory=dict)  # the stream's tasks by kind
    submitted: int = 0
    refused: int = 0
    refusal_reasons: dict[str, int] = field(default_factory=dict)
    queued_at_submit: int = 0  # accepted with no capable robot on the bus then
    succeeded: int = 0
    failed: list[tuple[str, str, str]] = field(default_factory=list)
    unfinished: list[str] = field(default_factory=list)
    submit_lag_s: dict[str, float] = field(default_factory=dict)  # wall s behind the arrival times
    submit_ms: dict[str, float] = field(default_factory=dict)  # the submit round trip
    plan_latency: dict[str, Any] = field(default_factory=dict)  # the dispatcher's, see latency.py
    violations: int = 0
    simulator_refusals: int = 0
    reservations: int = 0
    timeouts: int = 0
    # where the waits were: timed-out asks by shared place (the most), the simulated s a grant
    # waited (p50/p90/max) and a chain was held from grant to release, and the places held longest
    timeouts_by_place: dict[str, int] = field(default_factory=dict)
    grant_wait_s: dict[str, float] = field(default_factory=dict)
    hold_s: dict[str, float] = field(default_factory=dict)
    held_longest: dict[str, float] = field(default_factory=dict)
    shares: dict[str, float] = field(default_factory=dict)  # fleet_time.STATES over robots x makespan
    shares_by_kind: dict[str, dict[str, float]] = field(default_factory=dict)
    window_shares: dict[str, float] = field(default_factory=dict)  # the same while tasks were arriving
    longest_task: tuple[str, str, float] = ("", "", 0.0)  # (task, robot, simulated s from start to end)
    # each succeeded task's time from start to end on the dispatcher's clock over its plan's duration:
    # above 1 by the waits for shared places, and by the simulation lagging behind the speed-up
    run_over_plan: dict[str, float] = field(default_factory=dict)
    makespan_s: float = 0.0  # simulated s from the first arrival to the last end
    per_sim_hour: float = 0.0
    memory_mb: dict[str, dict[str, float]] = field(default_factory=dict)
    cpu_s: dict[str, float] = field(default_factory=dict)  # each process's own CPU seconds over the run (not its children)
    # each knowledge read replica at the end against the primary: revision, deltas applied, catch-ups
    replica_status: dict[str, dict[str, Any]] = field(default_factory=dict)
    exit_codes: dict[str, int] = field(default_factory=dict)
    start_wall_s: float = 0.0
    warm_s: float = 0.0  # wall s to plan once for every robot before the stream (the planners' caches)
    run_wall_s: float = 0.0
    load: tuple[float, float] = (0.0, 0.0)  # 1-minute load average at the start and the end


def overlaps(events: list[Any]) -> int:
    """Times a robot was granted a shared place another robot held (granted, not yet released):
    from the reservation events, in the order heard."""
    holder: dict[str, str] = {}
    bad = 0
    for e in sorted(events, key=lambda e: e.at):
        if e.status is not ReserveStatus.GRANTED:
            continue
        for r in e.resources:
            if e.released:
                if holder.get(r) == e.robot:
                    del holder[r]
            elif holder.get(r, e.robot) != e.robot:
                bad += 1
            else:
                holder[r] = e.robot
    return bad


def reservation_breakdown(events: list[Any]) -> dict[str, Any]:
    """Where the waits for shared places were, from the reservation events in the order heard:
    timed-out asks by place, each grant's wait, each hold's length (grant to release, per robot and
    place) and the places with the most held time (simulated s)."""
    timeouts: Counter[str] = Counter()
    waits: list[float] = []
    holds: list[float] = []
    held: Counter[str] = Counter()
    since: dict[tuple[str, str], float] = {}
    for e in sorted(events, key=lambda e: e.at):
        if e.status is ReserveStatus.TIMED_OUT:
            timeouts.update(e.resources)
        elif e.status is ReserveStatus.GRANTED and not e.released:
            waits.append(e.waited)
            for r in e.resources:
                since.setdefault((e.robot, r), e.at)
        elif e.status is ReserveStatus.GRANTED:
            for r in e.resources:
                at = since.pop((e.robot, r), None)
                if at is not None:
                    holds.append(e.at - at)
                    held[r] += e.at - at

    def spread(xs: list[float]) -> dict[str, float]:
        if not xs:
            return {}
        s = sorted(xs)
        return {"p50": round(s[len(s) // 2], 1), "p90": round(s[int(0.9 * (len(s) - 1))], 1),
                "max": round(s[-1], 1), "n": len(s)}

    return {"timeouts_by_place": dict(timeouts.most_common(6)), "grant_wait_s": spread(waits),
            "hold_s": spread(holds), "held_longest": {r: round(v, 1) for r, v in held.most_common(6)}}


def _ms(xs: list[float]) -> dict[str, float]:
    if not xs:
        return {}
    s = sorted(xs)
    return {"p50": round(s[len(s) // 2] * 1e3, 1), "p99": round(s[min(len(s) - 1, int(0.99 * len(s)))] * 1e3, 1),
            "max": round(s[-1] * 1e3, 1), "n": len(s)}


def _plan_latency(log: Path) -> dict[str, Any]:
    """The dispatcher's last "plan latency" line (it logs one when it stops)."""
    found: dict[str, Any] = {}
    if log.exists():
        for line in log.read_text(errors="replace").splitlines():
            if '"plan latency"' in line:
                rec = json.loads(line)
                found = {k: v for k, v in rec.items() if k not in ("ts", "level", "logger", "msg", "service")}
    return found


def _start(cfg: CampusConfig, group: ProcessGroup, endpoint: str, site_file: Path, robots: list[str],
           session: Any, keys: Keys) -> None:
    ns = ("--namespace", keys.namespace)
    conn = ("--connect", endpoint)
    group.spawn("router", "router", "--listen", endpoint, *ns)
    # a replica copies the primary's map from <ns>/knowledge/snapshot; the longer SPARQL limit is for a
    # primary without it, whose ordered CONSTRUCT pages each sort the whole graph (past the default 10 s
    # at 100x on a loaded machine)
    group.spawn("knowledge", "knowledge", *conn, "--site", str(site_file), "--sparql-timeout",
                str(cfg.sparql_timeout), *ns)
    wait_for_services(session, keys, {"knowledge": 1}, cfg.start_timeout, group.check_alive)
    for i in range(cfg.replicas):
        group.spawn(f"replica{i + 1}", "knowledge", "--replica", *conn, *ns)
    for i in range(cfg.planners):
        group.spawn(f"planner{i + 1}", "planner", *conn, *ns)
    group.spawn("dispatcher", "dispatcher", *conn, "--speedup", str(cfg.speedup), "--timeout", "120",
                "--plan-width", str(cfg.plan_width), *(("--read-replicas",) if cfg.replicas else ()), *ns)
    for g in range(cfg.gateways):
        mine = robots[g::cfg.gateways]
        group.spawn(f"gateway{g + 1}", "gateway", *conn, "--robots", ",".join(mine), "--speedup", str(cfg.speedup),
                    "--tick", str(cfg.tick), "--seed", str(cfg.seed + g), *ns)
    want = {"knowledge": 1, REPLICA_SERVICE: cfg.replicas, "planner": cfg.planners, "dispatcher": 1,
            "gateway": cfg.gateways}
    wait_for_services(session, keys, want, cfg.start_timeout, group.check_alive)
    deadline = time.monotonic() + cfg.start_timeout
    idle = threading.Event()  # never set: the poll's pause
    while True:  # until the dispatcher has every robot live (it asks each gateway for its robots)
        live = {r for i in service_infos(session, keys, "dispatcher") for r in i.site.split(",") if r}
        if set(robots) <= live:
            return
        group.check_alive()
        if time.monotonic() > deadline:
            raise TimeoutError(f"the dispatcher has {len(live)} of {len(robots)} robots live after "
                               f"{cfg.start_timeout:g} s")
        idle.wait(0.5)


def _warm(session: Any, keys: Keys, starts: dict[str, str]) -> None:
    """One plan per robot (to where it stands) on its planner replica, four at a time: the stream
    then meets planners with every robot's database and model cached, as on a site that has run
    for a while, and the first minutes of the run do not measure the caches filling."""
    def one(robot: str) -> None:
        request_plan(session, keys, PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal=starts[robot],
                                                start=starts[robot]), 300.0)

    with ThreadPoolExecutor(4) as pool:
        list(pool.map(one, sorted(starts)))


def _submit_all(session: Any, keys: Keys, stream: list[Arrival], speedup: float, out: CampusRun,
                follow: _Follow, submitters: int = 8) -> tuple[set[str], float]:
    """Submit each task at its arrival time, from `submitters` threads (one submit takes the
    dispatcher longer than the gap between arrivals at a hundred robots, so one at a time would
    fall behind the stream); the feasible tasks' ids and the dispatcher's time of the first submit."""
    pause = threading.Event()
    lags: list[float] = []
    rtts: list[float] = []
    feasible: set[str] = set()
    reasons: Counter[str] = Counter()
    lock = threading.Lock()

    def send(a: Arrival, due: float) -> None:
        sent = time.monotonic()
        rep = request(session, fleet_key(keys.namespace, "submit"), a.task, SubmitReply, 300.0)
        rtt = time.monotonic() - sent
        with lock:
            lags.append(max(0.0, sent - due))
            rtts.append(rtt)
            out.submitted += 1
            if rep.status is SubmitStatus.REFUSED:
                kinds = sorted({c.obstacle.value for c in rep.candidates if c.obstacle is not None})
                reasons[f"{'+'.join(kinds) or 'none'}: e.g. {rep.reason[:120]}"] += 1
            else:
                feasible.add(rep.task_id)
                out.queued_at_submit += rep.status is SubmitStatus.QUEUED

    t0 = time.monotonic()
    with ThreadPoolExecutor(max(1, submitters), thread_name_prefix="submit") as pool:
        done = []
        for a in stream:
            due = t0 + a.at / speedup
            now = time.monotonic()
            if due > now:
                pause.wait(due - now)
            done.append(pool.submit(send, a, due))
        for f in done:
            f.result()  # a failed submit is the run's error, not a lost task
    out.refused = sum(reasons.values())
    out.refusal_reasons = dict(reasons.most_common(8))
    out.submit_lag_s = {k: v / 1e3 for k, v in _ms(lags).items() if k != "n"}
    out.submit_ms = _ms(rtts)
    with follow.cond:
        first = min((e.at for e in follow.fleet), default=0.0)  # the first task's first event
    return feasible, first


def run_campus(cfg: CampusConfig) -> CampusRun:
    out = CampusRun(config={k: (str(v) if isinstance(v, Path) else v) for k, v in cfg.__dict__.items()})
    t_wall = time.monotonic()
    out.load = (os.getloadavg()[0], 0.0)
    turtle, fleet, kc = campus_site(cfg.site, cfg.robots, cfg.seed)
    near = robot_reach(kc, fleet.robots, fleet.starts, fleet.copy_of, bound_s=cfg.reach_s)
    del kc
    stream = local_stream(near, sim_s=cfg.sim_s, interval=cfg.interval, seed=cfg.seed)
    sizes = sorted(len(n.costs) for n in near.values())
    out.near_places = {"min": sizes[0], "p50": sizes[len(sizes) // 2], "max": sizes[-1]}
    out.task_kinds = dict(Counter(a.task.task.value for a in stream))
    out.kinds = dict(Counter(fleet.kinds[r] for r in fleet.robots))
    keys = Keys(f"campus{cfg.seed}")
    endpoint = free_endpoint()
    with tempfile.TemporaryDirectory(prefix="campus") as tmp:
        log_dir = cfg.log_dir or Path(tmp)
        site_file = Path(tmp) / f"{cfg.site}-{cfg.robots}.ttl"
        site_file.write_text(turtle)
        del turtle
        group = ProcessGroup(log_dir=log_dir)
        follow = _Follow()
        try:
            with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as session:
                _start(cfg, group, endpoint, site_file, fleet.robots, session, keys)
                out.start_wall_s = round(time.monotonic() - t_wall, 1)
                _warm(session, keys, fleet.starts)
                out.warm_s = round(time.monotonic() - t_wall - out.start_wall_s, 1)
                ns = keys.namespace
                subs = [session.declare_subscriber(fleet_key(ns, "events/*"), follow.on_fleet),
                        session.declare_subscriber(fleet_key(ns, "reservations/*"), follow.on_reservation),
                        session.declare_subscriber(keys.robot("*", "events"), follow.on_robot)]
                t_run = time.monotonic()
                feasible, t0 = _submit_all(session, keys, stream, cfg.speedup, out, follow, cfg.submitters)
                deadline = time.monotonic() + cfg.finish_timeout
                while not follow.wait(lambda: feasible <= set(follow.final), 5.0):
                    group.check_alive()
                    if time.monotonic() > deadline:
                        break
                out.run_wall_s = round(time.monotonic() - t_run, 1)
                out.replica_status = _replica_status(session, keys)
                out.memory_mb = {name: tree_memory(p.pid) for name, p in group.procs.items()}
                out.memory_mb["campus driver"] = tree_memory(os.getpid(), children=False)
                out.cpu_s = {name: round(cpu_seconds(p.pid), 1) for name, p in group.procs.items()}
                for s in subs:
                    s.undeclare()
        finally:
            out.exit_codes = group.stop(timeout=30.0)
        out.plan_latency = _plan_latency(log_dir / "dispatcher.log")
    _results(out, follow, feasible, t0, fleet.robots, fleet.kinds, cfg.sim_s)
    out.load = (out.load[0], os.getloadavg()[0])
    return out


def _replica_status(session: Any, keys: Keys) -> dict[str, dict[str, Any]]:
    """Where each read replica stands against the primary (the primary's revision asked first: a
    replica that follows is at it or a few deltas behind, one stuck in catch-ups far behind)."""
    primary = max((i.revision for i in service_infos(session, keys, "knowledge", timeout=10.0)), default=-1)
    out: dict[str, dict[str, Any]] = {}
    for info in sorted(service_infos(session, keys, REPLICA_SERVICE, timeout=10.0), key=lambda i: i.instance):
        body, _enc = request_bytes(session, replica_key(keys.namespace, info.instance, "status"), b"", "", 30.0)
        st = decode(body, ReplicaStatus)
        out[info.instance] = {"revision": st.revision, "primary_revision": primary, "applied": st.applied,
                              "catch_ups": st.catch_ups, "last_catch_up": st.last_catch_up[:120],
                              "forwarded": st.forwarded, "served": st.served}
    return out


def _shares(spent: dict[str, dict[str, float]], robots: list[str], span: float) -> dict[str, float]:
    whole = span * max(1, len(robots))
    return {s: round(sum(spent[r][s] for r in robots if r in spent) / whole, 3) for s in STATES} if whole > 0 else {}


def _results(out: CampusRun, follow: _Follow, feasible: set[str], t0: float, robots: list[str],
             kinds: dict[str, str], sim_s: float) -> None:
    for tid in sorted(feasible):
        end = follow.final.get(tid)
        if end is None:
            out.unfinished.append(tid)
        elif end.state is FleetTaskState.SUCCEEDED:
            out.succeeded += 1
        else:
            out.failed.append((tid, end.robot, end.reason))
    ends = [e.at for e in follow.final.values()]
    out.makespan_s = round(max(ends, default=t0) - t0, 1)
    out.per_sim_hour = round(out.succeeded / (out.makespan_s / 3600.0), 1) if out.makespan_s > 0 else 0.0
    spent = breakdown(follow.marks, t0, t0 + out.makespan_s, robots)
    out.shares = _shares(spent, robots, out.makespan_s)
    for kind in sorted(set(kinds.values())):
        out.shares_by_kind[kind] = _shares(spent, [r for r in robots if kinds[r] == kind], out.makespan_s)
    window = min(sim_s, out.makespan_s)
    out.window_shares = _shares(breakdown(follow.marks, t0, t0 + window, robots), robots, window)
    began: dict[str, tuple[str, float]] = {}
    ratios: list[float] = []
    for m in sorted(follow.marks, key=lambda m: m.at):
        if m.what == "start":
            began[m.task] = (m.robot, m.at)
        elif m.what == "end" and m.task in began:
            robot, at = began.pop(m.task)
            if m.at - at > out.longest_task[2]:
                out.longest_task = (m.task, robot, round(m.at - at, 1))
            if follow.planned.get(m.task, 0.0) > 0:
                ratios.append((m.at - at) / follow.planned[m.task])
    if ratios:
        ratios.sort()
        out.run_over_plan = {"p50": round(ratios[len(ratios) // 2], 3), "p90": round(ratios[int(0.9 * (len(ratios) - 1))], 3),
                             "n": len(ratios)}
    out.violations = overlaps(follow.reservations)
    out.simulator_refusals = len(follow.refusals)
    out.reservations = sum(1 for e in follow.reservations if e.status is ReserveStatus.GRANTED and not e.released)
    out.timeouts = sum(1 for e in follow.reservations if e.status is ReserveStatus.TIMED_OUT)
    for k, v in reservation_breakdown(follow.reservations).items():
        setattr(out, k, v)
