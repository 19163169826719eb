"""A new robot's on-demand database over Zenoh, from the ask to the decoded database in the asker
(issue 18's target on x100: < 200 ms), with the service's own part beside it.

    python -m bench.knowledge_newdb [--site x100] [--store-from DIR]

A knowledge service process is started from its store (`--store-from` copies one built before;
without it a first process builds it and stops), and one client session asks every robot's whole
database (`OnDemandRequest` without `since`: what a planner that holds nothing asks) in turn:
- `cold`: the robot's first database in this process (the service never built one for it). The
  first robot is asked as soon as the service is live (the service read its records file,
  recordcache.py, with its store; the asker has decoded no row before); then the bench waits
  until the service's processes are idle (its SPARQL readers started, the reasoner the first
  update needs built: `settled_s`), and the robots after it are new robots of a running service
  that find the place and object records the databases before theirs made;
- `warm`: the same robot asked again (its database is built: no build, its rows packed before).
Each with `ask_ms` (ask to the reply's bytes), `decode_ms` and `decode_cpu_ms` (the bytes into an
`OnDemandDatabase`, schemas.codec), `total_ms` (ask to decoded database: the target), the service's
CPU time over the request, and from its log line "on-demand database": `made_ms` (the build, or
the look-up of the one built), `encode_ms` and `bytes`. The asker's garbage is collected between
asks, outside the timings; the load average is reported before and after.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.knowledge_bus import _log_records
from bench.procmem import cpu_seconds, wait_idle
from schemas import Keys, OnDemandDatabase, OnDemandRequest, decode, encode
from services.common.bus import msgpack_encoding
from services.common.client import request_bytes
from services.common.zconfig import ZenohSettings, free_endpoint
from tosmnav.processes import ProcessGroup, wait_for_services

__all__ = ["measure_newdb", "report", "TARGET_MS"]

TARGET_MS = 200.0
FIRST = "nrlab04_1"  # asked first (as bench/knowledge_start.py does): it pays for the start's leftovers


def _ask(session: Any, keys: Keys, pid: int, robot: str) -> dict[str, Any]:
    gc.collect()  # the previous database's garbage is not this ask's
    c0 = cpu_seconds(pid)
    t0 = time.perf_counter()
    body, _enc = request_bytes(session, keys.ondemand(robot), encode(OnDemandRequest(robot=robot)),
                               msgpack_encoding(OnDemandRequest.TYPE), 60.0)
    t1 = time.perf_counter()
    c1 = cpu_seconds(pid)
    m0 = time.thread_time()
    db = decode(body, OnDemandDatabase)
    m1 = time.thread_time()
    t2 = time.perf_counter()
    assert db.robot == robot and db.places, (robot, len(db.places))
    return {"robot": robot, "ask_ms": round((t1 - t0) * 1e3, 1), "decode_ms": round((t2 - t1) * 1e3, 1),
            "decode_cpu_ms": round((m1 - m0) * 1e3, 1), "total_ms": round((t2 - t0) * 1e3, 1),
            "service_cpu_ms": round((c1 - c0) * 1e3), "bytes": len(body), "places": len(db.places),
            "objects": len(db.objects)}


def _robots(session: Any, keys: Keys) -> list[str]:
    from services.common.client import KnowledgeClient

    robots = list(KnowledgeClient(session, keys, 60.0).robots())
    return ([FIRST] if FIRST in robots else []) + [r for r in robots if r != FIRST]


def _spawn(group: ProcessGroup, session: Any, keys: Keys, site: str, store: Path, endpoint: str) -> int:
    proc = group.spawn("knowledge", "knowledge", "--site", site, "--store", str(store), "--mode", "peer",
                       "--connect", endpoint, "--namespace", keys.namespace)
    wait_for_services(session, keys, {"knowledge": 1}, 900.0, group.check_alive)
    return int(proc.pid)


def _service_lines(records: list[dict[str, Any]], rows: list[dict[str, Any]]) -> None:
    """Put the service's "on-demand database" figures beside each ask (in order, by robot)."""
    lines = [r for r in records if r.get("msg") == "on-demand database"]
    for row in rows:  # the asks in the order they were made
        hit = next((i for i, r in enumerate(lines) if r.get("robot") == row["robot"]), None)
        if hit is not None:
            line = lines.pop(hit)
            row.update(made_ms=line.get("made_ms"), encode_ms=line.get("encode_ms"), service_bytes=line.get("bytes"))


