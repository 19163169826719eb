"""The campus run: a fleet of simulated robots of mixed kinds, every service its own process, with
planner and knowledge replicas, tasks arriving as a stream (`campus_run.run_campus`).

    python -m bench.bench_campus [--quick] [--json] [--widths 1,8]

Full: 100 robots on the generated 10x site, then 20 on the 100x site, each robot receiving its own
stream of tasks, one every 5 simulated minutes on average (about 1200 and 240 in the hour), each
task at places that robot reaches from its start within 150 simulated seconds at its own speed
(`campus_tasks`: the planner's route costs), all four kinds, submitted without a robot (the
dispatcher chooses); tasks arrive for a simulated hour and the run goes to the end of the last
feasible task (or `finish_timeout` wall seconds after the last submit, listing what is
unfinished); the 10x case at x5 (a task every 0.6 wall seconds), the 100x case at x10. The
dispatcher plans a task's candidate robots 8 at a time, outside the lock robot events wait on
(`services/dispatcher/handlers.py`); the report says how many rounds that took, how many plans
went stale in between, and how far the submits fell behind their arrival times.
Quick (CI): 20 robots on the 10x site, tasks arriving for 5 simulated minutes, at x60. Each run
must end with every feasible task done and no reservation violation (the report's first words say
whether it did); it gives the plan latency as the dispatcher saw it (the round trip to the planner
replicas, and the planners' own time), how far the submits fell behind the arrival times (the
machine not keeping up with the speed-up), where the robots' time went, and the peak memory of
every process. `--widths 1,8` runs each case once
per dispatcher plan width (plans of a task in flight at once) and prints the submit round trip of
each against the first.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from typing import Any

from .campus_run import CampusConfig, run_campus

__all__ = ["run", "report", "CASES"]

CASES = {
    "quick": [CampusConfig(site="x10", robots=20, sim_s=300.0, interval=600.0, speedup=60.0, tick=10.0)],
    "full": [CampusConfig(site="x10", robots=100, sim_s=3600.0, interval=300.0, speedup=5.0, finish_timeout=3600.0),
             CampusConfig(site="x100", robots=20, sim_s=3600.0, interval=300.0, speedup=10.0, start_timeout=900.0)],
}


def run(quick: bool = False, widths: tuple[int, ...] = ()) -> dict[str, Any]:
    cases = CASES["quick" if quick else "full"]
    if widths:
        cases = [dataclasses.replace(c, plan_width=w) for c in cases for w in widths]
    return {"runs": [dataclasses.asdict(run_campus(c)) for c in cases]}


def _line(r: dict[str, Any]) -> str:
    c = r["config"]
    lat = r["plan_latency"]
    mem = ", ".join(f"{n} {m['peak_mb']:g}" + (f" (+{m['children']} children {m['children_peak_mb']:g})"
                                                 if m.get("children") else "")
                    for n, m in r["memory_mb"].items())
    # every task of the stream is feasible by construction (its robot reaches its places): a refusal misses too
    done = not r["unfinished"] and not r["failed"] and not r["violations"] and not r["refused"]
    # the stream arrived at its rate: no submit later than a tenth of a robot's interval (simulated)
    late_sim_s = float(r["submit_lag_s"].get("max", 0.0)) * c["speedup"]
    on_time = late_sim_s <= c["interval"] / 10
    return (
        f"[{'met' if done else 'MISSED'}: every task done, none refused] "
        f"[{'met' if on_time else 'MISSED'}: the stream on time, the latest submit {late_sim_s:g} sim s behind "
        f"(at most {c['interval'] / 10:g})] "
        f"{c['site']}, {c['robots']} robots {r['kinds']}, a task per robot every {c['interval'] / 60:g} sim min for "
        f"{c['sim_s'] / 60:g} sim min at x{c['speedup']:g} to places within {c.get('reach_s', 0):g} sim s of its start "
        f"(near places per robot {r.get('near_places')}; tasks {r.get('task_kinds')}), {c['planners']} planners, {c['replicas']} knowledge "
        f"replica(s), dispatcher plan width {c.get('plan_width', 1)}, {c['gateways']} gateways: {r['submitted']} "
        f"submitted, {r['refused']} refused "
        f"{r['refusal_reasons']}, {r['succeeded']} succeeded, {len(r['failed'])} failed {r['failed'][:3]}, "
        f"{len(r['unfinished'])} unfinished; makespan {r['makespan_s']:g} sim s ({r['per_sim_hour']:g} tasks per sim "
        f"hour); plan latency (dispatcher, round trip over the bus) p50 {lat.get('round_trip_p50_ms')} ms, p99 "
        f"{lat.get('round_trip_p99_ms')} ms, max {lat.get('round_trip_max_ms')} ms over {lat.get('plans')} plans "
        f"({lat.get('failed')} failed); the planners' own time p50 {lat.get('planner_p50_ms')} ms, p99 "
        f"{lat.get('planner_p99_ms')} ms; submit round trip (ms) {r['submit_ms']}, {lat.get('rounds')} rounds over "
        f"{lat.get('submits')} submits ({lat.get('round_plans')} plans made between rounds, {lat.get('stale_plans')} "
        f"found stale, {lat.get('planned_under_lock')} placed planning under the lock); submits behind their arrival "
        f"times (wall s) {r['submit_lag_s']}; reservation violations {r['violations']}, simulator refusals "
        f"{r['simulator_refusals']}, {r['reservations']} reservations ({r['timeouts']} timed out"
        f"{', by place ' + str(r['timeouts_by_place']) if r.get('timeouts_by_place') else ''}; sim s each grant waited "
        f"{r.get('grant_wait_s')}, each hold lasted {r.get('hold_s')}, held longest {r.get('held_longest')}); robot time "
        f"{r['shares']}, while tasks arrived {r['window_shares']}, by kind {r['shares_by_kind']}; longest task "
        f"{r['longest_task']}; run time over plan {r['run_over_plan']}; peak RSS (MB) {mem}; CPU s per process {r.get('cpu_s')}; knowledge replicas at the end {r.get('replica_status')}; start {r['start_wall_s']:g} s, planners warmed in {r['warm_s']:g} s, run {r['run_wall_s']:g} s wall; "
        f"load {r['load'][0]:.1f} -> {r['load'][1]:.1f}; exit codes {r['exit_codes']}")


def _widths(runs: list[dict[str, Any]]) -> list[str]:
    """The submit round trip of each plan width against the first, per case (same site and fleet)."""
    out: list[str] = []
    by_case: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in runs:
        by_case.setdefault((r["config"]["site"], r["config"]["robots"]), []).append(r)
    for (site, robots), rs in by_case.items():
        base = rs[0]
        if len(rs) < 2 or not base["submit_ms"]:
            continue
        parts = [f"width {r['config']['plan_width']}: p50 {r['submit_ms'].get('p50')} ms, p99 {r['submit_ms'].get('p99')} "
                 f"ms, {r['plan_latency'].get('plans')} plans (load {r['load'][0]:.1f} -> {r['load'][1]:.1f})"
                 + (f", x{base['submit_ms']['p50'] / r['submit_ms']['p50']:.2f} faster at p50"
                    if r is not base and r["submit_ms"].get("p50") else "") for r in rs]
        out.append(f"{site}, {robots} robots, submit round trip by plan width: " + "; ".join(parts))
    return out


def report(res: dict[str, Any]) -> str:
    return "\n".join([_line(r) for r in res["runs"]] + _widths(res["runs"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true", help="print the raw figures")
    ap.add_argument("--widths", default="", help="comma-separated plan widths: each case once per width")
    a = ap.parse_args()
    res = run(a.quick, tuple(int(w) for w in a.widths.split(",") if w))
    print(json.dumps(res, indent=2, default=str) if a.json else report(res))


if __name__ == "__main__":
    main()
