"""Read-your-writes under load: map updates and plans interleaved by two clients beside a CPU burner.

Each client owns one robot and one place on that robot's best route. It toggles the place (blocked,
cleared), and as soon as the update is acknowledged with revision N it asks the planner for the
robot's plan. A reply is stale when it was planned on a revision older than N, or when its route
disagrees with the place's state the client just set (through the place while blocked, around it
while clear). Target: 0 stale replies. Also measured: the price of the guarantee, the one round trip
per plan that asks the knowledge service for the change since the revision held (an empty delta
when nothing changed), as p50 over Zenoh beside the p50 of a whole plan.

    python -m bench --only bench_consistency [--quick]
"""

from __future__ import annotations

import dataclasses
import statistics
import sys
import threading
import time
from typing import Any

from bench import progress
from schemas import (
    ChangeKind,
    ErrorReply,
    Keys,
    MapChange,
    MapUpdate,
    OnDemandDatabase,
    OnDemandDelta,
    OnDemandRequest,
    PlanReply,
    PlanRequest,
    TaskKind,
    TosmError,
    UpdateAck,
    decode,
    encode,
)
from tosmnav.soak import cpu_burners

from .site_procs import Site

__all__ = ["run", "stress", "StressResult", "CLIENTS", "cpu_burners"]


@dataclasses.dataclass(frozen=True)
class Client:
    robot: str
    start: str | None
    goal: str
    toggle: str  # a place on the robot's best route, with a way around it


CLIENTS = (Client("nrlab04_1", None, "road17", "road3"),
           Client("kirobot1", "corridor32", "corridor11", "corridor31"))


@dataclasses.dataclass
class StressResult:
    interleavings: int = 0
    stale_revision: int = 0  # planned on a revision older than the client's last ack
    stale_route: int = 0  # the route disagrees with the state the client just set
    errors: list[str] = dataclasses.field(default_factory=list)
    plan_ms: list[float] = dataclasses.field(default_factory=list)
    update_ms: list[float] = dataclasses.field(default_factory=list)

    @property
    def stale(self) -> int:
        return self.stale_revision + self.stale_route


def _get(session: Any, key: str, msg: Any, reply_type: Any, timeout: float = 30.0) -> Any:
    import zenoh

    for r in session.get(key, payload=encode(msg), encoding=zenoh.Encoding("application/msgpack"),
                         timeout=timeout):
        if r.ok is not None:
            return decode(r.ok.payload.to_bytes(), reply_type)
        err = decode(r.err.payload.to_bytes(), ErrorReply)
        raise TosmError(f"{key}: {err.message}", err.code)
    raise TosmError(f"no reply on {key} in {timeout} s")


def _client(session: Any, keys: Keys, c: Client, rounds: int, out: StressResult, lock: threading.Lock,
            go: threading.Barrier) -> None:
    blocked = False
    go.wait()
    for i in range(rounds):
        blocked = not blocked
        kind = ChangeKind.PLACE_BLOCKED if blocked else ChangeKind.PLACE_CLEARED
        try:
            t0 = time.perf_counter()
            ack = _get(session, keys.update, MapUpdate(changes=(MapChange(kind=kind, subject=c.toggle),),
                                                       source=f"stress-{c.robot}", request_id=f"{c.robot}-{i}"),
                       UpdateAck)
            t1 = time.perf_counter()
            reply = _get(session, keys.plan, PlanRequest(robot=c.robot, task=TaskKind.GUIDANCE, goal=c.goal,
                                                         start=c.start), PlanReply)
            t2 = time.perf_counter()
        except TosmError as exc:
            with lock:
                out.errors.append(f"{c.robot} round {i}: {exc.message}")
            continue
        through = any(c.toggle in b[1:] for b in reply.behaviors)
        with lock:
            out.interleavings += 1
            out.update_ms.append((t1 - t0) * 1e3)
            out.plan_ms.append((t2 - t1) * 1e3)
            if reply.revision < ack.revision:
                out.stale_revision += 1
            elif not reply.status.value.startswith("solved") or through == blocked:
                out.stale_route += 1


