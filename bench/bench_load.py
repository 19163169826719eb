"""Load: several planner replicas serve `<ns>/planner/plan`; many robots' requests for a fixed time.

    python -m bench.bench_load [--quick] [--replicas 3] [--robots 16] [--seconds 20]

Each replica's queryable is declared `complete`, and a `get` with the default target
(`QueryTarget.BEST_MATCHING`) goes to one complete queryable only, so each request is answered
once: the bench asks with `ConsolidationMode.NONE`, which would show a second answer, and counts
requests with zero or several replies as errors. Reports throughput (all replies, and solved plans
only: a refusal is cheap), p50/p99 latency, errors and how the requests spread over the replicas
(by replier zid). The clients are chains of requests in this one process on one Zenoh session
(`drive`), and the tasks are guidance only: outside client processes with mixed solvable tasks get fewer plans per second.
A client reads each reply's status from the front of its msgpack map (`reply_status`) and does not
decode the plan: the paper patrol's reply takes 0.9 ms to decode, a third of its warm plan in the
planner, on the cores the planners are measured on.
"""

from __future__ import annotations

import argparse
import collections
import json
import random
import statistics
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from bench import progress
from schemas import PlanReply, PlanRequest, TaskKind, encode
from services.common.bus import msgpack_encoding

__all__ = ["run", "drive", "report", "reply_status"]

GOALS = ("corridor21", "corridor12", "corridor13", "corridor22", "corridor31", "corridor14", "crosswalk1")
ROBOTS = ("nrlab04_1", "kirobot1", "smartcookie1", "nrlab02_1")


def reply_status(payload: bytes) -> str:
    """The `status` of a msgpack PlanReply, read from the front of its map (the other fields are
    skipped, not made into records): the load's clients count replies by status, and a client that
    decoded every plan would take the cores the planners are measured on."""
    import msgpack

    un = msgpack.Unpacker(raw=False)
    un.feed(payload)
    for _ in range(un.read_map_header()):
        key = un.unpack()
        if key == "_type":
            tag = un.unpack()
            if tag != PlanReply.TYPE:
                raise ValueError(f"expected a {PlanReply.TYPE}, got {tag!r}")
        elif key == "status":
            status = un.unpack()
            if not isinstance(status, str):
                raise ValueError(f"a PlanReply's status is a string, got {type(status).__name__}")
            return status
        else:
            un.skip()
    raise ValueError("a PlanReply without a status")


