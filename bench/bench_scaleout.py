"""Planner load sharing: throughput with 1 and 2 planner replicas, each pinned to its own core.

    python -m bench.bench_scaleout [--quick] [--clients 8] [--seconds 15] [--robots 16] [--rounds 3]

Replicas own robots by rendezvous hashing over their liveliness tokens and declare
`<ns>/planner/plan/<robot>` for them; a request on the shared `<ns>/planner/plan` that reaches a
replica not owning its robot is forwarded to the owner once. Measured in one run on one machine:
one replica, then two, each replica's threads pinned (`os.sched_setaffinity`) to a core of its
own, many concurrent clients asking:
- on the paper site, (a) the shared key and (b) `plan/<robot>` for guidance, and (c) `plan/<robot>`
  for solvable mixed tasks. These plans take the planner 0.5-3 ms, about what each request costs the
  clients and the bus beside it, so on two cores the clients, not the replicas, are the limit;
- on the generated 10x site with four times the robots, `plan/<robot>` for solvable mixed tasks, which
  cost the planner a few milliseconds each: the planner's heaviest work here (the clients and the
  knowledge service still share the two cores, so the report gives plans per second of planner CPU
  beside the ratio), asked (d) by 16 clients that each ask for any robot, and (d') by each robot
  for its own plans, one at a time, as the gateway's drivers do: the target figure. A client of (d)
  waiting for the busier replica sends nothing to the other, so (d) measures the busier replica
  alone, capped at (robots / its robots) of one, and rendezvous hashing splits 64 robots anywhere
  from 32:32 to 39:25 between runs (x1.36 to x1.73 in one day's runs); in (d') every replica has its
  own robots' requests waiting, so the replicas' capacity is measured. These legs run in rounds,
  one replica then two, each round between two checks of the machine's own two cores (pure Python
  work, bench/machine.py): a round where a check gives less than x1.7 (a neighbour took the second
  core) is reported but not counted, and measured again (at most two more rounds). The figure is
  the median of the counted rounds' ratios (three rounds, quick mode too);
- (e) one client alone on `plan/<robot>` (paper guidance, and 10x mixed tasks): latency at low
  load, which a second replica must leave unchanged within noise.
The ratio two/one is the figure; on N replicas the expected scaling is N times one replica's rate
while robots outnumber replicas and the replicas (not the clients, the bus or the knowledge
service) are the limit: each robot's plans stay on one replica, so one robot alone does not go
faster, and requests sent to the shared key pay a forwarding hop. The sites' robots are copied
(bench_fleet.robot_copies) so that robots outnumber replicas: with four, rendezvous hashing often
splits them 3:1, and a saturated busier replica caps two at 4/3 of one.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import random
import statistics
import tempfile
from pathlib import Path
from typing import Any

from bench import machine, progress
from bench.bench_fleet import robot_copies
from bench.bench_load import drive
from bench.fleet_tasks import random_tasks, task_places
from bench.procmem import cpu_seconds
from schemas import PlanRequest
from services.knowledge.core import KnowledgeCore
from services.planner.ownership import assign

__all__ = ["run", "report", "pin", "solvable_mixed", "had_two_cores", "counted_rounds", "over_rounds",
           "median_over_rounds"]

LEGS = {"shared_key": "paper site, guidance on the shared plan key (forwarded to the owner)",
        "by_robot_key": "paper site, guidance on plan/<robot> (clients route by robot)",
        "mixed_by_robot_key": "paper site, solvable deliveries, patrols, surveillances and guidances on plan/<robot>",
        "x10_mixed_by_robot_key": "10x site, solvable mixed tasks on plan/<robot> (the planners' heaviest work here)"}
MACHINE_FLOOR = 1.7  # the machine's own two-over-one below this: a neighbour took the second core
EXTRA_ROUNDS = 2  # rounds measured again at most, past the rounds asked for
FLEET_LEG = "x10_fleet_by_robot_key"
LEGS[FLEET_LEG] = ("10x site, solvable mixed tasks on plan/<robot>, each robot asking its own plans one at a time "
                   "(as the gateway's drivers do)")
LOW_LOAD = {"low_load": "paper site, guidance on plan/<robot>, one client",
            "x10_low_load": "10x site, solvable mixed tasks on plan/<robot>, one client"}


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
             robots: list[str], mixed: dict[str, list[PlanRequest]], *, guidance: bool) -> dict[str, Any]:
    """One site with `replicas` pinned planner replicas: the guidance legs (paper site) when
    `guidance`, then the mixed-task leg and one client alone."""
    from bench.site_procs import Site
    from services.common.matching import wait_queryable

    site = Site(planners=replicas, knowledge_args=("--site", str(site_file)))
    out: dict[str, Any] = {"replicas": replicas}
    with site:
        pids = [site.procs[f"planner{i + 1}"].pid for i in range(replicas)]
        for i, pid in enumerate(pids):
            pin(pid, cores[i % len(cores)])
        host = os.uname().nodename.split(".")[0]  # instance ids are <host>-<pid> (lifecycle.instance_id)
        owners = assign(robots, [f"{host}-{pid}" for pid in pids])
        out["robots_per_replica" if guidance else "x10_robots_per_replica"] = sorted(collections.Counter(owners.values()).values(), reverse=True)
        for robot in robots:  # every robot has its owner's queryable before the clock starts
            wait_queryable(site.session, site.keys.plan_robot(robot), timeout=60.0)
        by_robot = site.keys.plan_robot
        if guidance:
            # warm the owners' caches: every robot's model built before the clock starts
            drive(site.session, site.keys.plan, clients=len(robots), seconds=2.0, robots=robots)
            progress.step(f"{replicas} replica(s), shared key")
            out["shared_key"] = drive(site.session, site.keys.plan, clients=clients, seconds=seconds, seed=2,
                                      robots=robots)
            progress.step(f"{replicas} replica(s), plan/<robot>")
            out["by_robot_key"] = drive(site.session, site.keys.plan, clients=clients, seconds=seconds, seed=3,
                                        robot_key=by_robot, robots=robots)
            out["low_load"] = drive(site.session, site.keys.plan, clients=1, seconds=seconds / 2, seed=5,
                                    robot_key=by_robot, robots=robots)
        progress.step(f"{replicas} replica(s), plan/<robot>, solvable mixed tasks")
        _each_once(site.session, by_robot, mixed)  # warm: every robot's model and every request's plan
        mixed_leg = "mixed_by_robot_key" if guidance else "x10_mixed_by_robot_key"
        if not guidance:  # enough requests in flight that the replicas, not the clients' round trips, are the limit
            clients = max(clients, 16)
        procs = {name: p.pid for name, p in site.procs.items()}
        before = _cpu_seconds(procs)
        out[mixed_leg] = drive(site.session, site.keys.plan, clients=clients, seconds=seconds, seed=4,
                               robot_key=by_robot, robots=robots, requests=mixed)
        after = _cpu_seconds(procs)
        wall = out[mixed_leg]["seconds"]
        out[f"{mixed_leg}_cpu_share"] = {k: round((after[k] - before[k]) / wall, 2) for k in before}
        if not guidance:
            progress.step(f"{replicas} replica(s), plan/<robot>, each robot asking its own plans")
            before = _cpu_seconds(procs)
            out[FLEET_LEG] = drive(site.session, site.keys.plan, clients=len(robots), seconds=seconds, seed=7,
                                   robot_key=by_robot, robots=robots, requests=mixed, per_robot=True)
            after = _cpu_seconds(procs)
            wall = out[FLEET_LEG]["seconds"]
            out[f"{FLEET_LEG}_cpu_share"] = {k: round((after[k] - before[k]) / wall, 2) for k in before}
            out["x10_low_load"] = drive(site.session, site.keys.plan, clients=1, seconds=seconds / 2, seed=6,
                                        robot_key=by_robot, robots=robots, requests=mixed)
        out["alive"] = site.check_alive()
    keep = ("throughput_per_s", "p50_ms", "p99_ms", "answered", "error_count", "errors", "by_replica", "statuses",
            "fell_back", "fell_back_robots")
    return {k: ({f: v[f] for f in keep} if k in LEGS or k in LOW_LOAD else v) for k, v in out.items()}


def _each_once(session: Any, robot_key: Any, requests: dict[str, list[PlanRequest]]) -> None:
    """Every request asked once, a few at a time, before the clock starts: a replica's first plan
    of a robot builds its model and a patrol's first plan its tour, which the measured legs must
    not pay by chance (random picks leave some for the clock)."""
    from concurrent.futures import ThreadPoolExecutor

    from schemas import PlanReply
    from services.common.client import request

    todo = [r for reqs in requests.values() for r in reqs]
    with ThreadPoolExecutor(max_workers=8) as pool:
        for reply in pool.map(lambda r: request(session, robot_key(r.robot), r, PlanReply, 60.0), todo):
            if not reply.status.value.startswith("solved"):
                raise RuntimeError(f"a warm-up plan of {reply.robot} was {reply.status.value}: {reply.reason}")


def _cpu_seconds(pids: dict[str, int]) -> dict[str, float]:
    """CPU seconds so far of each process, and of this one (the clients) as "clients": where the
    cores went during a leg."""
    out = {name: cpu_seconds(pid) for name, pid in pids.items()}
    t = os.times()
    out["clients"] = t.user + t.system
    return out


def _site_file(tmp: str, site: str, robots: int) -> tuple[Path, KnowledgeCore]:
    turtle, kc = robot_copies(site, robots)
    path = Path(tmp) / f"{site}-{robots}-robots.ttl"
    path.write_text(turtle, encoding="utf-8")
    return path, kc


def run(quick: bool = False, *, clients: int | None = None, seconds: float | None = None,
        robots: int | None = None, rounds: int | None = None) -> dict[str, Any]:
    cores = sorted(os.sched_getaffinity(0))
    clients = clients or (8 if quick else 16)
    seconds = seconds or (4.0 if quick else 15.0)
    robots = robots or 16
    rounds = rounds or 3
    progress.total(6 + 3 * rounds)
    out: dict[str, Any] = {"cores": cores, "clients": clients, "seconds": seconds, "robots": robots,
                           "x10_robots": 4 * robots, "x10_clients": max(clients, 16), "rounds": rounds}
    with tempfile.TemporaryDirectory(prefix="tosmnav-scaleout-") as tmp:
        paper_file, kc = _site_file(tmp, "paper", robots)
        names = kc.robots()
        mixed = solvable_mixed(kc, names)
        one = _measure(1, cores, clients, seconds, paper_file, names, mixed, guidance=True)
        two = _measure(2, cores, clients, seconds, paper_file, names, mixed, guidance=True)
        x10_file, kc10 = _site_file(tmp, "x10", 4 * robots)  # more robots: a more even split of the work
        names10 = kc10.robots()
        mixed10 = solvable_mixed(kc10, names10, per_robot=8)
        del kc10
        # the heaviest leg in rounds, one replica then two, each round between two checks of the
        # machine's own two-over-one: the neighbours' load changes a core's speed between legs
        # (bench/machine.py); a round where a check found the second core taken is measured again
        x10_rounds: list[dict[str, Any]] = []
        check_s = 1.0 if quick else 2.0
        after = (machine.two_over_one(cores, seconds=check_s, rounds=1)["ratios"] or [None])[0]
        while sum(r["counted"] for r in x10_rounds) < rounds and len(x10_rounds) < rounds + EXTRA_ROUNDS:
            before = after
            o = _measure(1, cores, clients, seconds, x10_file, names10, mixed10, guidance=False)
            t = _measure(2, cores, clients, seconds, x10_file, names10, mixed10, guidance=False)
            after = (machine.two_over_one(cores, seconds=check_s, rounds=1)["ratios"] or [None])[0]
            if not x10_rounds:
                one.update(o)
                two.update(t)
            a, b = o[FLEET_LEG]["throughput_per_s"], t[FLEET_LEG]["throughput_per_s"]
            ca, cb = o["x10_mixed_by_robot_key"]["throughput_per_s"], t["x10_mixed_by_robot_key"]["throughput_per_s"]
            x10_rounds.append({"one_per_s": a, "two_per_s": b, "two_over_one": round(b / a, 2) if a else None,
                               "any_robot_clients_two_over_one": round(cb / ca, 2) if ca else None,
                               "any_robot_clients_per_s": [ca, cb],
                               "machine_two_over_one": before, "machine_two_over_one_after": after,
                               "counted": had_two_cores(before, after),
                               "split": t["x10_robots_per_replica"],
                               "cpu_share": {"one": o[f"{FLEET_LEG}_cpu_share"], "two": t[f"{FLEET_LEG}_cpu_share"]},
                               "low_load_ms": {n: [m["x10_low_load"]["p50_ms"], m["x10_low_load"]["p99_ms"]]
                                               for n, m in (("one", o), ("two", t))}})
    out.update(one=one, two=two, load_average=list(os.getloadavg()), x10_rounds=x10_rounds)
    for leg in LEGS:
        a, b = one[leg]["throughput_per_s"], two[leg]["throughput_per_s"]
        out[f"{leg}_two_over_one"] = round(b / a, 2) if a else None
    counted = counted_rounds(x10_rounds)
    out["rounds_counted"] = len([r for r in x10_rounds if r["counted"]])
    out["x10_mixed_by_robot_key_two_over_one"] = median_over_rounds(counted, "any_robot_clients_two_over_one")
    out["x10_mixed_by_robot_key_two_over_one_summed"] = over_rounds(counted, "any_robot_clients_per_s")
    out[f"{FLEET_LEG}_two_over_one"] = median_over_rounds(counted)
    out[f"{FLEET_LEG}_two_over_one_summed"] = over_rounds(counted)
    machines = [x for r in x10_rounds for x in (r["machine_two_over_one"], r["machine_two_over_one_after"])
                if x is not None]
    out["machine_two_over_one"] = {"min": min(machines), "max": max(machines)} if machines else None
    for leg in LOW_LOAD:
        for q in ("p50_ms", "p99_ms"):
            a, b = one[leg][q], two[leg][q]
            out[f"{leg}_{q}_two_over_one"] = round(b / a, 2) if a and b else None
    for i, q in enumerate(("p50_ms", "p99_ms")):  # the 10x one-client leg of every round: its median ratio
        ratios = [r["low_load_ms"]["two"][i] / r["low_load_ms"]["one"][i] for r in counted  # in round order
                  if r["low_load_ms"]["one"][i] and r["low_load_ms"]["two"][i]]
        out[f"x10_low_load_{q}_two_over_one_rounds"] = [round(x, 2) for x in ratios]
        out[f"x10_low_load_{q}_two_over_one"] = round(statistics.median(ratios), 2) if ratios else None
    out["target_two_over_one"] = 1.6
    out["planner_bound_met"] = (out[f"{FLEET_LEG}_two_over_one"] or 0.0) >= 1.6
    out["errors"] = sum(m[leg]["error_count"] for m in (one, two) for leg in (*LEGS, *LOW_LOAD))
    out["fell_back"] = sum(m[leg]["fell_back"] for m in (one, two) for leg in (*LEGS, *LOW_LOAD))
    return out


def had_two_cores(before: float | None, after: float | None) -> bool:
    """Whether the machine's own two-over-one checks around a round (None: not measurable) say
    that it had its two cores: a neighbour that takes the second core gives less than MACHINE_FLOOR."""
    return all(x is None or x >= MACHINE_FLOOR for x in (before, after))


def counted_rounds(rounds: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rounds in which the machine had its two cores, or all of them when none had."""
    return [r for r in rounds if r["counted"]] or rounds