def stress(rounds_per_client: int, burners: int = 2) -> StressResult:
    """Run the interleavings on a fresh site (knowledge and planner as processes)."""
    from services.common.lifecycle import open_session
    from services.common.zconfig import ZenohSettings

    out = StressResult()
    lock = threading.Lock()
    with Site(planners=1) as site, cpu_burners(burners), \
            open_session(ZenohSettings(mode="peer", connect=(site.endpoint,))) as second:
        sessions = [site.session, second]
        go = threading.Barrier(len(CLIENTS))
        threads = [threading.Thread(target=_client, args=(s, site.keys, c, rounds_per_client, out, lock, go))
                   for s, c in zip(sessions, CLIENTS, strict=True)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        site.check_alive()
    return out


def _check_cost(rounds: int) -> dict[str, float]:
    """p50 of the freshness check alone (an on-demand request at the revision held: an empty delta)
    and of a whole plan, over Zenoh, without load."""
    with Site(planners=1) as site:
        req = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor11", start="corridor32")
        held = _get(site.session, site.keys.ondemand("kirobot1"), OnDemandRequest(robot="kirobot1"),
                    OnDemandDatabase)
        check, plan = [], []
        for _ in range(rounds):
            t0 = time.perf_counter()
            _get(site.session, site.keys.ondemand("kirobot1"), OnDemandRequest(robot="kirobot1", since=held.revision),
                 OnDemandDelta)
            t1 = time.perf_counter()
            _get(site.session, site.keys.plan, req, PlanReply)
            t2 = time.perf_counter()
            check.append((t1 - t0) * 1e3)
            plan.append((t2 - t1) * 1e3)
    c50, p50 = statistics.median(check), statistics.median(plan)
    return {"check_p50_ms": round(c50, 3), "plan_p50_ms": round(p50, 3), "check_share_of_plan": round(c50 / p50, 3)}


def run(quick: bool = False) -> dict[str, Any]:
    rounds = 150 if quick else 2500  # per client: 2 clients
    progress.total(2)
    progress.step(f"{rounds} update/plan rounds x 2 clients under load")
    res = stress(rounds)
    p = sorted(res.plan_ms)
    out: dict[str, Any] = {
        "interleavings": res.interleavings, "stale": res.stale, "stale_revision": res.stale_revision,
        "stale_route": res.stale_route, "errors": len(res.errors), "first_errors": res.errors[:3],
        "plan_after_ack_p50_ms": round(statistics.median(p), 2) if p else None,
        "plan_after_ack_p99_ms": round(p[int(0.99 * (len(p) - 1))], 2) if p else None,
        "target": "0 stale plans", "target_met": res.stale == 0 and not res.errors,
    }
    progress.step("the freshness check's cost")
    out.update(_check_cost(50 if quick else 300))
    return out


def report(res: dict[str, Any]) -> str:
    met = "met" if res["target_met"] else "MISSED"
    return "\n".join([
        f"interleavings (update acked, then plan; 2 clients, CPU burner): {res['interleavings']}",
        f"stale plans: {res['stale']} (older revision {res['stale_revision']}, route disagrees "
        f"{res['stale_route']}), errors {res['errors']} -- target 0 stale: {met}",
        f"plan right after an ack, over Zenoh under load: p50 {res['plan_after_ack_p50_ms']} ms, "
        f"p99 {res['plan_after_ack_p99_ms']} ms",
        f"price of the guarantee, no load: freshness check p50 {res['check_p50_ms']} ms beside a whole plan "
        f"p50 {res['plan_p50_ms']} ms (check / plan = {res['check_share_of_plan']})",
    ])


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick="--quick" in sys.argv), indent=1))
