"""Planner load sharing: throughput with 1 and 2 planner replicas, each pinned to its own core.

    python -m bench.bench_scaleout [--quick] [--clients 8] [--seconds 15] [--robots 16]

Replicas own robots by rendezvous hashing over their liveliness tokens and declare
`<ns>/planner/plan/<robot>` for them; a request on the shared `<ns>/planner/plan` that reaches a
replica not owning its robot is forwarded to the owner once. Measured in one run on one machine:
one replica, then two, each replica's threads pinned (`os.sched_setaffinity`) to a core of its
own, many concurrent clients asking (a) the shared key and (b) `plan/<robot>` directly for
guidance (cheap plans: on two shared cores the clients' own work is a large part of each request),
and (c) `plan/<robot>` for solvable mixed tasks (deliveries, patrols: the planner's work). The
ratio two/one is the figure; on N replicas the expected scaling is N times one replica's rate
while robots outnumber replicas (each robot's plans stay on one replica, so one robot alone does
not go faster), less the forwarding hop for requests sent to the shared key. The paper site's
four robots are copied (bench_fleet.robot_copies) so that robots outnumber replicas: with four,
rendezvous hashing often splits them 3:1, and a saturated busier replica caps two at 4/3 of one.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import random
import tempfile
from pathlib import Path
from typing import Any

from bench import progress
from bench.bench_fleet import robot_copies
from bench.bench_load import drive
from bench.fleet_tasks import random_tasks, task_places
from schemas import PlanRequest
from services.knowledge.core import KnowledgeCore
from services.planner.ownership import assign

__all__ = ["run", "report", "pin", "solvable_mixed"]

LEGS = {"shared_key": "guidance on the shared plan key (forwarded to the owner)",
        "by_robot_key": "guidance on plan/<robot> (clients route by robot)",
        "mixed_by_robot_key": "solvable deliveries, patrols, surveillances and guidances on plan/<robot>"}


def pin(pid: int, core: int) -> int:
    """Pin every thread of process `pid` to `core` (threads it starts later inherit it); how many."""
    tids = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    for tid in tids:
        try:
            os.sched_setaffinity(tid, {core})
        except ProcessLookupError:  # a thread that ended meanwhile
            continue
    return len(tids)


def solvable_mixed(kc: KnowledgeCore, robots: list[str], per_robot: int = 6,
                   seed: int = 0) -> dict[str, list[PlanRequest]]:
    """Per robot, `per_robot` random deliveries, patrols, surveillances and guidances inside its
    working area that the planner solves (tried in process first): requests that cost the planner
    real work, so that the planner, not the clients beside it on the same cores, is what is measured."""
    from services.planner.core import PlannerCore

    planner = PlannerCore(ondemand=kc.ondemand)
    rng = random.Random(seed)
    out: dict[str, list[PlanRequest]] = {}
    for robot in robots:
        leaves = task_places(kc, [robot], in_area=True)
        kept: list[PlanRequest] = []
        for _attempt in range(20 * per_robot):
            if len(kept) == per_robot:
                break
            (t,) = random_tasks(leaves, rng, 1)
            req = PlanRequest(robot=robot, task=t.task, goal=t.goal, stuff=t.stuff, places=t.places,
                              return_home=t.return_home, request_id=f"mixed-{robot}-{len(kept)}")
            if planner.plan(req).status.value.startswith("solved"):
                kept.append(req)
        if not kept:
            raise RuntimeError(f"no solvable mixed task for {robot} in {20 * per_robot} tries")
        out[robot] = kept
    return out


def _measure(replicas: int, cores: list[int], clients: int, seconds: float, site_file: Path,
             robots: list[str], mixed: dict[str, list[PlanRequest]]) -> dict[str, Any]:
    from bench.site_procs import Site
    from services.common.matching import wait_queryable

    site = Site(planners=replicas, knowledge_args=("--site", str(site_file)))
    with site:
        pids = [site.procs[f"planner{i + 1}"].pid for i in range(replicas)]
        for i, pid in enumerate(pids):
            pin(pid, cores[i % len(cores)])
        host = os.uname().nodename.split(".")[0]  # instance ids are <host>-<pid> (lifecycle.instance_id)
        owners = assign(robots, [f"{host}-{pid}" for pid in pids])
        split = sorted(collections.Counter(owners.values()).values(), reverse=True)
        for robot in robots:  # every robot has its owner's queryable before the clock starts
            wait_queryable(site.session, site.keys.plan_robot(robot), timeout=60.0)
        # warm the owners' caches: every robot's model built before the clock starts
        drive(site.session, site.keys.plan, clients=len(robots), seconds=2.0, robots=robots)
        progress.step(f"{replicas} replica(s), shared key")
        shared = drive(site.session, site.keys.plan, clients=clients, seconds=seconds, seed=2, robots=robots)
        progress.step(f"{replicas} replica(s), plan/<robot>")
        direct = drive(site.session, site.keys.plan, clients=clients, seconds=seconds, seed=3,
                       robot_key=site.keys.plan_robot, robots=robots)
        progress.step(f"{replicas} replica(s), plan/<robot>, solvable mixed tasks")
        drive(site.session, site.keys.plan, clients=len(robots), seconds=2.0, robots=robots, requests=mixed,
              robot_key=site.keys.plan_robot)  # warm: each request's plan once before the clock
        heavy = drive(site.session, site.keys.plan, clients=clients, seconds=seconds, seed=4,
                      robot_key=site.keys.plan_robot, robots=robots, requests=mixed)
        alive = site.check_alive()
    keep = ("throughput_per_s", "p50_ms", "p99_ms", "answered", "error_count", "errors", "by_replica", "statuses")
    return {"replicas": replicas, "alive": alive, "robots_per_replica": split, "shared_key": {k: shared[k] for k in keep},
            "by_robot_key": {k: direct[k] for k in keep}, "mixed_by_robot_key": {k: heavy[k] for k in keep}}


def run(quick: bool = False, *, clients: int | None = None, seconds: float | None = None,
        robots: int | None = None) -> dict[str, Any]:
    cores = sorted(os.sched_getaffinity(0))
    clients = clients or (8 if quick else 16)
    seconds = seconds or (4.0 if quick else 15.0)
    robots = robots or 16
    progress.total(6)
    turtle, kc = robot_copies("paper", robots)
    with tempfile.TemporaryDirectory(prefix="tosmnav-scaleout-") as tmp:
        site_file = Path(tmp) / f"paper-{robots}-robots.ttl"
        site_file.write_text(turtle, encoding="utf-8")
        names = kc.robots()
        mixed = solvable_mixed(kc, names)
        one = _measure(1, cores, clients, seconds, site_file, names, mixed)
        two = _measure(2, cores, clients, seconds, site_file, names, mixed)
    out: dict[str, Any] = {"cores": cores, "clients": clients, "seconds": seconds, "robots": len(names),
                           "one": one, "two": two, "load_average": list(os.getloadavg())}
    for leg in LEGS:
        a, b = one[leg]["throughput_per_s"], two[leg]["throughput_per_s"]
        out[f"{leg}_two_over_one"] = round(b / a, 2) if a else None
    out["errors"] = sum(m[leg]["error_count"] for m in (one, two) for leg in LEGS)
    return out


def report(res: dict[str, Any]) -> str:
    """The figures of a run, for bench/report/REPORT.md."""
    lines = [f"planner replicas pinned to cores {res['cores'][:2]}, {res['clients']} clients for {res['seconds']} s "
             f"each leg (load average at the end {res['load_average']})"]
    for leg, what in LEGS.items():
        o, t = res["one"][leg], res["two"][leg]
        lines.append(f"{what}: 1 replica {o['throughput_per_s']} plans/s (p50 {o['p50_ms']} ms, p99 {o['p99_ms']} ms), "
                     f"2 replicas {t['throughput_per_s']} plans/s (p50 {t['p50_ms']} ms, p99 {t['p99_ms']} ms): "
                     f"x{res[f'{leg}_two_over_one']}")
    split = res["two"]["robots_per_replica"]
    lines.append(f"robots per replica with 2 replicas: {split} of {res['robots']} (the busier replica gets "
                 f"{round(100 * max(split) / res['robots'])} % of the requests: where the replicas, not the clients, "
                 f"are the limit, that caps two at x{round(res['robots'] / max(split), 2)} of one)")
    lines.append(f"errors (no reply, two replies, error replies): {res['errors']}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--clients", type=int, default=None)
    ap.add_argument("--seconds", type=float, default=None)
    ap.add_argument("--robots", type=int, default=None, help="robots on the site, the paper's four copied (16)")
    ap.add_argument("--out", type=Path, default=None, help="also write the result as JSON here")
    a = ap.parse_args()
    res = run(a.quick, clients=a.clients, seconds=a.seconds, robots=a.robots)
    text = json.dumps(res, indent=2)
    if a.out is not None:
        a.out.write_text(text)
    print(text)
    print(report(res))


if __name__ == "__main__":
    main()
