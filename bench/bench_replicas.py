"""Knowledge read replicas: read throughput of the primary alone against the primary plus one replica.

    python -m bench.bench_replicas [--quick] [--clients 8] [--seconds 10]

One run on one machine: a router, the knowledge primary (paper site) and, in the second leg, a
read replica (`tosmnav knowledge --replica`), each process tree pinned to a core of its own
(`os.sched_setaffinity`). Many client threads send a mix of SPARQL SELECTs and on-demand
database requests back to back; with the replica, clients alternate between the primary's keys and
the replica's (`<ns>/knowledge/replica/<instance>/...`: a client chooses where its reads go). The
figure is the ratio of the two legs' reads per second; p50/p99 latency is printed beside it. Then a
replica's copy of the 10x map (and the 100x one in full mode), in process: from the primary's
snapshot pages against the ordered SPARQL pages of the copy before them (`snapshot_copy`).
Expected: up to N+1 times the primary's read rate with N replicas on N+1 free cores, since each
replica answers from its own copy; writes still go through the primary alone.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import threading
import time
from pathlib import Path
from typing import Any

from bench import progress

__all__ = ["run", "report"]

NS = "bench_kreplica"
_SELECT = ("PREFIX tosm: <https://w3id.org/tosmnav/tosm#> SELECT ?p ?c WHERE { GRAPH ?g { ?p a tosm:Place ; "
           "tosm:isConnectedTo ?c } } ORDER BY ?p ?c LIMIT 200")
ROBOTS = ("kirobot1", "nrlab02_1", "nrlab04_1", "smartcookie1")


def _pin_tree(pid: int, core: int) -> int:
    """Pin every thread of `pid` and of its descendants (reader processes) to `core`; how many."""
    n, todo = 0, [pid]
    while todo:
        p = todo.pop()
        try:
            for tid in os.listdir(f"/proc/{p}/task"):
                try:
                    os.sched_setaffinity(int(tid), {core})
                    n += 1
                except ProcessLookupError:
                    continue
                children = Path(f"/proc/{p}/task/{tid}/children")
                if children.exists():
                    todo += [int(c) for c in children.read_text().split()]
        except FileNotFoundError:
            continue
    return n


def _drive(session: Any, targets: list[tuple[str, str]], *, clients: int, seconds: float) -> dict[str, Any]:
    """`clients` threads, client i reading from targets[i % len(targets)] = (sparql key, ondemand prefix)."""
    import zenoh

    from schemas import OnDemandRequest, encode
    from services.common.bus import msgpack_encoding

    lat: list[float] = []
    errors: collections.Counter[str] = collections.Counter()
    by_target: collections.Counter[str] = collections.Counter()
    lock = threading.Lock()
    stop_at = time.perf_counter() + seconds
    sparql_enc = zenoh.Encoding("application/sparql-query")
    od_enc = zenoh.Encoding(msgpack_encoding(OnDemandRequest.TYPE))

    def client(i: int) -> None:
        sparql_key, ondemand = targets[i % len(targets)]
        k = 0
        while time.perf_counter() < stop_at:
            k += 1
            robot = ROBOTS[(i + k) % len(ROBOTS)]
            t0 = time.perf_counter()
            if k % 2:
                replies = list(session.get(sparql_key, payload=_SELECT.encode(), encoding=sparql_enc, timeout=10.0))
            else:
                replies = list(session.get(ondemand + robot, payload=encode(OnDemandRequest(robot=robot)),
                                           encoding=od_enc, timeout=10.0))
            dt = time.perf_counter() - t0
            with lock:
                if len(replies) != 1 or replies[0].ok is None:
                    errors["no_reply" if not replies else "error_reply"] += 1
                    continue
                lat.append(dt)
                by_target[sparql_key] += 1

    threads = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    lat.sort()

    def pct(q: float) -> float:
        return round(lat[min(len(lat) - 1, int(q * len(lat)))] * 1e3, 2) if lat else 0.0

    return {"reads": len(lat), "reads_per_s": round(len(lat) / seconds, 1), "p50_ms": pct(0.5), "p99_ms": pct(0.99),
            "errors": dict(errors), "by_target": dict(by_target)}


def _measure(with_replica: bool, cores: list[int], clients: int, seconds: float) -> dict[str, Any]:
    from schemas import Keys
    from schemas.replica import REPLICA_SERVICE, replica_key
    from services.common.client import service_infos
    from services.common.lifecycle import open_session
    from services.common.zconfig import ZenohSettings, free_endpoint
    from tosmnav.processes import ProcessGroup, wait_for_services

    keys = Keys(NS)
    ep = free_endpoint()
    zen = ("--namespace", NS, "--mode", "peer", "--connect", ep, "--log-level", "warning")
    with ProcessGroup(keep_output=False) as group:
        group.spawn("router", "router", "--listen", ep, "--namespace", NS, "--log-level", "warning")
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_for_services(s, keys, ["router"], 60, group.check_alive)
            primary = group.spawn("knowledge", "knowledge", "--site", "paper", *zen)
            wait_for_services(s, keys, ["knowledge"], 120, group.check_alive)
            targets = [(keys.sparql, keys.ondemand(""))]
            pinned = {"knowledge": _pin_tree(primary.pid, cores[0])}
            if with_replica:
                replica = group.spawn("replica", "knowledge", "--replica", *zen)
                wait_for_services(s, keys, [REPLICA_SERVICE], 120, group.check_alive)
                pinned["replica"] = _pin_tree(replica.pid, cores[1 % len(cores)])
                (info,) = service_infos(s, keys, REPLICA_SERVICE)
                targets.append((replica_key(NS, info.instance, "sparql"), replica_key(NS, info.instance, "ondemand/")))
            _drive(s, targets, clients=len(targets) * 2, seconds=1.0)  # warm caches and readers
            progress.step("primary + replica" if with_replica else "primary alone")
            res = _drive(s, targets, clients=clients, seconds=seconds)
            group.check_alive()
    return {"replica": with_replica, "threads_pinned": pinned, **res}


def _lines(text: str) -> list[str]:
    return sorted(ln for ln in text.splitlines() if ln.strip() and "_:" not in ln)  # blank node labels differ


def snapshot_copy(site: str) -> dict[str, Any]:
    """A replica's copy of the primary's map, in process on one core: the T-box and asserted graphs
    from `<ns>/knowledge/snapshot`'s pages (`read_snapshot`) against the ordered SPARQL CONSTRUCT
    pages of the copy before it (`read_graph`), same graphs, same rows (checked)."""
    from services.knowledge import vocab as v
    from services.knowledge.core import KnowledgeCore
    from services.knowledge.replica import PAGE, read_graph, read_snapshot
    from services.knowledge.sites import resolve_site
    from services.knowledge.snapshots import SnapshotPages, store_graphs

    kc = KnowledgeCore(resolve_site(site).turtle, site_name=site)
    pages = SnapshotPages(lambda: store_graphs(kc.store, kc.site_name, kc.revision))
    asked: list[int] = []

    def ask(req: Any) -> Any:
        page = pages.page(req)
        asked.append(len(page.ntriples))
        return page

    t0 = time.perf_counter()
    snap = read_snapshot(ask)
    t1 = time.perf_counter()
    queries: list[str] = []

    def query(text: str) -> bytes:
        queries.append(text)
        return kc.query(text).body

    tbox, asserted = read_graph(query, v.G_TBOX), read_graph(query, v.G_ASSERTED)
    t2 = time.perf_counter()
    same = _lines(snap.tbox) == _lines(tbox) and _lines(snap.asserted) == _lines(asserted)
    triples = len(_lines(snap.tbox)) + len(_lines(snap.asserted))
    return {"site": site, "triples": triples, "bytes": sum(asked), "snapshot_pages": len(asked),
            "snapshot_s": round(t1 - t0, 3), "sparql_pages": len(queries), "sparql_page_triples": PAGE,
            "sparql_pages_s": round(t2 - t1, 3), "same_triples": same,
            "sparql_pages_over_snapshot": round((t2 - t1) / (t1 - t0), 1) if t1 > t0 else None}


def run(quick: bool = False, *, clients: int | None = None, seconds: float | None = None) -> dict[str, Any]:
    cores = sorted(os.sched_getaffinity(0))
    clients = clients or (8 if quick else 16)
    seconds = seconds or (3.0 if quick else 10.0)
    sites = ("x10",) if quick else ("x10", "x100")
    progress.total(2 + len(sites))
    alone = _measure(False, cores, clients, seconds)
    both = _measure(True, cores, clients, seconds)
    copies = []
    for site in sites:
        progress.step(f"a replica's copy of the {site} map: snapshot pages against SPARQL pages")
        copies.append(snapshot_copy(site))
    a, b = alone["reads_per_s"], both["reads_per_s"]
    return {"cores": cores[:2], "clients": clients, "seconds": seconds, "alone": alone, "with_replica": both,
            "replica_over_alone": round(b / a, 2) if a else None, "snapshot_copies": copies,
            "errors": sum(sum(m["errors"].values()) for m in (alone, both)), "load_average": list(os.getloadavg())}


def report(res: dict[str, Any]) -> str:
    """The figures of a run, for bench/report/REPORT.md."""
    a, b = res["alone"], res["with_replica"]
    return "\n".join([
        f"knowledge reads (SPARQL SELECT and on-demand, alternating), {res['clients']} clients for {res['seconds']} s "
        f"each leg, processes pinned to cores {res['cores']} (load average at the end {res['load_average']})",
        f"primary alone: {a['reads_per_s']} reads/s (p50 {a['p50_ms']} ms, p99 {a['p99_ms']} ms); "
        f"primary + 1 replica: {b['reads_per_s']} reads/s (p50 {b['p50_ms']} ms, p99 {b['p99_ms']} ms): "
        f"x{res['replica_over_alone']}",
        f"errors (no reply, error replies): {res['errors']}",
        *(f"a replica's copy of the {c['site']} map ({c['triples']} triples, {c['bytes']} bytes of N-Triples), in "
          f"process: {c['snapshot_pages']} snapshot pages in {c['snapshot_s']} s against {c['sparql_pages']} ordered "
          f"SPARQL pages of {c['sparql_page_triples']} triples in {c['sparql_pages_s']} s: x{c['sparql_pages_over_snapshot']}"
          f" (same triples: {c['same_triples']})" for c in res.get("snapshot_copies", [])),
    ])


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--clients", type=int, default=None)
    ap.add_argument("--seconds", type=float, default=None)
    ap.add_argument("--out", type=Path, default=None, help="also write the result as JSON here")
    a = ap.parse_args()
    res = run(a.quick, clients=a.clients, seconds=a.seconds)
    text = json.dumps(res, indent=2)
    if a.out is not None:
        a.out.write_text(text)
    print(text)
    print(report(res))


if __name__ == "__main__":
    main()
