"""Knowledge service: the on-demand database, SPARQL, and map updates, against rdflib and the paper.

    python -m bench.bench_knowledge [--quick]

Per site size (the paper's map, generated 10x and 100x maps):
- `ondemand_cold_ms`: the robot's on-demand database built from scratch (no cached records);
- `ondemand_cold_previous_ms`: the same with the builder as it was before its fast path
  (`ondemand_previous.py`), in the same run;
- `ondemand_new_robot_ms`: a robot never asked (no scope or database of its own), with the place
  and object records the other robots' databases made kept, as a running service keeps them;
- `ondemand_encode_cpu_ms`, `ondemand_decode_cpu_ms`: CPU time of the codec on that database (what a
  fetch over Zenoh adds to the build); `ondemand_encode_kept_rows_cpu_ms`: its encoding when its
  records' rows were packed before (the service's `RowCache`: records shared with other robots);
- `ondemand_ms`: after a map update touching another part of the map (what a planner sees; the
  robot's kept database re-reads what the update touched: warm caches, not a build);
- `sparql_bundle_ms`: the paper's way — the on-demand knowledge as five SPARQL queries
  (working leaf places with geometry, connections, containment, untraversable places, objects) on
  our store (Oxigraph), and the same queries on rdflib (`rdflib_bundle_ms`) over the same triples;
- `update_ms`: one typed map update end to end (validate, reason, commit to the store);
- `gc_pauses`: the collector's longest pause and the update / on-demand p90 and p99 in one
  process (no bus), with Python's default collector and with the service's `gcpolicy`;
- `start`: the knowledge service started as a process on a store it wrote before (x10 in quick
  mode, x100 in full): seconds to live, to its first SPARQL answer and first on-demand database,
  and its RSS, against issue 18's targets (3 s, 500 MB; `knowledge_start.py`); beside it, the
  new robot's database at the largest size against its 200 ms target, in process and over Zenoh,
  and the first database with nothing cached;
- `new_robot_over_zenoh`: every robot's whole database asked of a knowledge service process started
  from its store, from the ask to the decoded database in the asker, cold (its first) and warm,
  with the service's build and encode beside it (x10 in quick mode, x100 in full;
  `knowledge_newdb.py`), against issue 18's 200 ms;
- `over_zenoh`: map updates and on-demand fetches through a knowledge service process started
  from its store (x10 in quick mode, x100 in full), with the bus floor of the same run and the
  service's collector pauses, against issue 18's targets (p99 < 50 ms, no pause > 20 ms;
  `knowledge_bus.py`); the first update after the start (it builds the reasoner) is reported on
  its own, outside the stream's percentiles;
against the paper's 122–348 ms per on-demand query (section 5.3) on its 1x map, one ratio per
scope of ours (from nothing, after an update with warm caches, the SPARQL bundle). All in one
process, no bus.
"""

from __future__ import annotations

import argparse
import gc
import json
import statistics
import time
from typing import Any

from bench import ondemand_previous as previous
from bench import progress
from bench.knowledge_bus import measure_bus
from bench.knowledge_bus import report as bus_report
from bench.knowledge_newdb import measure_newdb
from bench.knowledge_newdb import report as newdb_report
from bench.knowledge_start import measure_start
from bench.knowledge_start import report as start_report
from schemas import ChangeKind, DoorState, MapChange, MapUpdate, OnDemandDatabase, decode, encode
from schemas.codec import RowCache
from services.knowledge import gcpolicy
from services.knowledge import vocab as v
from services.knowledge.core import KnowledgeCore
from services.knowledge.ondemand import InfoCache, build_ondemand
from services.knowledge.sites import resolve_site

__all__ = ["run", "BUNDLE"]

COLD_TARGET_MS = 200.0  # issue 18: a new robot's database from nothing at the 100x site

