"""Planner benchmark: our engine ("tosm") against Kairos on the same PDDL, on growing sites.

    python -m bench.bench_planner [--quick]

Sites are `services.planner.synthetic.synthetic_db` of growing size (the lead adds the paper's
scenarios). For each site and task: planning time of each back-end (median of runs), plan
durations, and the ratios time(kairos)/time(tosm) and duration(kairos)/duration(tosm).
Kairos is skipped above `kairos_max_places` (its grounding grows fast).
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

from schemas.messages import OnDemandDatabase, PlanRequest, TaskKind
from services.planner.core import PlannerCore
from services.planner.synthetic import synthetic_db

__all__ = ["run", "SIZES"]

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


def run(quick: bool = False, kairos_max_places: int = 400) -> dict[str, Any]:
    sizes = ["s50", "s150"] if quick else list(SIZES)
    repeats = 3 if quick else 5
    out: dict[str, Any] = {}
    for size in sizes:
        params = SIZES[size]
        db = synthetic_db(**params, seed=7)
        n_places = sum(1 for p in db.places if p.is_leaf)
        core = PlannerCore(ondemand=lambda r, a, db=db: db, clock=time.perf_counter, timeout=60.0)
        for name, req in _tasks(db, params["floors"], params["segments"], params["grid"]).items():
            if name == "patrol_outdoor" and size == "s15000":
                continue  # 1800-place tour: not a target of this benchmark
            row: dict[str, Any] = {"places": n_places}
            for be in ("tosm", "kairos"):
                if be == "kairos" and n_places > kairos_max_places:
                    continue
                runs, reply = [], None
                for _ in range(1 if be == "kairos" and not quick else repeats):
                    reply = core.plan(PlanRequest(**{**req.__dict__, "backend": be}))
                    runs.append(reply.timings_ms or {})
                assert reply is not None
                row[be] = {"status": reply.status.value, "duration_s": reply.duration,
                           "behaviors": len(reply.behaviors), "valid": reply.pddl_valid,
                           "lower_bound": reply.lower_bound,
                           **{f"{k}_ms": round(statistics.median(t[k] for t in runs), 3) for k in runs[0]}}
            if "kairos" in row and row["tosm"]["planning_ms"] > 0:
                row["time_ratio_kairos_over_tosm"] = round(row["kairos"]["planning_ms"] / row["tosm"]["planning_ms"], 2)
                if row["tosm"]["duration_s"]:
                    row["duration_ratio_kairos_over_tosm"] = round(
                        row["kairos"]["duration_s"] / row["tosm"]["duration_s"], 4)
            out[f"{size}/{name}"] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    res = run(quick=ap.parse_args().quick)
    for key, row in res.items():
        t = row["tosm"]
        k = row.get("kairos")
        line = (f"{key:28s} {row['places']:6d} places  tosm {t['planning_ms']:9.2f} ms (problem {t['problem_ms']:8.2f}, "
                f"valid {t['validation_ms']:7.2f}) {t['duration_s']:9.1f} s {t['status']}")
        if k:
            line += (f" | kairos {k['planning_ms']:9.2f} ms {k['duration_s']:9.1f} s "
                     f"x{row.get('time_ratio_kairos_over_tosm', float('nan'))} time, "
                     f"x{row.get('duration_ratio_kairos_over_tosm', float('nan'))} duration")
        print(line)


if __name__ == "__main__":
    main()