def over_rounds(rounds: list[dict[str, Any]], key: str | None = None) -> float | None:
    """Two over one over `rounds`: the plans of two replicas summed over the plans of one (each
    round's [one, two] under `key`, else its `one_per_s` and `two_per_s`)."""
    pairs = [(r[key][0], r[key][1]) if key else (r["one_per_s"], r["two_per_s"]) for r in rounds]
    ones, twos = sum(p[0] for p in pairs), sum(p[1] for p in pairs)
    return round(twos / ones, 2) if ones else None


def median_over_rounds(rounds: list[dict[str, Any]], key: str = "two_over_one") -> float | None:
    """The median of the rounds' own two-over-one ratios (under `key`): the figure. Each round is
    one replica then two, a minute apart at most; a neighbour that takes a core for part of one
    round (between its machine checks, which then see nothing) moves that round, and the median of
    three leaves it out where a sum over the rounds would carry it."""
    ratios = [r[key] for r in rounds if r.get(key)]
    return round(statistics.median(ratios), 2) if ratios else None


def _ceiling(res: dict[str, Any], leg: str) -> str | None:
    """What two cores allow two replicas against one in this leg, from the cores each process used:
    with two, the replicas have the two cores less what the clients and the knowledge service took;
    at the same CPU per plan, two over one is at most that over the one replica's cores."""
    one, two = res["one"].get(f"{leg}_cpu_share"), res["two"].get(f"{leg}_cpu_share")
    if not one or not two:
        return None
    cores = min(2, len(res["cores"]))
    used_one = sum(v for k, v in one.items() if k.startswith("planner"))
    others_two = sum(v for k, v in two.items() if not k.startswith("planner"))
    used_two = sum(two.values())
    if used_one <= 0:
        return None
    cap = round((cores - others_two) / used_one, 2)
    return (f"two replicas used {used_two:.2f} of the {cores} cores (the clients and the knowledge service "
            f"{others_two:.2f}), one replica {used_one:.2f}: at the same CPU per plan two over one is at most "
            f"x{cap} on these cores")