P = "PREFIX tosm: <https://w3id.org/tosmnav/tosm#>\nPREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>\n"
BUNDLE = (
    P + """SELECT ?lp ?x ?y ?es ?st ?et WHERE { tosm:%(r)s tosm:canWorkingAt ?lp . ?lp tosm:isLeafPlace true .
        OPTIONAL { ?lp tosm:positionX ?x } OPTIONAL { ?lp tosm:positionY ?y } OPTIONAL { ?lp tosm:entranceSize ?es }
        OPTIONAL { ?lp tosm:availableStartTime ?st } OPTIONAL { ?lp tosm:availableEndTime ?et } }""",
    P + """SELECT ?a ?b WHERE { tosm:%(r)s tosm:canWorkingAt ?a . tosm:%(r)s tosm:canWorkingAt ?b .
        ?a tosm:isConnectedTo ?b }""",
    P + """SELECT ?a ?b WHERE { tosm:%(r)s tosm:canWorkingAt ?a . ?a tosm:isInsideOf ?b }""",
    P + """SELECT ?p WHERE { tosm:%(r)s tosm:canNotGoThrough ?p }""",
    P + """SELECT ?o ?c ?p WHERE { tosm:%(r)s tosm:canWorkingAt ?p . ?o tosm:isInsideOf ?p ; a ?c .
        ?c rdfs:subClassOf* tosm:Object }""",
)


def _median_ms(f: Any, n: int) -> float:
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        ts.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(ts)


def _cpu_ms(f: Any, n: int) -> float:
    """Median CPU time of the calling thread (a shared machine's other work does not count)."""
    ts = []
    for _ in range(n):
        t0 = time.thread_time()
        f()
        ts.append((time.thread_time() - t0) * 1e3)
    return round(statistics.median(ts), 1)


def _rdflib_graph(core: KnowledgeCore) -> Any:
    import rdflib

    g = rdflib.Graph()
    for s, p, o in (*core.triples_of(v.G_TBOX), *core.asserted(), *core.inferred()):
        obj = rdflib.Literal(o.lexical, datatype=rdflib.URIRef(o.datatype)) if not isinstance(o, str) else (
            rdflib.BNode(o[2:]) if o.startswith("_:") else rdflib.URIRef(o))
        subj = rdflib.BNode(s[2:]) if s.startswith("_:") else rdflib.URIRef(s)
        g.add((subj, rdflib.URIRef(p), obj))
    return g


