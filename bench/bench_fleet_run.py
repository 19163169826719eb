"""Fleet runs through the bus: throughput, waits for shared places, and what reservations prevent.

    python -m bench.bench_fleet_run [--quick]

Each run (`fleet_run.run_fleet`) submits seeded tasks of all four kinds without robots and runs
them to the end on one simulated world: tasks per simulated hour against a bound (the makespan
if no robot ever waited or stood idle: the plans the robots ran, summed over the robots, and never
less than the longest one; and, tighter, the same within each group of robots able to do the
tasks, `fleet_time.capable_bound`: on the paper site a third of the tasks only the three nrlab04
robots can do), where the robots' time went (executing, waiting for a reservation, idle with
work queued, idle with an empty queue; overall and for the robot busy longest), the mean wait per shared place, the simulator's refusals (must be 0), unexplained waits
(must be 0) and unfinished tasks (a deadlock would leave some: must be 0). The same run with
reservations off (the simulator counting instead of refusing) is the baseline: its count of
two robots at once in a car, a narrow doorway or a single-robot place is what the reservations
prevent, and its throughput what they cost.

Quick: 12 robots and 60 tasks on the paper site, with and without reservations. Full adds the
paper run with a robot killed mid-run, and 40 robots with 200 tasks on the generated 10x site.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from .fleet_run import FleetRun, run_fleet

__all__ = ["run", "report"]


def _row(r: FleetRun) -> dict[str, Any]:
    return {"site": r.site, "robots": r.robots, "tasks": r.tasks, "reservations": r.reservations,
            "refused": r.refused, "succeeded": r.succeeded, "failed": len(r.failed), "unfinished": r.unfinished,
            "failures": r.failed[:5], "makespan_s": r.makespan, "bound_s": round(r.bound, 1),
            "tasks_per_sim_hour": r.per_hour, "bound_tasks_per_sim_hour": r.bound_per_hour,
            "capable_bound_s": r.capable_bound, "capable_bound_tasks_per_sim_hour": r.capable_bound_per_hour,
            "time_shares": r.shares, "critical_robot": r.critical, "critical_shares": r.critical_shares,
            "mean_wait_s": r.mean_waits(), "waits": sum(len(v) for v in r.waits.values()),
            "unexplained_waits": r.unexplained_waits, "timeouts": r.timeouts, "refusals": r.refusals, "violations": r.violations,
            "killed": r.killed, "moved": r.moved, "busy_share": r.busy_share, "sim_kept_up": r.kept_up, "wall_s": r.wall_s}


def run(quick: bool = False, *, seed: int = 1) -> dict[str, Any]:
    speed = 120.0
    runs = [run_fleet("paper", robots=12, tasks=60, seed=seed, speedup=speed),
            run_fleet("paper", robots=12, tasks=60, seed=seed, speedup=speed, reservations=False)]
    if not quick:
        runs.append(run_fleet("paper", robots=12, tasks=60, seed=seed, speedup=speed, kill="kirobot1_c2"))
        runs.append(run_fleet("x10", robots=40, tasks=200, seed=seed, speedup=100.0, tick=4.0, timeout=3600.0))
    return {"runs": [_row(r) for r in runs]}


def report(res: dict[str, Any]) -> str:
    lines = []
    for r in res["runs"]:
        mode = "reservations" if r["reservations"] else "reservations OFF (simulator counting)"
        kill = f", {r['killed']} killed ({r['moved']} task moves)" if r["killed"] else ""
        busiest = sorted(r["mean_wait_s"].items(), key=lambda kv: -kv[1])[:4]
        lines.append(
            f"{r['site']}, {r['robots']} robots, {r['tasks']} tasks, {mode}{kill}: {r['succeeded']} succeeded, "
            f"{r['failed']} failed, {r['unfinished']} unfinished, {r['refused']} refused; "
            f"{r['tasks_per_sim_hour']} tasks per simulated hour (bound {r['bound_tasks_per_sim_hour']}: "
            f"x{round(r['tasks_per_sim_hour'] / max(r['bound_tasks_per_sim_hour'], 1e-9), 2)} of it; bound "
            f"{r['capable_bound_tasks_per_sim_hour']} within the robots able to do each task: "
            f"x{round(r['tasks_per_sim_hour'] / max(r['capable_bound_tasks_per_sim_hour'], 1e-9), 2)} of it); "
            f"robot time {r['time_shares']}, of {r['critical_robot']} (the longest busy) {r['critical_shares']}; "
            f"{r['waits']} reservations, mean wait (s) of the busiest {dict(busiest)}; unexplained waits "
            f"{r['unexplained_waits']}; {r['timeouts']} timed out; refusals {r['refusals']}; two robots at once {r['violations']}; robots busy "
            f"{r['busy_share']} of the time; simulation kept up x{r['sim_kept_up']} with the dispatcher's clock; "
            f"{r['wall_s']} s wall")
    on = [r for r in res["runs"] if r["reservations"] and not r["killed"]]
    off = [r for r in res["runs"] if not r["reservations"]]
    if on and off:
        lines.append(f"reservations prevent {off[0]['violations']} times two robots in one shared place "
                     f"(0 with them), at x{round(on[0]['tasks_per_sim_hour'] / max(off[0]['tasks_per_sim_hour'], 1e-9), 2)}"
                     " the throughput without them")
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