def measure_newdb(site: str, *, store_from: Path | None = None) -> dict[str, Any]:
    from services.common.lifecycle import open_session

    endpoint = free_endpoint()
    keys = Keys(f"bench{os.getpid()}newdb")
    out: dict[str, Any] = {"site": site, "loadavg_before": [round(x, 2) for x in os.getloadavg()]}
    with tempfile.TemporaryDirectory(prefix="tosmnav-newdb-") as tmp, contextlib.ExitStack() as stack:
        store, logs = Path(tmp) / "store", Path(tmp) / "logs"
        session = stack.enter_context(open_session(ZenohSettings(mode="peer", listen=(endpoint,))))
        if store_from is not None:
            shutil.copytree(store_from, store, ignore=shutil.ignore_patterns(".readers"))
        else:
            build = ProcessGroup(keep_output=True)
            try:
                _spawn(build, session, keys, site, store, endpoint)
            finally:
                build.stop(timeout=120.0)
        group = ProcessGroup(log_dir=logs)
        try:
            pid = _spawn(group, session, keys, site, store, endpoint)
            robots = _robots(session, keys)
            cold = [_ask(session, keys, pid, robots[0])]
            # what the service does after its start (its SPARQL readers, the reasoner for the first
            # update) done: the robots after the first are new robots of a service that runs
            out["settled_s"] = wait_idle(pid)
            cold += [_ask(session, keys, pid, r) for r in robots[1:]]
            warm = [_ask(session, keys, pid, r) for r in robots]
        finally:
            group.stop(timeout=120.0)
        records = _log_records(logs / "knowledge.log")
    _service_lines(records, cold + warm)
    new = cold[1:] if cold and cold[0]["robot"] == FIRST else cold
    out.update(cold=cold, warm=warm, loadavg_after=[round(x, 2) for x in os.getloadavg()], target_ms=TARGET_MS)
    worst = max(new, key=lambda r: r["total_ms"]) if new else None
    out["new_robot"] = worst
    out["met"] = worst is not None and worst["total_ms"] < TARGET_MS
    return out


def report(res: dict[str, Any]) -> str:
    def row(x: dict[str, Any]) -> str:
        return (f"{x['robot']} ({x['places']} places, {x['objects']} objects, {x['bytes']} bytes): total "
                f"{x['total_ms']} ms = ask {x['ask_ms']} ms (service: made {x.get('made_ms')} ms, encoded "
                f"{x.get('encode_ms')} ms, {x['service_cpu_ms']} ms of CPU) + decode {x['decode_ms']} ms "
                f"({x['decode_cpu_ms']} ms of CPU)")

    lines = [f"{res['site']}: each robot's whole on-demand database over Zenoh, ask to decoded database in the "
             f"asker (one knowledge process started from its store, one client session on loopback TCP; load "
             f"average {res['loadavg_before']} -> {res['loadavg_after']})"]
    settled = res.get("settled_s")
    lines += [f"    cold (first database of the robot in the process; the first pays for the start, the others are "
              f"asked once the service is idle, {settled if settled is not None else 'not'} s after it): " + row(x)
              for x in res["cold"]]
    lines += ["    warm (asked again: built, rows packed before): " + row(x) for x in res["warm"]]
    w = res["new_robot"]
    if w is not None:
        lines.append(f"    slowest new robot {w['robot']}: {w['total_ms']} ms (target < {res['target_ms']:g} ms: "
                     f"{'met' if res['met'] else 'MISSED'})")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--site", default="x100")
    ap.add_argument("--store-from", type=Path, default=None, help="copy this store (built before) instead of building one")
    args = ap.parse_args()
    res = measure_newdb(args.site, store_from=args.store_from)
    print(report(res))
    print(json.dumps(res))


if __name__ == "__main__":
    main()
