"""Reliability: 1,000 seeded deliveries on the simulated fleet, beside the paper's 96.7 % over 30.

    python -m bench.bench_reliability [--quick] [--runs N]

Run i is seeded with i: a random robot of the paper site, a random start and goal it may use,
then a world that changes under it — places on (and off) its route blocked at random times,
hinged doors on its route closed, the route's elevator losing its radio, and 5 % of wireless
calls lost anyway. Each run goes through the real knowledge and planner cores and the executive
(fresh knowledge per run). Every run must end at the goal or with an explained "no plan": one whose
reason names the injected cause (`names_the_cause`: the blocked place, the closed door, the elevator
whose radio was lost, said as such); a run that raises, ends otherwise, explains with anything else,
or takes longer than `HANG_S` wall seconds counts against us.
Reported: success rate (all runs, and runs whose goal stayed reachable), re-plans per run, time
lost to re-planning (simulated seconds spent on failed behaviors and backing out of them), and
the extra time over the first plan.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import threading
import time
import traceback
from typing import Any

from bench import progress
from schemas import ChangeKind, MapChange, MapUpdate, PlanRequest, TaskKind, UpdateAck
from schemas.robot import TaskOutcome, TaskResult, WorldEvent, WorldEventKind
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.core import PlannerCore
from services.planner.model import build_model
from services.planner.tasks import region_nodes
from services.robot_gateway.executive import Executive
from services.robot_gateway.sim.fleet import build_sim_fleet
from services.robot_gateway.sim.robot import SimConfig

__all__ = ["run", "one_run", "report", "PAPER"]

PAPER = {"runs": 30, "successes": 29, "rate": 96.7}
HANG_S = 60.0
ROBOTS = ("kirobot1", "nrlab02_1", "nrlab04_1", "smartcookie1")


def _world(rng: random.Random, route: list[tuple[str, ...]], duration: float, nodes: list[str], goal: str,
           doors: dict[str, list[str]]) -> list[WorldEvent]:
    moves = [b for b in route if b[0].startswith(("goto", "move_floor"))]
    on_route = sorted({b[3] for b in moves} - {goal})
    ev: list[WorldEvent] = []

    def at() -> float:
        return round(rng.uniform(0.0, max(duration, 1.0)), 1)

    if on_route and rng.random() < 0.5:
        for p in rng.sample(on_route, k=min(len(on_route), rng.choice((1, 1, 2, 3)))):
            ev.append(WorldEvent(kind=WorldEventKind.PLACE_BLOCKED, subject=p, at=at(), source="bench"))
    if rng.random() < 0.2:
        ev.append(WorldEvent(kind=WorldEventKind.PLACE_BLOCKED, subject=rng.choice(nodes), at=at(), source="bench"))
    hinged = sorted({d for b in moves if b[0] == "goto_place_through_doorway" for d in doors.get(b[4], ())})
    if hinged and rng.random() < 0.3:
        ev.append(WorldEvent(kind=WorldEventKind.DOOR_CLOSED, subject=rng.choice(hinged), at=at(), source="bench"))
    lifts = sorted({b[6] for b in moves if b[0] == "move_floor_using_elevator"})
    if lifts and rng.random() < 0.15:
        ev.append(WorldEvent(kind=WorldEventKind.ELEVATOR_COMM_LOST, subject=rng.choice(lifts), at=at(),
                             source="bench"))
    if rng.random() < 0.03:
        ev.append(WorldEvent(kind=WorldEventKind.PLACE_BLOCKED, subject=goal, at=at(), source="bench"))
    return ev


def names_the_cause(reason: str, events: list[WorldEvent], failures: Any, model: Any) -> bool:
    """A no-plan is explained only when its reason names what was done to this run: a place that
    was blocked, a door that was closed (or its doorway), or an elevator whose radio was lost (or
    that lost a call anyway) said as such; any other reason, however long, explains nothing."""
    words = reason.replace(";", " ").replace(",", " ").replace(":", " ").split()
    said = set(words)
    for e in events:
        if e.kind is WorldEventKind.PLACE_BLOCKED and e.subject in said:
            return True
        if e.kind is WorldEventKind.DOOR_CLOSED:
            doorway = next((d for d, objs in model.doors.items() if any(o.name == e.subject for o in objs)), None)
            if e.subject in said or (doorway is not None and doorway in said and "closed" in reason):
                return True
    lifts = {str(f[1]) for f in failures if f[0] == "elevator_unreachable"}
    lifts |= {e.subject for e in events if e.kind is WorldEventKind.ELEVATOR_COMM_LOST}
    return any(lift in said and "radio" in reason for lift in lifts)


def one_run(seed: int, turtle: str) -> dict[str, Any]:
    rng = random.Random(seed)
    kc = KnowledgeCore(turtle, site_name="paper")
    planner = PlannerCore(ondemand=kc.ondemand, clock=lambda: 0.0)
    robot = rng.choice(ROBOTS)
    db = kc.ondemand(robot)
    model = build_model(db, PlanRequest(robot=robot, task=TaskKind.GUIDANCE))
    nodes = sorted(n for n in model.kind if model.is_node(n))
    while True:  # a start and a goal between which the robot has a plan on the unchanged map
        start, goal = rng.sample(nodes, 2)
        if planner.plan(PlanRequest(robot=robot, task=TaskKind.GUIDANCE, start=start, goal=goal)).status.value \
                .startswith("solved"):
            break
    # the parcel to deliver waits at the start: the delivery finds it there from the map
    at = model.places[start]
    kc.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=f"parcel{seed}", object_class="Box",
                                          place=start, x=at.x, y=at.y, z=at.z),), source="bench"))
    req = PlanRequest(robot=robot, task=TaskKind.DELIVERY, stuff=f"parcel{seed}", goal=goal)
    first = planner.plan(req)
    assert first.status.value.startswith("solved"), first.reason
    hinged = {d: [o.name for o in model.doors.get(d, ()) if "HingedDoor" in o.classes] for d in model.doors}
    events = _world(rng, [tuple(b) for b in first.behaviors], first.duration, nodes, goal, hinged)
    fleet = build_sim_fleet(databases=[db], seed=seed, placements={robot: start}, events=events,
                            config=SimConfig(tick=2.0, elevator_loss=0.05))

    def update(u: MapUpdate) -> UpdateAck:
        return kc.apply(u)[0]

    ex = Executive(fleet.drivers[robot], plan=planner.plan, update=update, ondemand=lambda r: kc.ondemand(r),
                   region_nodes=region_nodes)
    box: dict[str, Any] = {}

    def work() -> None:
        try:
            box["result"] = ex.run(req, f"run{seed}")
        except Exception:  # noqa: BLE001 - a crash is a finding, not the end of the benchmark
            box["crash"] = traceback.format_exc()

    t0 = time.perf_counter()
    th = threading.Thread(target=work, daemon=True)
    th.start()
    th.join(HANG_S)
    wall = time.perf_counter() - t0
    out: dict[str, Any] = {"seed": seed, "robot": robot, "start": start, "goal": goal, "wall_s": round(wall, 3),
                           "events": [f"{e.kind.value} {e.subject} @{e.at}" for e in events]}
    if th.is_alive():
        ex.cancel()
        return {**out, "verdict": "hang"}
    if "crash" in box:
        return {**out, "verdict": "crash", "error": box["crash"][-2000:]}
    res: TaskResult = box["result"]
    explained = res.outcome is TaskOutcome.NO_PLAN and names_the_cause(res.reason, events, res.failures, model)
    arrived = res.outcome is TaskOutcome.SUCCEEDED and res.place == goal
    return {**out, "verdict": "arrived" if arrived else "no_plan" if explained else "unexplained",
            "outcome": res.outcome.value, "reason": res.reason, "replans": res.replans, "lost_s": res.lost_time,
            "sim_s": res.sim_duration, "planned_s": res.planned_duration, "failures": [list(f) for f in res.failures],
            "goal_cut": any(e.subject == goal for e in events)}


def run(quick: bool = False, runs: int | None = None) -> dict[str, Any]:
    n = runs if runs is not None else (50 if quick else 1000)
    turtle = resolve_site("paper").turtle
    rows = [one_run(i, turtle) for i in progress.cases(range(n), lambda i: f"delivery {i + 1}")]
    arrived = [r for r in rows if r["verdict"] == "arrived"]
    finished = [r for r in rows if "replans" in r]
    perturbed = [r for r in finished if r["failures"]]
    count = {v: sum(r["verdict"] == v for r in rows) for v in ("arrived", "no_plan", "unexplained", "crash", "hang")}
    reasons: dict[str, int] = {}
    for r in rows:
        if r["verdict"] == "no_plan":
            lift = any(f[0] == "elevator_unreachable" for f in r["failures"])
            key = "elevator radio lost" if lift else "goal blocked" if r["goal_cut"] else "every route cut"
            reasons[key] = reasons.get(key, 0) + 1
    lost = [r["lost_s"] for r in finished]
    return {
        "runs": n, "verdicts": count, "no_plan_because": reasons,
        "success_rate_pct": round(100 * len(arrived) / n, 2),
        "ended_as_required_pct": round(100 * (count["arrived"] + count["no_plan"]) / n, 2),
        "runs_with_failures": len(perturbed),
        "success_rate_after_failures_pct": round(100 * sum(r["verdict"] == "arrived" for r in perturbed)
                                                 / max(1, len(perturbed)), 2),
        "replans_per_run": round(statistics.mean(r["replans"] for r in finished), 3) if finished else None,
        "max_replans": max((r["replans"] for r in finished), default=0),
        "lost_s_per_run": round(statistics.mean(lost), 2) if lost else None,
        "lost_s_per_replanned_run": round(statistics.mean(r["lost_s"] for r in perturbed), 2) if perturbed else None,
        "extra_s_over_first_plan_per_arrival": round(statistics.mean(r["sim_s"] - r["planned_s"] for r in arrived), 2)
        if arrived else None,
        "wall_ms_per_run": round(1e3 * statistics.mean(r["wall_s"] for r in rows), 1),
        "paper": PAPER,
        "bad_runs": [r for r in rows if r["verdict"] in ("unexplained", "crash", "hang")][:20],
        "examples": [r for r in rows if r["verdict"] == "no_plan"][:3],
    }


def report(res: dict[str, Any]) -> str:
    v = res["verdicts"]
    return "\n".join([
        f"{res['runs']} seeded deliveries: {v['arrived']} arrived, {v['no_plan']} ended with an explained no plan, "
        f"{v['unexplained']} unexplained, {v['crash']} crashed, {v['hang']} hung",
        f"success rate {res['success_rate_pct']} % (paper: {PAPER['rate']} % over {PAPER['runs']}); "
        f"ended as required (goal or explained no plan): {res['ended_as_required_pct']} %",
        f"runs that met a failure: {res['runs_with_failures']}, of which arrived: "
        f"{res['success_rate_after_failures_pct']} %",
        f"re-plans per run {res['replans_per_run']} (max {res['max_replans']}); time lost to re-planning "
        f"{res['lost_s_per_run']} s per run, {res['lost_s_per_replanned_run']} s per re-planned run; "
        f"extra over the first plan {res['extra_s_over_first_plan_per_arrival']} s per arrival",
        f"no plan because: {res['no_plan_because']}; wall {res['wall_ms_per_run']} ms per run",
    ])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--json", action="store_true", help="print the full result as JSON")
    args = ap.parse_args(argv)
    res = run(quick=args.quick, runs=args.runs)
    print(json.dumps(res, indent=1, default=str) if args.json else report(res))
    bad = res["verdicts"]["unexplained"] + res["verdicts"]["crash"] + res["verdicts"]["hang"]
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
