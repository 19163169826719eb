"""Planner benchmark: our engine ("tosm") against Kairos and Fast Downward on growing sites.

    python -m bench.bench_planner [--quick]

Sites are `services.planner.synthetic.synthetic_db` of growing size (bench_scenarios adds the paper's
scenarios). For each site and task: planning time of each back-end (median of runs), plan
durations, the cost of expected waits (`PlanRequest.waits`, new at every plan) over the same
request without, and the ratios request(peer)/request(tosm) (the whole `plan` call on both sides:
query, problem, the back-end, validation) and duration(peer)/duration(tosm) for each peer
(tosm is optimal except large patrols, where its lower bound is reported). Kairos plans our
temporal PDDL and is skipped above `kairos_max_places` (its grounding grows fast); Fast Downward
(lama-first on the cost compilation, `services/planner/classical.py`) runs as a subprocess with
`fd_timeout`, only on the point-to-point tasks in quick mode, and is reported as unavailable when
the optional `up-fast-downward` is not installed.
"""

from __future__ import annotations

import argparse
import dataclasses
import random
import statistics
import time
from typing import Any

from bench import progress
from schemas.messages import OnDemandDatabase, PlanRequest, TaskKind
from services.planner.backends import get_backend
from services.planner.core import PlannerCore
from services.planner.errors import BackendUnavailable
from services.planner.synthetic import synthetic_db

__all__ = ["run", "report", "SIZES", "PEERS"]

PEERS = {"kairos": "kairos", "fast-downward": "fd"}  # back-end -> short name in the row's ratio keys

SIZES: dict[str, dict[str, Any]] = {
    "s50": {"floors": 2, "segments": 5, "grid": (3, 4)},
    "s150": {"floors": 3, "segments": 10, "grid": (6, 7)},
    "s1500": {"floors": 10, "segments": 36, "grid": (14, 14)},
    "s15000": {"floors": 20, "segments": 180, "grid": (40, 45)},
}


def _tasks(db: OnDemandDatabase, floors: int, segments: int, grid: tuple[int, int]) -> dict[str, PlanRequest]:
    r = db.robot
    far_room = f"room{floors}_{segments - 1}"
    cols, rows = grid
    road = f"road{cols - 1}_{rows - 1}"
    return {
        "p2p_floors": PlanRequest(robot=r, task=TaskKind.GUIDANCE, goal=far_room),
        "p2p_outdoor": PlanRequest(robot=r, task=TaskKind.GUIDANCE, goal=road),
        "delivery": PlanRequest(robot=r, task=TaskKind.DELIVERY, stuff="cup1", pickup=f"room1_{segments // 2}",
                                goal=road),
        "patrol_outdoor": PlanRequest(robot=r, task=TaskKind.PATROL, region="outdoor1", start="road0_0",
                                      return_home=True),
    }


def _fd_unavailable() -> str | None:
    try:
        get_backend("fast-downward")
    except BackendUnavailable as e:
        return e.message
    return None


