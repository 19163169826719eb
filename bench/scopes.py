"""What each ratio of the report compares: both sides' scope, for the table at the top of REPORT.md.

A ratio is only made of like things (whole request against whole request, one step against the
same step, the same query and rows); where the scopes differ anyway (a published figure from
another machine), the row says so.
"""

from __future__ import annotations

__all__ = ["RATIO_SCOPES", "scope_table"]

#: (ratio key, benchmark, our side, their side)
RATIO_SCOPES: tuple[tuple[str, str, str, str], ...] = (
    ("paper_over_ours_from_nothing", "bench_knowledge",
     "a robot's on-demand database built with no cached records, in process", "the paper's 122 ms per on-demand query"),
    ("paper_over_ours_after_update_warm", "bench_knowledge",
     "the same database after an update elsewhere: warm caches, only touched members re-read",
     "the paper's 122 ms per on-demand query"),
    ("paper_over_ours_sparql_bundle", "bench_knowledge",
     "the on-demand knowledge as five SPARQL queries on our store, in process", "the paper's 122 ms per query"),
    ("rdflib_over_ours", "bench_knowledge", "the five SPARQL queries on Oxigraph, in process",
     "the same queries and rows on rdflib, same process"),
    ("gc_pauses", "bench_knowledge", "update / on-demand p90, p99 and the collector's longest pause with gcpolicy",
     "the same rounds with Python's default collector, same process"),
    ("materialise vs Pellet", "bench_reasoning", "parse + materialise, in process",
     "Pellet in a child process (JVM start, load, reason), same machine"),
    ("materialise vs the paper", "bench_reasoning", "materialise from parsed triples, in process",
     "the paper's published 1346 ms (another machine)"),
    ("sparql_pages_over_snapshot", "bench_replicas",
     "a replica's copy of the primary's T-box and asserted graphs from <ns>/knowledge/snapshot's pages, in process",
     "the same graphs and triples in ordered SPARQL CONSTRUCT pages (the copy before it), same process"),
    ("wait_max_anew_over_kept / wait_p90_anew_over_kept", "bench_fleet",
     "the reservation table's waits at one saturated elevator, a timed-out robot's re-ask keeping its place (rule 3)",
     "the same seeded arrivals with the re-ask queued anew, same run, same table code otherwise"),
    ("fixpoint closure_equal", "bench_reasoning", "the engine's closure (asserted + inferred individual facts)",
     "a naive SPARQL fixpoint of the ontology's axioms and rules in Oxigraph, same site"),
    ("leaf_move.ratio_over_paper", "bench_reasoning", "the leaf-place move at 10x/100x", "the same move at 1x"),
    ("request_ratio_<peer>_over_tosm", "bench_planner", "our whole plan call (query, problem, search, validation)",
     "the same call with the peer back-end (its whole run: a Fast Downward subprocess, Kairos in process)"),
    ("kairos_request_over_tosm_request", "bench_scenarios", "our whole plan call in process, warm",
     "the same call with Kairos, in process"),
    ("paper_over_bus_warm / _after_change", "bench_scenarios",
     "our whole request over Zenoh (client, planner, knowledge), warm / right after a map change",
     "the paper's whole task (Figure 9)"),
    ("throughput_over_one_robot", "bench_load", "N clients (request chains) of one process, guidance only (refusals counted)",
     "one client, same run"),
    ("kairos_request_over_tosm_after_change", "bench_patrol",
     "our whole plan call in process right after a map change elsewhere (new revision, the tour kept by its costs)",
     "the same patrol with Kairos, in process"),
    ("kairos_tour_over_tosm", "bench_patrol", "our patrol's duration", "Kairos' plan's duration, same request"),
    ("solver_previous_over_new / heuristic_ / bound_previous_over_new", "bench_patrol",
     "our tour solver (its heuristic, its bound) on the planner's 40 patrol matrices, in process",
     "the solver before its fast path (bench/tsp_previous.py), same matrices and seed, same run"),
    ("new_tour_p50_previous_over_new", "bench_patrol",
     "new patrols (a tour solved from nothing, its legs from the graph's kept shortest-path trees) over Zenoh, whole request",
     "the same requests with the previous solver in the planner, fresh services, same run"),
    ("warm_over_bus_floor / after_change_over_bus_floor", "bench_patrol",
     "our whole patrol request over Zenoh, warm / right after a map change elsewhere",
     "a round trip to an empty queryable on the same sessions"),
    ("shared_key / by_robot_key / mixed_by_robot_key _two_over_one", "bench_scaleout",
     "plans per second of 2 planner replicas, each pinned to a core, paper site with 16 robots, the clients in one "
     "process on the same 2 cores (client-bound: plans of 0.5-3 ms)", "1 replica, same clients, requests and site, same run"),
    ("x10_fleet_by_robot_key_two_over_one", "bench_scaleout",
     "plans per second of 2 pinned planner replicas, 10x site with 64 robots each asking its own solvable mixed tasks "
     "on plan/<robot>, one at a time (the planners' heaviest requests here; the clients and the knowledge service "
     "share the two cores); the median of the rounds' ratios", "1 replica, same robots, requests and site, in the same round"),
    ("x10_mixed_by_robot_key_two_over_one", "bench_scaleout",
     "the same with 16 clients that each ask for any robot (capped by the busier replica's share of the robots)",
     "1 replica, same clients, requests and site, same run"),
    ("low_load / x10_low_load _p50_ms / _p99_ms _two_over_one", "bench_scaleout",
     "latency of one client alone with 2 replicas", "the same with 1 replica, same run"),
)


def scope_table() -> list[str]:
    lines = ["## What each ratio compares", "", "| ratio | benchmark | our side | their side |", "|---|---|---|---|"]
    lines += [f"| `{k}` | {b} | {ours} | {theirs} |" for k, b, ours, theirs in RATIO_SCOPES]
    lines += ["", "Figure 9's in-process query column is a cache hit (warm); the database from nothing is beside it.", ""]
    return lines