def measure(site: str, *, repeats: int, rdflib_too: bool) -> dict[str, Any]:
    t0 = time.perf_counter()
    core = KnowledgeCore(resolve_site(site).turtle, site_name=site)
    row: dict[str, Any] = {"load_s": round(time.perf_counter() - t0, 2), "inferred": len(core.inferred()),
                           "asserted": len(core.asserted())}
    robot = "nrlab04_1"
    n = max(3, repeats // 3)
    row["ondemand_cold_ms"] = round(_median_ms(lambda: build_ondemand(core.facts, robot, core.revision,
                                                                      InfoCache(), core.rule_of), n), 3)
    row["ondemand_cold_previous_ms"] = round(_median_ms(lambda: previous.build_ondemand(
        core.facts, robot, core.revision, previous.InfoCache(), core.rule_of), n), 3)
    row["ondemand_cold_previous_over_now"] = round(row["ondemand_cold_previous_ms"] / row["ondemand_cold_ms"], 2)
    others = InfoCache()  # the records the other robots' databases made, as a running service holds them
    for r in core.robots():
        if r != robot:
            build_ondemand(core.facts, r, core.revision, others, core.rule_of)
    copies = [others.shared() for _ in range(2 * n)]  # made outside the timing

    def new_robot() -> None:
        build_ondemand(core.facts, robot, core.revision, copies.pop(), core.rule_of)

    row["ondemand_new_robot_ms"] = round(_median_ms(new_robot, n), 3)
    row["ondemand_new_robot_cpu_ms"] = _cpu_ms(new_robot, n)
    db = build_ondemand(core.facts, robot, core.revision, InfoCache(), core.rule_of)
    wire = encode(db)  # what a fetch over Zenoh adds to the build: the service encodes, the planner decodes
    row["ondemand_bytes"] = len(wire)
    row["ondemand_encode_cpu_ms"] = _cpu_ms(lambda: encode(db), n)
    row["ondemand_decode_cpu_ms"] = _cpu_ms(lambda: decode(wire, OnDemandDatabase), n)
    rows = RowCache()
    encode(db, rows)
    row["ondemand_encode_kept_rows_cpu_ms"] = _cpu_ms(lambda: encode(db, rows), n)
    row["ondemand_cold_cpu_ms"] = _cpu_ms(lambda: build_ondemand(core.facts, robot, core.revision, InfoCache(),
                                                                 core.rule_of), n)
    doors = sorted(d for d in core.facts.instances(v.DOOR) if not core.facts.has_type(d, v.GATE))
    state = [DoorState.OPEN]

    def touch_and_query() -> None:
        state[0] = DoorState.CLOSED if state[0] is DoorState.OPEN else DoorState.OPEN
        core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject=v.local(doors[0]),
                                                state=state[0]),)))
        t = time.perf_counter()
        core.ondemand(robot)
        times.append((time.perf_counter() - t) * 1e3)

    times: list[float] = []
    upd = _median_ms(touch_and_query, repeats)
    row["ondemand_ms"] = round(statistics.median(times), 3)
    row["update_plus_ondemand_ms"] = round(upd, 3)
    row["update_ms"] = round(upd - row["ondemand_ms"], 3)
    queries = [q % {"r": robot} for q in BUNDLE]
    row["sparql_bundle_ms"] = round(_median_ms(lambda: [core.query(q) for q in queries], repeats), 2)
    if rdflib_too:
        g = _rdflib_graph(core)
        n = 1 if row["inferred"] > 20_000 else 3
        row["rdflib_bundle_ms"] = round(_median_ms(lambda: [list(g.query(q)) for q in queries], n), 1)
        row["rdflib_over_ours"] = round(row["rdflib_bundle_ms"] / row["sparql_bundle_ms"], 1)
    if site == "paper":
        # the paper's 122-348 ms is one on-demand SPARQL query on its store (section 5.3); each ratio
        # names our side's scope: a database from nothing, one after an update with warm caches,
        # and the same knowledge as five SPARQL queries on our store
        row["paper_query_ms"] = [122, 348]
        row["paper_over_ours_from_nothing"] = round(122 / row["ondemand_cold_ms"], 1)
        row["paper_over_ours_after_update_warm"] = round(122 / row["ondemand_ms"], 1)
        row["paper_over_ours_sparql_bundle"] = round(122 / row["sparql_bundle_ms"], 1)
    return row


def _pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return round(xs[min(len(xs) - 1, int(q * len(xs)))], 2)


