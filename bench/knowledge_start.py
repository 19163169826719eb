"""The knowledge service's start from its own store, as a process over Zenoh (issue 18's target:
on x100 it answers within 3 s of start and uses < 500 MB).

    python -m bench.knowledge_start [--site x100] [--store-from DIR] [--repeat N]

A first process builds the store (reasoning from the site's Turtle) and is stopped with SIGINT
(a clean stop writes the store and its facts file); a second one is started on that store. From
its spawn we time: its liveliness token (`ready_s`; `ready_cpu_s`: the CPU time it had used by
then, which a busy machine does not inflate as much), its first SPARQL answer and its first
on-demand database (`answers_s`: both, asked as soon as it is live; `first_ondemand_ms`: that
request alone), then a database for a second robot, never asked before (`new_robot_ms`: what the
robot finds is the records the first one's database made), each with the CPU time the service and
the asker spent on it (`*_cpu_ms`; the wall time on a loaded machine is mostly waiting for a
core); then its resident memory
(`rss_mb`, VmRSS of the service) and that of its reader processes (`readers_rss_mb`, summed).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.procmem import cpu_seconds, descendants, status_kb
from schemas import Keys, OnDemandDatabase, OnDemandRequest
from services.common.client import SPARQL_QUERY, request, request_bytes
from services.common.zconfig import ZenohSettings, free_endpoint
from tosmnav.processes import ProcessGroup, wait_for_services

__all__ = ["measure_start", "TARGET_S", "TARGET_MB"]

TARGET_S = 3.0  # answers within 3 s of start from its store
TARGET_MB = 500.0
_ASK = "PREFIX tosm: <https://w3id.org/tosmnav/tosm#>\nSELECT (COUNT(*) AS ?n) WHERE { ?r a tosm:Robot }"


def _start(group: ProcessGroup, session: Any, keys: Keys, site: str, store: Path, endpoint: str,
           robot: str, other: str) -> dict[str, Any]:
    t0 = time.perf_counter()
    # the service connects to our listener: it is seen as soon as its session opens (connecting to
    # it instead would wait out zenoh's connect retries, which began before it listened)
    proc = group.spawn("knowledge", "knowledge", "--site", site, "--store", str(store), "--mode", "peer",
                       "--connect", endpoint, "--namespace", keys.namespace)
    wait_for_services(session, keys, {"knowledge": 1}, 900.0, group.check_alive)
    ready = time.perf_counter() - t0
    cpu = cpu_seconds(proc.pid)
    body, _enc = request_bytes(session, keys.sparql, _ASK.encode(), SPARQL_QUERY, 60.0)
    sparql = time.perf_counter() - t0
    cpu1, mine1 = cpu_seconds(proc.pid), time.thread_time()
    db = request(session, keys.ondemand(robot), OnDemandRequest(robot=robot), OnDemandDatabase, 60.0)
    answers = time.perf_counter() - t0
    cpu2, mine2 = cpu_seconds(proc.pid), time.thread_time()
    t1 = time.perf_counter()
    db2 = request(session, keys.ondemand(other), OnDemandRequest(robot=other), OnDemandDatabase, 60.0)
    new_robot = time.perf_counter() - t1
    cpu3, mine3 = cpu_seconds(proc.pid), time.thread_time()
    assert b'"n"' in body and db.places and db2.places, (body[:200], len(db.places))
    return {"ready_s": round(ready, 2), "ready_cpu_s": round(cpu, 2), "sparql_s": round(sparql, 2), "answers_s": round(answers, 2),
            "first_ondemand_ms": round((answers - sparql) * 1e3, 1), "new_robot_ms": round(new_robot * 1e3, 1),
            # CPU of each request: the service's (build, encode; its reader processes aside) and the asker's (decode)
            "first_ondemand_cpu_ms": {"service": round((cpu2 - cpu1) * 1e3), "asker": round((mine2 - mine1) * 1e3)},
            "new_robot_cpu_ms": {"service": round((cpu3 - cpu2) * 1e3), "asker": round((mine3 - mine2) * 1e3)},
            "rss_mb": round(status_kb(proc.pid, "VmRSS") / 1024, 1),
            "readers_rss_mb": round(sum(status_kb(c, "VmRSS") for c in descendants(proc.pid)) / 1024, 1)}


def measure_start(site: str, robot: str = "nrlab04_1", other: str = "kirobot1", *,
                  store_from: Path | None = None, repeat: int = 1) -> dict[str, Any]:
    """The first start (a store reasoned from nothing) and the second (from that store), each in a
    process of its own; the second's figures against the targets. `store_from`: a copy of that
    store built before instead of the first start (which then is not measured); `repeat`: starts
    from the store, the last one's figures reported with every one's `answers_s`."""
    from services.common.lifecycle import open_session

    endpoint = free_endpoint()
    keys = Keys(f"bench{os.getpid()}start")
    out: dict[str, Any] = {"site": site}
    with tempfile.TemporaryDirectory(prefix="tosmnav-start-") as tmp, contextlib.ExitStack() as stack:
        store = Path(tmp) / "store"
        session = stack.enter_context(open_session(ZenohSettings(mode="peer", listen=(endpoint,))))
        phases = ["first_start"] if store_from is None else []
        if store_from is not None:
            shutil.copytree(store_from, store, ignore=shutil.ignore_patterns(".readers"))
        phases += ["start_from_store"] * max(1, repeat)
        every: list[float] = []
        for phase in phases:
            group = ProcessGroup(keep_output=True)
            try:
                out[phase] = _start(group, session, keys, site, store, endpoint, robot, other)
            finally:
                codes = group.stop(timeout=60.0)
            out[phase]["exit_code"] = codes.get("knowledge")
            if phase == "start_from_store":
                every.append(out[phase]["answers_s"])
    s = out["start_from_store"]
    s["answers_s_every_start"] = every
    out["target"] = {"answers_s": TARGET_S, "rss_mb": TARGET_MB}
    out["met"] = {"answers_s": s["answers_s"] <= TARGET_S, "rss_mb": s["rss_mb"] < TARGET_MB}
    out["loadavg"] = [round(x, 2) for x in os.getloadavg()]
    return out


def report(row: dict[str, Any]) -> str:
    s, f = row["start_from_store"], row.get("first_start")
    met = row["met"]
    first = (f"first start (reasoning, empty store) {f['answers_s']} s, {f['rss_mb']} MB" if f is not None
             else "first start not measured (a store built before)")
    return (f"{row['site']}: start from its store (a process, over Zenoh): live {s['ready_s']} s, first SPARQL "
            f"answer {s['sparql_s']} s, first on-demand database {s['answers_s']} s (target <= {TARGET_S:g} s: "
            f"{'met' if met['answers_s'] else 'MISSED'}), {s['ready_cpu_s']} CPU s to live; RSS {s['rss_mb']} MB (target < {TARGET_MB:g} MB: "
            f"{'met' if met['rss_mb'] else 'MISSED'}), its SPARQL readers {s['readers_rss_mb']} MB more; "
            f"{first}; every start's answers {s.get('answers_s_every_start')} s; load average {row['loadavg']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--site", default="x100")
    ap.add_argument("--store-from", type=Path, default=None, help="a store built before (skips the first start)")
    ap.add_argument("--repeat", type=int, default=1, help="starts from the store")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    row = measure_start(args.site, store_from=args.store_from, repeat=args.repeat)
    print(json.dumps(row) if args.json else report(row))


if __name__ == "__main__":
    main()
