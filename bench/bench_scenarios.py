"""The paper's scenarios: query, problem and planning times (Figure 9) and whole requests over Zenoh.

    python -m bench.bench_scenarios [--quick]

Measurements per scenario, all in this run:
- the planner core in-process, warm: on-demand query (a cache hit), problem generation, planning,
  validation and the whole `plan` call (median);
- in-process from nothing: the on-demand database built with no cached records, and a whole plan
  by a fresh planner (no model, statics or graph kept);
- the whole request over Zenoh on loopback (client -> planner queryable -> knowledge on-demand ->
  reply), warm (the planner holds the robot's on-demand database of this revision) and cold (right
  after a map change, so the database is fetched again), median and p90;
- Kairos on the same PDDL (`backend="kairos"`): its whole request in process against ours (the
  same scope on both sides), and its plan's duration against ours;
- the paper's whole task (Figure 9) over our whole request over Zenoh, warm and cold.
The paper's pipeline (Pellet, SPARQL, POPF) took 746–1426 ms per task (Figure 9).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import zenoh

from bench import progress
from schemas import (
    ChangeKind,
    DoorState,
    Keys,
    MapChange,
    MapUpdate,
    OnDemandDatabase,
    PlanReply,
    PlanRequest,
    TaskKind,
    decode,
    encode,
)
from services.common.lifecycle import open_session
from services.common.matching import wait_queryable
from services.common.zconfig import ZenohSettings, free_port
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.adapter import planner_setup
from services.planner.core import PlannerCore
from tosmnav.scenarios import SCENARIOS, Scenario

__all__ = ["run"]

PAPER_TOTAL_MS = {"delivery": 1019.0, "guidance": 746.0, "surveillance": 769.0, "patrol": 1426.0}


def _pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * (len(xs) - 1) + 0.5))]


def _bus_plan(session: Any, keys: Keys, req: PlanRequest) -> PlanReply:
    (r,) = list(session.get(keys.plan, payload=encode(req), encoding=zenoh.Encoding("application/msgpack"),
                            timeout=30))
    return decode(r.ok.payload.to_bytes(), PlanReply)


def _in_process(core: PlannerCore, sc: Scenario, repeats: int) -> dict[str, Any]:
    """Warm (the planner holds this revision's database and model: `query` is a cache hit) medians
    of each step and of the whole `plan` call."""
    parts: dict[str, list[float]] = {}
    reply = core.plan(sc.request)
    whole = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        reply = core.plan(sc.request)
        whole.append((time.perf_counter() - t0) * 1e3)
        for k, v in (reply.timings_ms or {}).items():
            parts.setdefault(k, []).append(v)
    return {"reply": reply, "request": statistics.median(whole), **{k: statistics.median(v) for k, v in parts.items()}}


def _from_nothing(kc: KnowledgeCore, sc: Scenario, repeats: int) -> dict[str, float]:
    """Cold, in process: the robot's on-demand database built with no cached records, and a whole
    plan by a fresh planner on a fresh database (no model, statics or graph kept)."""
    from services.knowledge.ondemand import InfoCache, build_ondemand

    robot = sc.request.robot
    query, whole = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        db = build_ondemand(kc.facts, robot, kc.revision, InfoCache(), kc.rule_of)
        query.append((time.perf_counter() - t0) * 1e3)
        def held(_robot: str, _at: float | None, db: OnDemandDatabase = db) -> OnDemandDatabase:
            return db

        fresh = PlannerCore(ondemand=held)
        t0 = time.perf_counter()
        fresh.plan(sc.request)
        whole.append((time.perf_counter() - t0) * 1e3)
    return {"query_from_nothing_ms": round(statistics.median(query), 2),
            "request_fresh_planner_ms": round(statistics.median(whole), 2)}


def _site_run(site: str, repeats: int, kairos: bool) -> dict[str, Any]:
    scenarios = [s for s in SCENARIOS if s.site == site]
    kc = KnowledgeCore(resolve_site(site).turtle, site_name=site)
    core = PlannerCore(ondemand=kc.ondemand)
    out: dict[str, Any] = {}
    for sc in scenarios:
        ip = _in_process(core, sc, repeats)
        reply: PlanReply = ip.pop("reply")
        row: dict[str, Any] = {"robot": sc.request.robot, "behaviors": len(reply.behaviors),
                               "duration_s": round(reply.duration, 1), "status": reply.status.value,
                               "paper_behaviors": sc.paper_behaviors, "paper_duration_s": sc.paper_duration,
                               "paper_ms": sc.paper_ms,
                               **{f"{k}_ms": round(v, 3) for k, v in ip.items()},
                               **_from_nothing(kc, sc, max(3, repeats // 3))}
        if reply.lower_bound:
            row["gap_to_lower_bound_pct"] = round(100 * (reply.duration / reply.lower_bound - 1), 2)
        if kairos:
            kreq = PlanRequest(**{**sc.request.__dict__, "backend": "kairos"})
            t0 = time.perf_counter()
            kr = core.plan(kreq)
            row["kairos_ms"] = round((time.perf_counter() - t0) * 1e3, 1)  # the whole request, in process
            row["kairos_status"] = kr.status.value
            row["kairos_request_over_tosm_request"] = round(row["kairos_ms"] / row["request_ms"], 1)
            if kr.behaviors and reply.duration:
                row["kairos_duration_ratio"] = round(kr.duration / reply.duration, 3)
        out[sc.name] = row
    # over Zenoh
    keys = Keys("bench")
    ep = f"tcp/127.0.0.1:{free_port()}"
    kc_bus = KnowledgeCore(resolve_site(site).turtle, site_name=site)
    with open_session(ZenohSettings(listen=(ep,))) as svc, open_session(ZenohSettings(connect=(ep,))) as cli:
        handles = knowledge_setup(kc_bus, keys)(svc, "k") + planner_setup(keys)(svc, "p")
        for key in (keys.plan, keys.update):
            wait_queryable(cli, key)
        for sc in scenarios:
            _bus_plan(cli, keys, sc.request)
            warm = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                _bus_plan(cli, keys, sc.request)
                warm.append((time.perf_counter() - t0) * 1e3)
            cold = []
            for i in range(max(3, repeats // 3)):
                upd = MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject=_a_door(kc_bus),
                                                   state=DoorState.OPEN if i % 2 else DoorState.CLOSED),))
                list(cli.get(keys.update, payload=encode(upd), timeout=10))
                t0 = time.perf_counter()
                _bus_plan(cli, keys, sc.request)
                cold.append((time.perf_counter() - t0) * 1e3)
            row = out[sc.name]
            row.update(bus_warm_p50_ms=round(_pct(warm, 0.5), 2), bus_warm_p90_ms=round(_pct(warm, 0.9), 2),
                       bus_cold_p50_ms=round(_pct(cold, 0.5), 2))
            paper = PAPER_TOTAL_MS.get(sc.name)
            if paper:  # the paper's whole task (Figure 9) over our whole request over Zenoh: warm, right after a map change
                row["paper_total_ms"] = paper
                row["paper_over_bus_warm"] = round(paper / row["bus_warm_p50_ms"], 1)
                row["paper_over_bus_after_change"] = round(paper / row["bus_cold_p50_ms"], 1)
        # re-plan after a blocked road (Figure 8): the update, then the plan from road2
        deliv = next((s for s in scenarios if s.blocked_after), None)
        if deliv is not None:
            times = []
            for i in range(repeats):
                kind = ChangeKind.PLACE_BLOCKED if i % 2 == 0 else ChangeKind.PLACE_CLEARED
                upd = MapUpdate(changes=(MapChange(kind=kind, subject=deliv.blocked_after or ""),))
                t0 = time.perf_counter()
                list(cli.get(keys.update, payload=encode(upd), timeout=10))
                _bus_plan(cli, keys, PlanRequest(**{**deliv.request.__dict__, "start": deliv.replan_from,
                                                    "pickup": None}))
                times.append((time.perf_counter() - t0) * 1e3)
            out["replan_after_block"] = {"update_plus_plan_p50_ms": round(_pct(times, 0.5), 2),
                                         "p90_ms": round(_pct(times, 0.9), 2)}
        for h in handles:
            h.undeclare()
    return out


def _a_door(kc: KnowledgeCore) -> str:
    from services.knowledge import vocab as v

    doors = sorted(v.local(d) for d in kc.facts.instances(v.DOOR) if not kc.facts.has_type(d, v.GATE))
    return doors[0]


def _x100_over_zenoh(repeats: int) -> dict[str, Any]:
    """A point-to-point guidance and a delivery on the generated 100x map over Zenoh: warm, and
    right after a map change (a door state elsewhere; the planner fetches the delta and derives
    its model)."""
    from bench.bench_scaleout import solvable_mixed
    from services.knowledge import vocab as v

    kc = KnowledgeCore(resolve_site("x100").turtle, site_name="x100")
    robot = "kirobot1"
    db = kc.ondemand(robot)
    goal = max(p.name for p in db.places if p.is_leaf and not p.blocked and "Corridor" in p.classes
               and p.name.startswith("corridor1_"))
    delivery = next(r for rs in solvable_mixed(kc, [robot], per_robot=8).values() for r in rs
                    if r.task is TaskKind.DELIVERY)
    doors = sorted(v.local(d) for d in kc.facts.instances(v.DOOR) if not kc.facts.has_type(d, v.GATE))
    keys = Keys("bench100")
    ep = f"tcp/127.0.0.1:{free_port()}"
    out: dict[str, Any] = {}
    with open_session(ZenohSettings(listen=(ep,))) as svc, open_session(ZenohSettings(connect=(ep,))) as cli:
        handles = knowledge_setup(kc, keys)(svc, "k") + planner_setup(keys)(svc, "p")
        for key in (keys.plan, keys.update):
            wait_queryable(cli, key)
        for name, req, target in (("guidance", PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal=goal), 100),
                                  ("delivery", delivery, 20)):
            first = _bus_plan(cli, keys, req)
            warm, cold = [], []
            for _ in range(repeats):
                t0 = time.perf_counter()
                _bus_plan(cli, keys, req)
                warm.append((time.perf_counter() - t0) * 1e3)
            for i in range(repeats):
                upd = MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject=doors[i % len(doors)],
                                                   state=DoorState.OPEN if i % 2 else DoorState.CLOSED),))
                list(cli.get(keys.update, payload=encode(upd), timeout=10))
                time.sleep(0.05)  # let the MapChanged event reach the planner first
                t0 = time.perf_counter()
                _bus_plan(cli, keys, req)
                cold.append((time.perf_counter() - t0) * 1e3)
            p50 = round(_pct(warm, 0.5), 2)
            out[name] = {"places": len(db.places), "status": first.status.value, "behaviors_count": len(first.behaviors),
                         "bus_warm_p50_ms": p50, "bus_after_map_change_p50_ms": round(_pct(cold, 0.5), 2),
                         "target_ms": target, "met": p50 < target}
        for h in handles:
            h.undeclare()
    return out


def run(quick: bool = False) -> dict[str, Any]:
    repeats = 5 if quick else 21
    progress.total(2 if quick else 3)
    out = {}
    for site in ("paper", "skku"):
        progress.step(f"{site} scenarios")
        out[site] = _site_run(site, repeats, kairos=True)
    if not quick:
        progress.step("x100 over Zenoh")
        out["x100"] = _x100_over_zenoh(9)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    res = run(args.quick)
    for site, rows in res.items():
        print(f"\n{site}")
        for name, row in rows.items():
            print(f"  {name:<20} {json.dumps(row)}")


if __name__ == "__main__":
    main()