def pauses(site: str, rounds: int) -> dict[str, Any]:
    """In one process, a map update then a robot's on-demand database per round (robots in turn),
    first with the collector as Python leaves it, then with the service's policy (`gcpolicy`:
    the loaded map frozen, each request's survivors frozen after a young collection). Both phases
    start warm (support counts built, each robot's database built once); the longest collector
    pause and the p90/p99 of each call are reported side by side."""
    core = KnowledgeCore(resolve_site(site).turtle, site_name=site)
    doors = sorted(d for d in core.facts.instances(v.DOOR) if not core.facts.has_type(d, v.GATE))
    robots = core.robots()
    state = [DoorState.OPEN]

    def one_round(i: int, upd: list[float], od: list[float]) -> None:
        state[0] = DoorState.CLOSED if state[0] is DoorState.OPEN else DoorState.OPEN
        t = time.perf_counter()
        core.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject=v.local(doors[i % len(doors)]),
                                                state=state[0]),)))
        upd.append((time.perf_counter() - t) * 1e3)
        t = time.perf_counter()
        core.ondemand(robots[i % len(robots)])
        od.append((time.perf_counter() - t) * 1e3)

    for i in range(len(robots)):  # warm: the support counts, every robot's first database
        one_round(i, [], [])
    out: dict[str, Any] = {"site": site, "rounds": rounds, "tracked_objects_before": len(gc.get_objects())}
    for phase in ("collector_default", "gcpolicy"):
        if phase == "gcpolicy":
            gcpolicy.freeze_loaded()
        upd: list[float] = []
        od: list[float] = []
        with gcpolicy.PauseMeter() as meter:
            for i in range(rounds):
                one_round(i, upd, od)
                if phase == "gcpolicy":
                    gcpolicy.settle()
        t = time.perf_counter()
        gc.collect()  # what a full collection costs whenever one comes due (every ~400k new survivors)
        full_ms = (time.perf_counter() - t) * 1e3
        out[phase] = {"full_collection_ms": round(full_ms, 1), "update_p90_ms": _pct(upd, 0.9), "update_p99_ms": _pct(upd, 0.99),
                      "ondemand_p90_ms": _pct(od, 0.9), "ondemand_p99_ms": _pct(od, 0.99),
                      "longest_gc_pause_ms": round(meter.longest_ms(), 2), "gc_runs": len(meter.pauses),
                      "gen2_runs": sum(1 for g, _ms in meter.pauses if g == 2)}
    gc.unfreeze()  # the benchmarks after this one run with the collector as Python leaves it
    return out