def run(quick: bool = False, kairos_max_places: int = 400, fd_timeout: float | None = None) -> dict[str, Any]:
    sizes = ["s50", "s150"] if quick else list(SIZES)
    repeats = 3 if quick else 5
    fd_timeout = fd_timeout or (20.0 if quick else 60.0)
    fd_missing = _fd_unavailable()
    out: dict[str, Any] = {}
    progress.total(None)  # cases: every task of every size
    for size in sizes:
        params = SIZES[size]
        db = synthetic_db(**params, seed=7)
        n_places = sum(1 for p in db.places if p.is_leaf)

        def ondemand(_robot: str, _at: float | None, db: OnDemandDatabase = db) -> OnDemandDatabase:
            return db

        core = PlannerCore(ondemand=ondemand, clock=time.perf_counter, timeout=60.0)
        fd_core = PlannerCore(ondemand=ondemand, clock=time.perf_counter, timeout=fd_timeout)
        for name, req in _tasks(db, params["floors"], params["segments"], params["grid"]).items():
            if name == "patrol_outdoor" and size == "s15000":
                continue  # 1800-place tour: not a target of this benchmark
            progress.step(f"{size} {name}")
            row: dict[str, Any] = {"places": n_places}
            for be in ("tosm", "kairos", "fast-downward"):
                if be == "kairos" and n_places > kairos_max_places:
                    continue
                if be == "fast-downward" and (fd_missing or (quick and not name.startswith("p2p"))):
                    if fd_missing:
                        row[be] = {"status": "unavailable", "reason": fd_missing}
                    continue
                runs, whole, reply = [], [], None
                for _ in range(1 if be != "tosm" and not quick else repeats):
                    t0 = time.perf_counter()
                    reply = (fd_core if be == "fast-downward" else core).plan(
                        PlanRequest(**{**req.__dict__, "backend": be}))
                    whole.append((time.perf_counter() - t0) * 1e3)
                    runs.append(reply.timings_ms or {})
                assert reply is not None
                row[be] = {"status": reply.status.value, "duration_s": reply.duration,
                           "behaviors": len(reply.behaviors), "valid": reply.pddl_valid,
                           "lower_bound": reply.lower_bound,
                           **({"reason": reply.reason[:200]} if not reply.pddl_valid else {}),
                           "request_ms": round(statistics.median(whole), 3),
                           **{f"{k}_ms": round(statistics.median(t[k] for t in runs), 3) for k in runs[0]}}
            for be, short in PEERS.items():
                peer = row.get(be)
                if not peer or not peer.get("valid") or row["tosm"]["request_ms"] <= 0:
                    continue
                # whole request over whole request, the same problem: query, problem, the back-end's
                # whole run (a Fast Downward subprocess: translate and search), validation. The
                # back-ends' own search steps are not comparable: ours is `planning_ms`, theirs
                # includes parsing and grounding, so no ratio is made of them.
                row[f"request_ratio_{short}_over_tosm"] = round(peer["request_ms"] / row["tosm"]["request_ms"], 2)
                if row["tosm"]["duration_s"]:
                    row[f"duration_ratio_{short}_over_tosm"] = round(peer["duration_s"] / row["tosm"]["duration_s"], 4)
            out[f"{size}/{name}"] = row
        # the first plan after a map change: one place blocked or cleared, a new database revision
        # (the planner derives the model, statics and graph of the new revision from the last one)
        holder = {"db": db}

        def held(_robot: str, _assigned_at: float | None,
                 holder: dict[str, OnDemandDatabase] = holder) -> OnDemandDatabase:
            return holder["db"]

        moving = PlannerCore(ondemand=held, clock=time.perf_counter)
        rng = random.Random(3)
        for name, req in _tasks(db, params["floors"], params["segments"], params["grid"]).items():
            if not name.startswith("p2p"):
                continue
            moving.plan(req)
            after = []
            for _ in range(3 if quick else 7):
                places = list(holder["db"].places)
                i = rng.choice([j for j, p in enumerate(places) if p.is_leaf])
                places[i] = dataclasses.replace(places[i], blocked=not places[i].blocked)
                holder["db"] = dataclasses.replace(holder["db"], places=tuple(places),
                                                   revision=holder["db"].revision + 1)
                t0 = time.perf_counter()
                moving.plan(req)
                after.append((time.perf_counter() - t0) * 1e3)
            out[f"{size}/{name}"]["tosm"]["after_map_change_ms"] = round(statistics.median(after), 2)
            # expected waits at the elevators, new ones every plan (as the dispatcher asks): the model
            # is reused, the weighted graph derived around the cars; against the same plan without
            cars = [p.name for p in db.places if p.is_leaf and any("Elevator" in c for c in p.classes)]

            def unchanged(_robot: str, _assigned_at: float | None, db: OnDemandDatabase = db) -> OnDemandDatabase:
                return db

            still = PlannerCore(ondemand=unchanged, clock=time.perf_counter)
            still.plan(req)
            plain, waited = [], []
            for _ in range(3 if quick else 7):
                t0 = time.perf_counter()
                still.plan(req)
                plain.append((time.perf_counter() - t0) * 1e3)
                waits = tuple((c, float(rng.randint(1, 120))) for c in cars)
                t0 = time.perf_counter()
                still.plan(dataclasses.replace(req, waits=waits))
                waited.append((time.perf_counter() - t0) * 1e3)
            t = out[f"{size}/{name}"]["tosm"]
            t["plain_ms"], t["new_waits_ms"] = round(statistics.median(plain), 2), round(statistics.median(waited), 2)
            t["new_waits_over_plain"] = round(t["new_waits_ms"] / max(t["plain_ms"], 1e-6), 2)
    return out


def report(res: dict[str, Any]) -> str:
    lines = []
    for key, row in res.items():
        t = row["tosm"]
        line = (f"{key:28s} {row['places']:6d} places  tosm request {t['request_ms']:9.2f} ms (search "
                f"{t['planning_ms']:8.2f}, problem {t['problem_ms']:8.2f}, valid {t['validation_ms']:7.2f}) "
                f"{t['duration_s']:9.1f} s {t['status']}")
        if "after_map_change_ms" in t:
            line += f"; whole request after a map change {t['after_map_change_ms']:.1f} ms"
        if "new_waits_ms" in t:
            line += (f"; with new elevator waits {t['new_waits_ms']:.1f} ms (x{t['new_waits_over_plain']} the same "
                     f"request without, {t['plain_ms']:.1f} ms)")
        for be, short in PEERS.items():
            p = row.get(be)
            if not p or p["status"] == "unavailable":
                continue
            if not p["valid"]:
                line += f" | {short} {p['status']}: {p.get('reason', '')[:60]}"
                continue
            line += (f" | {short} request {p['request_ms']:9.2f} ms (its whole run {p['planning_ms']:9.2f}) "
                     f"{p['duration_s']:9.1f} s x{row.get(f'request_ratio_{short}_over_tosm', float('nan'))} "
                     "request time, "
                     f"x{row.get(f'duration_ratio_{short}_over_tosm', float('nan'))} duration")
        lines.append(line)
    missing = next((r["fast-downward"]["reason"] for r in res.values()
                    if r.get("fast-downward", {}).get("status") == "unavailable"), None)
    if missing:
        lines.append(f"fast-downward not measured: {missing}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    print(report(run(quick=ap.parse_args().quick)))


if __name__ == "__main__":
    main()
