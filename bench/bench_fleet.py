"""Fleet dispatcher benchmark: allocation latency per task, and the heuristic's gap to the exact method.

    python -m bench.bench_fleet [--quick]

- Latency: one task submitted to a fleet of 12 robots on the paper site (the site's four robots
  and two copies of each, at random places of their areas), with the real planner in-process
  (the planner service's warm caches, no bus): the dispatcher plans the task for every robot and
  picks one, planning only the robots whose lower bound (shortest distances along the connections
  they may use, `services/dispatcher/bounds.py`) can still beat the best finish found. Target:
  median < 20 ms. The baseline, measured in the same run, is one plan for one named robot (what a
  client that picks the robot itself pays); the ratio says what choosing costs. Then the generated
  10x site (x10) with 40 robots (target: median < 200 ms): 40 tasks, 12 in quick mode.
- Gap: seeded random batches of 3-8 tasks for the paper site's 4 robots (at random places), each
  allocated by the exact branch and bound and by regret insertion with relocation; the ratio of the makespans
  (heuristic / exact: 1.0 is optimal) is reported as mean and worst, with the time of each method.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import time
from functools import cache
from typing import Any

from bench import progress
from bench.fleet_queue import elevator_queue, spread
from bench.fleet_tasks import random_tasks, task_places
from schemas import PlanReply, PlanRequest, TaskKind
from schemas.fleet import AllocationMethod
from services.dispatcher.batch import allocate_batch
from services.dispatcher.bounds import geometry_of
from services.dispatcher.core import DispatcherCore
from services.dispatcher.costs import Costs
from services.dispatcher.site import PLACES_QUERY, place_kinds, stuff_place, stuff_query
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.core import PlannerCore

__all__ = ["run", "report", "fleet_site", "robot_copies"]

_TOSM = "https://w3id.org/tosmnav/tosm#"
_ASSERTED = "urn:tosmnav:graph:asserted"


def _ms(xs: list[float]) -> dict[str, float]:
    xs = sorted(xs)
    return {"p50_ms": round(statistics.median(xs) * 1e3, 2), "p90_ms": round(xs[int(0.9 * (len(xs) - 1))] * 1e3, 2),
            "max_ms": round(xs[-1] * 1e3, 2), "n": len(xs)}


def copy_robot(kc: KnowledgeCore, src: str, name: str, start: str) -> list[str]:
    """N-Triples lines of a robot `name` like `src` (its asserted facts, renamed) standing at `start`."""
    q = f"CONSTRUCT {{ <{_TOSM}{src}> ?p ?o }} WHERE {{ GRAPH <{_ASSERTED}> {{ <{_TOSM}{src}> ?p ?o }} }}"
    lines = kc.query(q).body.decode().splitlines()
    out = [ln.replace(f"<{_TOSM}{src}>", f"<{_TOSM}{name}>", 1) for ln in lines if ln.strip() and "isLocatedAt" not in ln]
    out.append(f"<{_TOSM}{name}> <{_TOSM}isLocatedAt> <{_TOSM}{start}> .")
    return out


def robot_copies(site: str, robots: int, turtle_extra: str = "") -> tuple[str, KnowledgeCore]:
    """The site's Turtle (plus `turtle_extra`) with its robots copied until there are `robots` of
    them: each copy `<robot>_c<k>` has the original's class, velocity, footprint and working area,
    and starts where the original does; and that site's knowledge core (built once)."""
    turtle = resolve_site(site).turtle + turtle_extra
    kc = KnowledgeCore(turtle, site_name=site)
    base = kc.robots()
    extra: list[str] = []
    for i in range(robots - len(base)):
        src = base[i % len(base)]
        extra += copy_robot(kc, src, f"{src}_c{i // len(base) + 2}", str(kc.ondemand(src).located_at))
    if not extra:
        return turtle, kc
    turtle += "\n" + "\n".join(extra) + "\n"
    return turtle, KnowledgeCore(turtle, site_name=f"{site}+{robots}")


def fleet_site(site: str, robots: int, seed: int = 0, turtle_extra: str = "") -> tuple[KnowledgeCore, dict[str, str]]:
    """The site with its robots copied until there are `robots` of them (`robot_copies`), and a
    random start place for each, none of them shared (a car, a doorway, a single-robot place) nor
    the same twice while there are places enough."""
    _turtle, kc = robot_copies(site, robots, turtle_extra)
    rng = random.Random(seed)
    starts: dict[str, str] = {}
    for r in kc.robots():
        db = kc.ondemand(r)
        ok = sorted(p.name for p in db.places if p.is_leaf and p.name in db.can_working_at and not p.single_robot
                    and not any(c in ("Doorway", "PassengerElevator", "FreightElevator") for c in p.classes))
        free = [p for p in ok if p not in starts.values()]
        starts[r] = rng.choice(free or ok)
    return kc, starts