def report(res: dict[str, Any]) -> str:
    """The figures of a run, for bench/report/REPORT.md."""
    lines = [f"planner replicas pinned to cores {res['cores'][:2]}, {res['clients']} clients for {res['seconds']} s "
             f"each leg, {res['robots']} robots on the paper site and {res['x10_robots']} on the 10x site (load average at the end {res['load_average']})"]
    for leg, what in LEGS.items():
        o, t = res["one"][leg], res["two"][leg]
        lines.append(f"{what}: 1 replica {o['throughput_per_s']} plans/s (p50 {o['p50_ms']} ms, p99 {o['p99_ms']} ms), "
                     f"2 replicas {t['throughput_per_s']} plans/s (p50 {t['p50_ms']} ms, p99 {t['p99_ms']} ms): "
                     f"x{res[f'{leg}_two_over_one']}")
    verdict = "met" if res["planner_bound_met"] else "MISSED"
    rounds = res.get("x10_rounds", [])
    each = "; ".join(f"round {i + 1}: {r['one_per_s']} -> {r['two_per_s']} plans/s, x{r['two_over_one']} (split "
                     f"{r['split']}; {res['x10_clients']} clients asking for any robot: "
                     f"x{r['any_robot_clients_two_over_one']}; the machine's own two cores just before and after: "
                     f"x{r['machine_two_over_one']}, x{r.get('machine_two_over_one_after')}"
                     f"{'' if r.get('counted', True) else f': not counted, a neighbour took a core (below x{MACHINE_FLOOR})'})"
                     for i, r in enumerate(rounds))
    n_counted = res.get("rounds_counted", len(rounds))
    over = (f", over the {n_counted} of {len(rounds)} rounds of one replica then two in which the machine had its "
            f"two cores" if rounds else "")
    lines.append(f"the heaviest leg (10x mixed tasks, {res['x10_robots']} robots each asking its own plans) two over "
                 f"one, the median of the rounds' ratios{over}: x{res[f'{FLEET_LEG}_two_over_one']} (target >= "
                 f"x{res['target_two_over_one']}: {verdict}; their plans summed over those rounds: "
                 f"x{res.get(f'{FLEET_LEG}_two_over_one_summed')}; {res['x10_clients']} clients asking for any robot: "
                 f"x{res['x10_mixed_by_robot_key_two_over_one']}); "
                 f"{each + '; ' if each else ''}the paper legs are bound by the clients and the bus on the same two cores")
    lines.append("why each robot asks its own plans in the target leg: a client that asks for any robot and waits "
                 "for the busier replica's answer sends nothing to the other meanwhile, so those clients measure "
                 "the busier replica alone (capped at robots / its robots of one, which rendezvous hashing leaves "
                 "uneven: 64 robots split 32:32 to 39:25 between runs); robots that each wait only for their own "
                 "plan keep every replica's own robots' requests waiting, so the two replicas' capacity is measured")
    if res.get("machine_two_over_one"):
        m = res["machine_two_over_one"]
        lines.append(f"this machine's two cores on pure Python work (bench/machine.py, one pinned process then two, "
                     f"before and after each round): x{m['min']} to x{m['max']}; the replicas share the same two cores "
                     "with the clients and the knowledge service")
    for leg, what in LOW_LOAD.items():
        o, t = res["one"][leg], res["two"][leg]
        every = ""
        first = ""
        if leg == "x10_low_load" and res.get("x10_low_load_p50_ms_two_over_one_rounds"):
            per_round = res["x10_low_load_p50_ms_two_over_one_rounds"]
            first = "round 1: "
            every = (f"; the ratios are the median over the {len(per_round)} counted rounds; each round's p50 ratio "
                     f"{per_round}, p99 {res['x10_low_load_p99_ms_two_over_one_rounds']}")
        lines.append(f"{what}: p50/p99 {first}1 replica {o['p50_ms']}/{o['p99_ms']} ms, 2 replicas {t['p50_ms']}/{t['p99_ms']} ms "
                     f"(x{res[f'{leg}_p50_ms_two_over_one']} / x{res[f'{leg}_p99_ms_two_over_one']}{every})")
    for leg in ("mixed_by_robot_key", "x10_mixed_by_robot_key", FLEET_LEG):
        per_core = []
        for n in ("one", "two"):
            share = res[n][f"{leg}_cpu_share"]
            used = sum(v for k, v in share.items() if k.startswith("planner"))
            per_core.append(round(res[n][leg]["throughput_per_s"] / used, 1) if used else None)
        ceiling = _ceiling(res, leg)
        if ceiling is not None:
            lines.append(f"'{LEGS[leg]}': {ceiling}")
        lines.append(f"cores used during '{LEGS[leg]}' (CPU seconds per second): 1 replica "
                     f"{res['one'][f'{leg}_cpu_share']}, 2 replicas {res['two'][f'{leg}_cpu_share']}; plans per "
                     f"second of planner CPU: {per_core[0]} with 1 replica and {per_core[1]} with 2 (equal when each "
                     "replica's work does not grow with their number; the clients and the knowledge service use the "
                     "rest of the two cores)")
    for site, key, n in (("paper", "robots_per_replica", res["robots"]),
                         ("10x", "x10_robots_per_replica", res["x10_robots"])):
        split = res["two"][key]
        lines.append(f"{site}: robots per replica with 2 replicas {split} of {n} (for clients that ask for any "
                     f"robot, where the replicas are the limit, the busier one caps two at x{round(n / max(split), 2)} "
                     "of one)")
    lines.append("expected on N replicas, each on a core of its own: N times one replica's rate while robots "
                 "outnumber replicas and the replicas are the limit, capped at (robots / the busiest replica's robots) "
                 "of one; a robot's plans stay on one replica, and the knowledge service answers each replica's "
                 "revision checks (one in flight per replica, shared by the plans that arrived before it started: "
                 "a busy replica's queued plans find one already answered), so it is the next limit")
    lines.append(f"errors (no reply, two replies, error replies): {res['errors']}")
    lines.append(f"requests that no queryable on plan/<robot> answered, asked again on the shared key as "
                 f"request_plan does (a client session's stale route after an ownership change, schemas/README.md): "
                 f"{res['fell_back']}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--clients", type=int, default=None)
    ap.add_argument("--seconds", type=float, default=None)
    ap.add_argument("--robots", type=int, default=None, help="robots on the site, the paper's four copied (16)")
    ap.add_argument("--rounds", type=int, default=None, help="rounds of the 10x legs, one replica then two (3)")
    ap.add_argument("--out", type=Path, default=None, help="also write the result as JSON here")
    a = ap.parse_args()
    res = run(a.quick, clients=a.clients, seconds=a.seconds, robots=a.robots, rounds=a.rounds)
    text = json.dumps(res, indent=2)
    if a.out is not None:
        a.out.write_text(text)
    print(text)
    print(report(res))


if __name__ == "__main__":
    main()