def drive(session: Any, plan_key: str, *, clients: int, seconds: float, seed: int = 0,
          robot_key: Callable[[str], str] | None = None, robots: Sequence[str] = ROBOTS,
          requests: Mapping[str, Sequence[PlanRequest]] | None = None, per_robot: bool = False) -> dict[str, Any]:
    """`clients` clients, each asking for plans of `robots` back to back for `seconds` (on
    `plan_key`, or on `robot_key(robot)`: a client that routes by robot itself): guidance to one of
    GOALS, or one of the robot's `requests`. With `per_robot`, one client per robot instead, each
    asking only for its own robot's plans, one at a time (as each robot's driver in the gateway
    does): a robot waiting for its plan holds up no other robot's request. A request that no
    queryable on `robot_key(robot)` answers is asked again on `plan_key`, as the system's own
    clients do (`request_plan`), and counted in `fell_back`: a session that asked a robot's key
    while its owner changed can keep seeing no queryable there (schemas/README.md).

    A client is a chain of requests, not a thread: each reply's end (the query's `drop`) records it
    and sends the client's next request, on the Zenoh thread that delivered it. 64 threads waking
    for their replies took 0.24-0.33 ms of CPU per plan, on the cores the replicas are measured on;
    chains take 0.18-0.2 ms. A reply's end that Zenoh gives inside the `get` that asked (no route
    at all) is handed to this thread, so that a chain never recurses."""
    import queue

    import zenoh

    lat: list[float] = []
    errors: collections.Counter[str] = collections.Counter()
    repliers: collections.Counter[str] = collections.Counter()
    statuses: collections.Counter[str] = collections.Counter()
    failed: collections.Counter[str] = collections.Counter()  # robot -> its requests with no or two replies
    fallbacks: collections.Counter[str] = collections.Counter()  # robot -> its requests asked again on plan_key
    lock = threading.Lock()
    enc = zenoh.Encoding(msgpack_encoding(PlanRequest.TYPE))
    nclients = len(robots) if per_robot else clients
    keys = {r: plan_key if robot_key is None else robot_key(r) for r in robots}
    payloads: dict[tuple[str, str, int], bytes] = {}  # a request's bytes, packed once
    deferred: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
    sending = threading.local()
    live = [nclients]
    finished = threading.Event()

    def pick(i: int, rng: random.Random) -> tuple[str, bytes]:
        name = robots[i] if per_robot else rng.choice(robots)
        if requests is None:
            goal = rng.choice(GOALS)
            ident = (name, goal, i)
            if ident not in payloads:
                payloads[ident] = encode(PlanRequest(robot=name, task=TaskKind.GUIDANCE, goal=goal, request_id=f"c{i}"))
        else:
            k = rng.randrange(len(requests[name]))
            ident = (name, "", k)
            if ident not in payloads:
                payloads[ident] = encode(requests[name][k])
        return name, payloads[ident]

    def end(i: int) -> None:
        with lock:
            live[0] -= 1
            if live[0] == 0:
                finished.set()

    def ask(i: int, rng: random.Random) -> None:
        if time.perf_counter() >= stop_at:
            end(i)
            return
        name, payload = pick(i, rng)
        send(i, rng, name, keys[name], payload, time.perf_counter())

    def send(i: int, rng: random.Random, name: str, key: str, payload: bytes, t0: float) -> None:
        got: list[Any] = []

        def done() -> None:
            if getattr(sending, "active", False):  # Zenoh ended the query inside our own get
                deferred.put(done)
                return
            try:
                if not got and key != plan_key:  # as request_plan does: no owner seen on plan/<robot>
                    with lock:
                        fallbacks[name] += 1
                    send(i, rng, name, plan_key, payload, t0)
                    return
                record(name, got, time.perf_counter() - t0)
            except Exception as e:  # a reply the bench cannot read: counted, and the client goes on
                with lock:
                    errors[f"client_{type(e).__name__}"] += 1
            ask(i, rng)

        sending.active = True
        try:
            session.get(key, payload=payload, encoding=enc, timeout=10.0,
                        consolidation=zenoh.ConsolidationMode.NONE,
                        handler=zenoh.handlers.Callback(got.append, done, indirect=False))
        except Exception as e:  # the session is closing: this client stops
            with lock:
                errors[f"get_{type(e).__name__}"] += 1
            end(i)
        finally:
            sending.active = False

    def record(name: str, replies: list[Any], dt: float) -> None:
        with lock:
            if len(replies) != 1:
                errors["no_reply" if not replies else "answered_more_than_once"] += 1
                failed[name] += 1
                return
            r = replies[0]
            if r.ok is None:
                errors["error_reply"] += 1
                return
            status = reply_status(r.ok.payload.to_bytes())
            lat.append(dt)
            statuses[status] += 1
            repliers[str(r.replier_id).split("zid: ")[-1].split(",")[0][:8]] += 1

    t0 = time.perf_counter()
    stop_at = t0 + seconds
    for i in range(nclients):
        ask(i, random.Random(seed * 1000 + i))
    limit = stop_at + 30.0  # a request's timeout is 10 s, twice with its fall-back
    while not finished.is_set() and time.perf_counter() < limit:
        try:
            deferred.get(timeout=0.05)()
        except queue.Empty:
            pass
    wall = time.perf_counter() - t0
    with lock:
        if live[0]:
            errors["unfinished_clients"] += live[0]
        lat.sort()
        q = (lambda p: round(lat[min(len(lat) - 1, int(p * len(lat)))] * 1e3, 2)) if lat else (lambda _p: None)
        return {"clients": nclients, "seconds": round(wall, 2), "answered": len(lat),
                "throughput_per_s": round(len(lat) / wall, 1), "p50_ms": q(0.50), "p99_ms": q(0.99),
                "mean_ms": round(statistics.fmean(lat) * 1e3, 2) if lat else None,
                "errors": dict(errors), "error_count": sum(errors.values()), "by_replica": dict(repliers),
                "statuses": dict(statuses), "failed_robots": dict(failed),
                "fell_back": sum(fallbacks.values()), "fell_back_robots": dict(fallbacks)}