def _latency(site: str, robots: int, trials: int, seed: int) -> dict[str, Any]:
    kc, starts = fleet_site(site, robots, seed)
    planner = PlannerCore(ondemand=kc.ondemand)
    places = place_kinds(kc.query(PLACES_QUERY).body)
    rng = random.Random(seed)
    tasks = random_tasks(task_places(kc, kc.robots()[:4], in_area=True), rng, trials, patrols_return=True)
    for r in kc.robots():  # warm the planner's per-robot models, as a running planner service has them
        planner.plan(PlanRequest(robot=r, task=TaskKind.GUIDANCE, goal=starts[r], start=starts[r]))
    geometry = {r: geometry_of(kc.ondemand(r)) for r in kc.robots()}  # static: the adapter keeps it too

    def locate(stuff: str) -> str | None:  # as the adapter asks the knowledge service (here in-process)
        q = stuff_query(stuff)
        return stuff_place(kc.query(q).body) if q else None

    fleet, one, assigned, planned = [], [], 0, 0
    by_kind: dict[str, list[float]] = {}
    for t in tasks:
        core = DispatcherCore(planner.plan, clock=lambda: 0.0, places=places, geometry=geometry.get, locate=locate)
        for r in kc.robots():
            core.robot_seen(r, starts[r])
        t0 = time.perf_counter()
        rep, _eff = core.submit(t)
        fleet.append(time.perf_counter() - t0)
        by_kind.setdefault(t.task.value, []).append(fleet[-1])
        assigned += rep.status.value == "assigned"
        planned += sum(c.planned for c in rep.candidates)
        r = rep.robot or kc.robots()[0]
        req = PlanRequest(robot=r, task=t.task, goal=t.goal, stuff=t.stuff, places=t.places, start=starts[r],
                          return_home=t.return_home)
        t0 = time.perf_counter()
        planner.plan(req)
        one.append(time.perf_counter() - t0)
    f, o = _ms(fleet), _ms(one)
    return {"site": site, "robots": len(kc.robots()), "submit": f, "one_plan": o, "assigned": assigned,
            "robots_planned_per_task": round(planned / len(tasks), 1),
            "p50_ms_by_kind": {k: round(statistics.median(v) * 1e3, 2) for k, v in sorted(by_kind.items())},
            "tasks": len(tasks), "p50_over_one_plan": round(f["p50_ms"] / max(o["p50_ms"], 1e-3), 1)}


def _gap(batches: int, seed: int) -> dict[str, Any]:
    kc, _ = fleet_site("paper", 4, seed)
    planner = PlannerCore(ondemand=kc.ondemand)
    places = place_kinds(kc.query(PLACES_QUERY).body)

    @cache
    def plan(req: PlanRequest) -> PlanReply:  # the map does not change in this run: one plan per request
        return planner.plan(req)

    rng = random.Random(seed)
    pool = random_tasks(task_places(kc, kc.robots()[:4], in_area=True), rng, 40, patrols_return=True)
    ratios: list[float] = []
    t_exact: list[float] = []
    t_regret: list[float] = []
    skipped = optimal = 0
    for b in range(batches):
        r2 = random.Random(seed * 1000 + b)
        tasks = r2.sample(pool, r2.randint(3, 8))
        frees = []
        for r in kc.robots():
            db = kc.ondemand(r)
            frees.append((r, 0.0, r2.choice(sorted(p for p in db.can_working_at if not p.startswith("doorway")))))
        reps = {}
        for method, times in ((AllocationMethod.EXACT, t_exact), (AllocationMethod.REGRET, t_regret)):
            costs = Costs(plan, dict(enumerate(tasks)), places=places, homes={})
            t0 = time.perf_counter()
            reps[method] = allocate_batch(costs, tasks, frees, now=0.0, force=method)
            times.append(time.perf_counter() - t0)
        ex, rg = reps[AllocationMethod.EXACT], reps[AllocationMethod.REGRET]
        if ex.method is not AllocationMethod.EXACT or len(rg.unassignable) != len(ex.unassignable) \
                or ex.makespan <= 0:
            skipped += 1
            continue
        ratios.append(rg.makespan / ex.makespan)
        optimal += abs(rg.makespan - ex.makespan) < 1e-6
    return {"batches": batches, "compared": len(ratios), "skipped": skipped,
            "makespan_ratio_mean": round(statistics.mean(ratios), 4) if ratios else None,
            "makespan_ratio_worst": round(max(ratios), 4) if ratios else None,
            "heuristic_optimal_share": round(optimal / len(ratios), 3) if ratios else None,
            "exact": _ms(t_exact), "regret": _ms(t_regret),
            "exact_p50_over_regret_p50": round(statistics.median(t_exact) / max(statistics.median(t_regret), 1e-9), 1)}


