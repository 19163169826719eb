"""A tiny campus run through separate processes (router, knowledge primary and replica, two planners,
the dispatcher, two gateways): every feasible task done, no reservation violation, every process
stopped cleanly, the plan latency and every process's memory reported."""

from __future__ import annotations

from bench.campus_run import CampusConfig, run_campus


def test_tiny_campus_run_finishes_every_feasible_task() -> None:
    r = run_campus(CampusConfig(site="paper", robots=6, sim_s=400.0, interval=300.0, speedup=20.0,
                                start_timeout=180.0, finish_timeout=300.0))
    assert r.submitted > 0 and len(r.kinds) >= 2
    assert r.unfinished == [] and r.failed == []
    assert r.succeeded == r.submitted - r.refused > 0
    assert r.violations == 0 and r.simulator_refusals == 0
    assert r.plan_latency["plans"] > 0 and 0 < r.plan_latency["round_trip_p50_ms"] <= r.plan_latency["round_trip_p99_ms"]
    # every submission was placed in rounds, its plans made between them (outside the dispatcher's lock)
    lat = r.plan_latency
    assert lat["submits"] == r.submitted and lat["rounds"] > lat["submits"] and lat["round_plans"] > 0
    procs = {"router", "knowledge", "replica1", "planner1", "planner2", "dispatcher", "gateway1", "gateway2"}
    assert procs <= set(r.memory_mb) and all(r.memory_mb[p]["peak_mb"] > 0 for p in procs)
    assert r.memory_mb["knowledge"].get("children", 0) >= 1  # its SPARQL readers are counted
    assert procs <= set(r.cpu_s) and all(r.cpu_s[p] > 0 for p in procs if p != "router")
    assert r.exit_codes == dict.fromkeys(procs, 0)
    (rep,) = r.replica_status.values()  # the replica followed the primary's deltas to its revision
    assert rep["revision"] >= rep["primary_revision"] - 3 > -3 and rep["applied"] > 0 and rep["catch_ups"] == 0, rep
    assert rep["served"] >= 1  # the dispatcher read the robots' databases for its bounds there (--read-replicas)
    assert r.makespan_s > 0 and abs(sum(r.shares.values()) - 1.0) < 0.01