def run(quick: bool = False, *, replicas: int = 3, robots: int | None = None,
        seconds: float | None = None) -> dict[str, Any]:
    from bench.site_procs import Site

    site = Site(planners=replicas)
    with site:
        progress.total(3)
        progress.step("warm the replicas")
        drive(site.session, site.keys.plan, clients=2, seconds=1.0)  # warm every replica's caches
        progress.step("one robot alone (baseline)")
        # the baseline, in the same run: one robot asking alone
        base = drive(site.session, site.keys.plan, clients=1, seconds=2.0 if quick else 5.0, seed=1)
        progress.step("many robots at once")
        out = drive(site.session, site.keys.plan, clients=robots or (8 if quick else 16),
                    seconds=seconds or (5.0 if quick else 20.0))
        out["alive"] = site.check_alive()
    out["baseline_one_robot"] = {k: base[k] for k in ("throughput_per_s", "p50_ms", "p99_ms", "error_count")}
    if base["throughput_per_s"] and base["p50_ms"] and out["p50_ms"]:
        out["throughput_over_one_robot"] = round(out["throughput_per_s"] / base["throughput_per_s"], 2)
        out["p50_over_one_robot"] = round(out["p50_ms"] / base["p50_ms"], 2)
    out.update(replicas=replicas, exit_codes=site.exit_codes,
               each_answered_once=out["errors"].get("answered_more_than_once", 0) == 0)
    answered = sum(out["statuses"].values())
    refused = sum(n for st, n in out["statuses"].items() if not st.startswith("solved"))
    out["refused_share"] = round(refused / answered, 3) if answered else None
    out["solved_per_s"] = round((answered - refused) / out["seconds"], 1) if out["seconds"] else None
    out["scope"] = (f"clients: {out['clients']} request chains (one request in flight each) of one bench process on one Zenoh session; planners: "
                    f"{replicas} processes; guidance tasks only (random robot/goal pairs, some refused)")
    return out


def report(res: dict[str, Any]) -> str:
    """The figures of a run, for bench/report/REPORT.md."""
    return "\n".join([
        f"scope: {res.get('scope')}",
        f"{res['replicas']} planner replicas, {res['clients']} robots asking back to back for {res['seconds']} s",
        f"answered {res['answered']}: {res['throughput_per_s']} replies/s of which solved {res.get('solved_per_s')}/s "
        f"(refused share {res.get('refused_share')}), p50 {res['p50_ms']} ms, "
        f"p99 {res['p99_ms']} ms, mean {res['mean_ms']} ms",
        f"errors: {res['error_count']} {res['errors']}; each request answered once: {res['each_answered_once']}",
        f"against one robot alone (same run): {res.get('baseline_one_robot')}; throughput x"
        f"{res.get('throughput_over_one_robot')}, p50 x{res.get('p50_over_one_robot')}",
        f"replies by replica (zid): {res['by_replica']}  — Zenoh sends each query to one complete queryable, "
        "the nearest; equally near replicas are a fail-over pool, not a load balancer",
        f"plan statuses: {res['statuses']} (refused: robot/goal pairs the robot cannot work at)",
    ])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--replicas", type=int, default=3)
    ap.add_argument("--robots", type=int, default=None)
    ap.add_argument("--seconds", type=float, default=None)
    a = ap.parse_args()
    print(json.dumps(run(a.quick, replicas=a.replicas, robots=a.robots, seconds=a.seconds), indent=2))


if __name__ == "__main__":
    main()