def run(quick: bool = False, *, seed: int = 1) -> dict[str, Any]:
    progress.total(4)
    progress.step("latency paper, 12 robots")
    out: dict[str, Any] = {"latency": [_latency("paper", 12, 30 if quick else 200, seed)]}
    progress.step("latency x10, 40 robots")
    out["latency"].append(_latency("x10", 40, 12 if quick else 40, seed))
    progress.step("heuristic vs exact batches")
    out["gap"] = _gap(40 if quick else 200, seed)
    progress.step("a saturated elevator's queue, with and without keeping a timed-out robot's place")
    out["queue"] = _queue(10)  # a tenth of a second: the same in quick mode
    return out


def _queue(seeds: int) -> dict[str, Any]:
    """One elevator for 10 and 15 robots (2.5 and 3.75 times its rides an hour), the reservation
    table as it is against one that queues a re-ask anew (fleet_queue.py), same arrivals."""
    out: dict[str, Any] = {"seeds": seeds, "cases": []}
    for robots in (10, 15):
        rows = {side: [elevator_queue(robots, seed=s, grace=g) for s in range(1, seeds + 1)]
                for side, g in (("kept", None), ("anew", -1.0))}
        case: dict[str, Any] = {"robots": robots}
        for side, runs in rows.items():
            case[side] = {"trips": sum(r["trips"] for r in runs), "timeouts": sum(r["timeouts"] for r in runs),
                          **spread([w for r in runs for w in r["waits"]])}
        case["wait_max_anew_over_kept"] = round(case["anew"]["wait_max_s"] / max(1, case["kept"]["wait_max_s"]), 2)
        case["wait_p90_anew_over_kept"] = round(case["anew"]["wait_p90_s"] / max(1, case["kept"]["wait_p90_s"]), 2)
        out["cases"].append(case)
    return out


def report(res: dict[str, Any]) -> str:
    lines = []
    for lat in res["latency"]:
        s, o = lat["submit"], lat["one_plan"]
        target = 20.0 if lat["site"] == "paper" else 200.0
        lines.append(f"{lat['site']}, {lat['robots']} robots: one task submitted p50 {s['p50_ms']} ms "
                     f"(p90 {s['p90_ms']}, max {s['max_ms']}; target < {target:.0f} ms: "
                     f"x{round(s['p50_ms'] / target, 2)} of it); one plan for a named robot p50 {o['p50_ms']} ms; "
                     f"choosing costs x{lat['p50_over_one_plan']} one plan; {lat['assigned']}/{lat['tasks']} assigned; "
                     f"{lat['robots_planned_per_task']} robots planned per task (the rest bounded out); "
                     f"p50 by kind (ms): {lat['p50_ms_by_kind']}")
    g = res["gap"]
    lines.append(f"heuristic (regret insertion + relocation) makespan / exact makespan on {g['compared']} random batches of 3-8 tasks x 4 "
                 f"robots: mean x{g['makespan_ratio_mean']}, worst x{g['makespan_ratio_worst']}, optimal in "
                 f"{g['heuristic_optimal_share']} of them ({g['skipped']} skipped)")
    lines.append(f"time per batch: exact p50 {g['exact']['p50_ms']} ms (max {g['exact']['max_ms']}), regret p50 "
                 f"{g['regret']['p50_ms']} ms: exact x{g['exact_p50_over_regret_p50']} the heuristic")
    q: dict[str, Any] = res.get("queue") or {}
    for c in q.get("cases", []):
        k, a = c["kept"], c["anew"]
        lines.append(f"one elevator, {c['robots']} robots (rides 100 s, a trip every 300 s each, timeout 600 s, re-plan "
                     f"5 s; {q['seeds']} seeded hours, every trip's wait): keeping a timed-out robot's place "
                     f"waits p50/p90/max {k['wait_p50_s']}/{k['wait_p90_s']}/{k['wait_max_s']} s with {k['timeouts']} "
                     f"timeouts over {k['trips']} trips; queued anew {a['wait_p50_s']}/{a['wait_p90_s']}/{a['wait_max_s']} "
                     f"s with {a['timeouts']}: the longest wait x{c['wait_max_anew_over_kept']} and p90 "
                     f"x{c['wait_p90_anew_over_kept']} of keeping it (above 1: shorter when kept), p50 "
                     f"x{round(a['wait_p50_s'] / max(1, k['wait_p50_s']), 2)} (the elevator is as busy either way: "
                     "keeping the place spreads the same waiting more evenly, as no robot that timed out goes last)")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true", help="print the raw figures")
    a = ap.parse_args()
    res = run(a.quick)
    print(json.dumps(res, indent=2) if a.json else report(res))


if __name__ == "__main__":
    main()