def run(quick: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {}
    sizes = ["paper", "x10"] if quick else ["paper", "x10", "x100"]
    for size in progress.cases(sizes):
        out[size] = measure(size, repeats=7 if quick else 21, rdflib_too=size != "x100" and not (quick and size == "x10"))
    out["gc_pauses"] = pauses("x10" if quick else "x100", 40 if quick else 120)
    out["start"] = measure_start("x10" if quick else "x100")
    out["new_robot_over_zenoh"] = measure_newdb("x10" if quick else "x100")
    out["over_zenoh"] = measure_bus("x10" if quick else "x100", 100 if quick else 300)
    largest = out[sizes[-1]]
    zenoh = out["start"]["start_from_store"]
    out["start"]["ondemand_cold"] = {
        "site": sizes[-1], "target_ms": COLD_TARGET_MS,
        "new_robot_ms": largest["ondemand_new_robot_ms"], "new_robot_met": largest["ondemand_new_robot_ms"] < COLD_TARGET_MS,
        "new_robot_cpu_ms": largest["ondemand_new_robot_cpu_ms"], "nothing_cached_cpu_ms": largest["ondemand_cold_cpu_ms"],
        "zenoh_new_robot_ms": zenoh["new_robot_ms"], "zenoh_new_robot_met": zenoh["new_robot_ms"] < COLD_TARGET_MS,
        "nothing_cached_ms": largest["ondemand_cold_ms"], "nothing_cached_met": largest["ondemand_cold_ms"] < COLD_TARGET_MS,
        "zenoh_first_ms": zenoh["first_ondemand_ms"], "zenoh_first_met": zenoh["first_ondemand_ms"] < COLD_TARGET_MS,
        "zenoh_new_robot_cpu_ms": zenoh["new_robot_cpu_ms"], "zenoh_first_cpu_ms": zenoh["first_ondemand_cpu_ms"],
        "previous_ms": largest["ondemand_cold_previous_ms"], "bytes": largest["ondemand_bytes"],
        "encode_cpu_ms": largest["ondemand_encode_cpu_ms"], "decode_cpu_ms": largest["ondemand_decode_cpu_ms"],
        "encode_kept_rows_cpu_ms": largest["ondemand_encode_kept_rows_cpu_ms"]}
    return out


def _met(ok: bool) -> str:
    return "met" if ok else "MISSED"


def report(res: dict[str, Any]) -> str:
    """The figures with the scope of each, for REPORT.md."""
    lines = ["in one process, no bus; median ms"]
    for size, row in res.items():
        if size in ("gc_pauses", "start", "over_zenoh", "new_robot_over_zenoh"):
            continue
        line = (f"{size}: {row['asserted']} asserted, {row['inferred']} inferred, load {row['load_s']} s; on-demand "
                f"from nothing {row['ondemand_cold_ms']} ms (the previous builder {row['ondemand_cold_previous_ms']} ms, "
                f"x{row['ondemand_cold_previous_over_now']}), a robot never asked with other robots' records kept "
                f"{row['ondemand_new_robot_ms']} ms, after an update (warm caches) {row['ondemand_ms']} ms; "
                f"SPARQL bundle {row['sparql_bundle_ms']} ms")
        if "rdflib_bundle_ms" in row:
            line += f" (rdflib, same queries and rows: {row['rdflib_bundle_ms']} ms, x{row['rdflib_over_ours']})"
        line += f"; update {row['update_ms']} ms"
        lines.append(line)
        if "paper_over_ours_from_nothing" in row:
            lines.append(f"    paper's 122 ms per query over ours: from nothing x{row['paper_over_ours_from_nothing']}, "
                         f"after an update with warm caches x{row['paper_over_ours_after_update_warm']}, "
                         f"SPARQL bundle x{row['paper_over_ours_sparql_bundle']}")
    g = res.get("gc_pauses")
    if g:
        lines.append(f"collector pauses on {g['site']} ({g['rounds']} rounds of update + on-demand, one process; "
                     f"{g['tracked_objects_before']} tracked objects):")
        for phase in ("collector_default", "gcpolicy"):
            x = g[phase]
            lines.append(f"    {phase}: full collection {x['full_collection_ms']} ms, longest pause "
                         f"{x['longest_gc_pause_ms']} ms; update p90/p99 {x['update_p90_ms']}/{x['update_p99_ms']} ms, "
                         f"on-demand p90/p99 {x['ondemand_p90_ms']}/{x['ondemand_p99_ms']} ms")
    st = res.get("start")
    if st:
        lines.append(start_report(st))
        c, t = st["ondemand_cold"], st["ondemand_cold"]["target_ms"]
        lines.append(f"{c['site']}: a new robot's database (a robot never asked; the place and object records other "
                     f"robots' databases made are kept): {c['new_robot_ms']} ms in process (target < {t:g} ms: "
                     f"{_met(c['new_robot_met'])}; {c['new_robot_cpu_ms']} ms of CPU), {c['zenoh_new_robot_ms']} ms "
                     f"over Zenoh from the service started from its store ({_met(c['zenoh_new_robot_met'])}; CPU ms "
                     f"{c['zenoh_new_robot_cpu_ms']})")
        lines.append(f"    with nothing cached (every record made): {c['nothing_cached_ms']} ms in process "
                     f"({_met(c['nothing_cached_met'])}; {c['nothing_cached_cpu_ms']} ms of CPU; the previous builder "
                     f"{c['previous_ms']} ms in the same run); the first database after the start from the store "
                     f"(records read from its records file) {c['zenoh_first_ms']} ms over Zenoh "
                     f"({_met(c['zenoh_first_met'])}; CPU ms {c['zenoh_first_cpu_ms']}); over Zenoh a database of "
                     f"{c['bytes']} bytes adds its encoding ({c['encode_cpu_ms']} ms of CPU; "
                     f"{c['encode_kept_rows_cpu_ms']} ms with its rows packed before) and decoding "
                     f"({c['decode_cpu_ms']} ms) to the build")
    if res.get("new_robot_over_zenoh"):
        lines.append(newdb_report(res["new_robot_over_zenoh"]))
    if res.get("over_zenoh"):
        lines.append(bus_report(res["over_zenoh"]))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    res = run(args.quick)
    print(report(res))
    print(json.dumps(res))


if __name__ == "__main__":
    main()
