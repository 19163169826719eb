"""Map updates and on-demand fetches over Zenoh, through a knowledge service process started from
its store (issue 18's target on x100: p99 of each < 50 ms, no collector pause > 20 ms).

    python -m bench.knowledge_bus [--site x100] [--rounds 300] [--store-from DIR]

A first process builds the store (or `--store-from` copies one built before) and stops; a second
is started on it and measured by one client session over loopback TCP:
- the first update after the start, on its own: it builds the reasoner (or waits for the build the
  service begins once idle), which the service started from its store has not needed for reads;
- `floor`: the info queryable (a trivial query: no lock, no map), alone, the bus's own cost;
- `sequential`: rounds of a typed map update (a door's state; every fifth a leaf place blocked or
  cleared, and every fifth another a box added, moved or removed, as perception does) then a
  robot's on-demand fetch (robots in turn, `KnowledgeClient`: the `since` path a planner takes, a
  delta patched on what it holds) then an info query;
- `concurrent`: an updater sending the same updates back to back while a fetcher asks the
  robots' databases and a prober the info key, each its own thread: how long a read waits
  behind a writer;
and from the service's log, its collector pauses over 20 ms in the measured window and its
longest pause since it was live (`collector pauses` at its clean stop).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import shutil
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from schemas import ChangeKind, DoorState, Keys, MapChange, MapUpdate
from services.common.client import KnowledgeClient
from services.common.zconfig import ZenohSettings, free_endpoint
from services.knowledge.gcpolicy import PauseStats
from tosmnav.processes import ProcessGroup, wait_for_services

__all__ = ["measure_bus", "report", "TARGET_P99_MS", "TARGET_PAUSE_MS"]

TARGET_P99_MS = 50.0
TARGET_PAUSE_MS = 20.0
def _pcts(xs: list[float]) -> dict[str, float | int]:
    s = sorted(xs)

    def at(q: float) -> float:
        return round(s[min(len(s) - 1, int(q * len(s)))], 2) if s else 0.0

    return {"n": len(s), "p50_ms": at(0.5), "p90_ms": at(0.9), "p99_ms": at(0.99), "max_ms": round(s[-1], 2) if s else 0.0}


def _timed(f: Callable[[], object], into: list[float]) -> None:
    t = time.perf_counter()
    f()
    into.append((time.perf_counter() - t) * 1e3)


class _Load:
    """The stream of updates and fetches, named from the map the service serves."""

    def __init__(self, session: Any, keys: Keys) -> None:
        """Each robot's first database is fetched here (a build, not what is measured); the doors
        and leaf places to change are taken from them (a SPARQL scan of the 100x map can outlast
        the query time limit while the readers still answer from their checkpoint)."""
        self.session, self.keys = session, keys
        self.client = KnowledgeClient(session, keys, 60.0)
        self.updater = KnowledgeClient(session, keys, 60.0)  # the concurrent leg's map maintainer (a gateway)
        self.robots = list(self.client.robots())
        dbs = [self.client.ondemand(robot) for robot in self.robots]
        self.doors = sorted({o.name for db in dbs for o in db.objects if o.state is not None
                             and "Gate" not in o.classes})[:64]
        self.leaves = sorted({p.name for db in dbs for p in db.places if p.is_leaf})[:16]
        # where perception's boxes are put and moved: leaf places with a position (of any robot's area)
        at = {p.name: (p.x, p.y) for db in dbs for p in db.places if p.is_leaf and p.x is not None and p.y is not None}
        self.spots = sorted(at.items())[:16]
        self._box: str | None = None
        self._boxes = 0
        self._run = f"{os.getpid()}_{int(time.time())}"
        self._door_state: dict[str, DoorState] = {}
        self._blocked: set[str] = set()
        self._i = 0
        assert self.doors and self.leaves and self.robots, (len(self.doors), len(self.leaves), len(self.robots))

    def next_update(self) -> MapUpdate:
        """A door flips; every fifth update a leaf place is blocked, or cleared again; and every
        fifth (another one) perception's box is added in a leaf place, moved to another, or removed
        (in turn: an object that comes into and leaves the databases of the robots working there)."""
        i, self._i = self._i, self._i + 1
        if i % 5 == 2 and self.spots:
            return MapUpdate(changes=(self._box_change(i // 5),), source="bench")
        if i % 5 == 4:
            leaf = self.leaves[(i // 5) % len(self.leaves)]
            kind = ChangeKind.PLACE_CLEARED if leaf in self._blocked else ChangeKind.PLACE_BLOCKED
            self._blocked ^= {leaf}
            return MapUpdate(changes=(MapChange(kind=kind, subject=leaf),), source="bench")
        door = self.doors[i % len(self.doors)]
        state = DoorState.OPEN if self._door_state.get(door) is DoorState.CLOSED else DoorState.CLOSED
        self._door_state[door] = state
        return MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject=door, state=state),), source="bench")

    def _box_change(self, k: int) -> MapChange:
        name, (x, y) = self.spots[k % len(self.spots)]
        if self._box is None:
            self._boxes += 1
            self._box = f"benchbox_{self._run}_{self._boxes}"  # a store used by an earlier run may hold its boxes
            return MapChange(kind=ChangeKind.OBJECT_ADDED, subject=self._box, object_class="Box", place=name, x=x, y=y)
        box = self._box
        if k % 3 == 1:
            return MapChange(kind=ChangeKind.OBJECT_MOVED, subject=box, place=name, x=x, y=y)
        self._box = None
        return MapChange(kind=ChangeKind.OBJECT_REMOVED, subject=box)

    def info(self) -> None:
        for r in self.session.get(self.keys.info("knowledge", "*"), timeout=10.0):
            assert r.ok is not None
            return
        raise AssertionError("the knowledge service's info key did not answer")


def _sequential(load: _Load, rounds: int) -> dict[str, Any]:
    upd: list[float] = []
    fetch: list[float] = []
    floor: list[float] = []
    for i in range(rounds):
        _timed(lambda: load.client.update(load.next_update()), upd)
        robot = load.robots[i % len(load.robots)]
        _timed(lambda r=robot: load.client.ondemand(r), fetch)  # type: ignore[misc]
        _timed(load.info, floor)
    return {"update": _pcts(upd), "ondemand": _pcts(fetch), "floor": _pcts(floor)}


def _concurrent(load: _Load, rounds: int) -> dict[str, Any]:
    upd: list[float] = []
    fetch: list[float] = []
    floor: list[float] = []
    done = threading.Event()
    fetcher = load.client  # the planner of these robots (one per robot, as planner replicas own theirs)
    errors: list[BaseException] = []

    def guarded(f: Callable[[], None]) -> Callable[[], None]:
        def run() -> None:
            try:
                f()
            except BaseException as exc:  # noqa: BLE001 - reported after the threads are joined
                errors.append(exc)
                done.set()
        return run

    def updater() -> None:
        for _ in range(rounds):
            _timed(lambda: load.updater.update(load.next_update()), upd)
        done.set()

    def fetching() -> None:
        i = 0
        while not done.is_set():
            robot = load.robots[i % len(load.robots)]
            _timed(lambda r=robot: fetcher.ondemand(r), fetch)  # type: ignore[misc]
            i += 1

    def probing() -> None:
        while not done.is_set():
            _timed(load.info, floor)

    threads = [threading.Thread(target=guarded(f), name=f.__name__) for f in (updater, fetching, probing)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
    return {"update": _pcts(upd), "ondemand": _pcts(fetch), "floor": _pcts(floor)}


def _log_records(path: Path) -> list[dict[str, Any]]:
    out = []
    for line in path.read_text(errors="replace").splitlines():
        with contextlib.suppress(ValueError):
            rec = json.loads(line)
            if isinstance(rec, dict):
                out.append(rec)
    return out


def _spawn(group: ProcessGroup, session: Any, keys: Keys, site: str, store: Path, endpoint: str) -> None:
    group.spawn("knowledge", "knowledge", "--site", site, "--store", str(store), "--mode", "peer",
                "--connect", endpoint, "--namespace", keys.namespace)
    wait_for_services(session, keys, {"knowledge": 1}, 900.0, group.check_alive)


def measure_bus(site: str, rounds: int, *, store_from: Path | None = None, log_to: Path | None = None) -> dict[str, Any]:
    """Build (or copy) the store, start the service on it, run the three legs, stop it and read
    its collector pauses from its log."""
    from services.common.lifecycle import open_session

    endpoint = free_endpoint()
    keys = Keys(f"bench{os.getpid()}bus")
    out: dict[str, Any] = {"site": site, "rounds": rounds, "loadavg_before": [round(x, 2) for x in os.getloadavg()]}
    with tempfile.TemporaryDirectory(prefix="tosmnav-bus-") as tmp, contextlib.ExitStack() as stack:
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
            _spawn(group, session, keys, site, store, endpoint)
            load = _Load(session, keys)
            # the first update after the start builds the reasoner (or waits for the build the service
            # began once idle): a start's cost, reported on its own, not one of the stream's updates
            first: list[float] = []
            _timed(lambda: load.client.update(load.next_update()), first)
            out["first_update_ms"] = round(first[0], 2)
            idle: list[float] = []
            for _ in range(max(50, rounds // 2)):
                _timed(load.info, idle)
            out["floor_idle"] = _pcts(idle)
            # the asker holds every robot's database (tens of thousands of records at x100): frozen as a
            # planner's should be, its collections would otherwise walk them all (285 ms measured)
            gc.collect()
            gc.freeze()
            t0 = time.time()
            client = PauseStats().install()  # the asker's own collector shows in its timings too
            try:
                out["sequential"] = _sequential(load, rounds)
                out["concurrent"] = _concurrent(load, rounds)
            finally:
                client.remove()
                gc.unfreeze()  # what runs after this in the process finds the collector as Python leaves it
            t1 = time.time()
            out["client_pauses"] = {**client.summary(), "over_20ms": len(client.take_long())}
            out["robots"], out["doors"], out["leaves"] = len(load.robots), len(load.doors), len(load.leaves)
        finally:
            codes = group.stop(timeout=120.0)
        out["exit_code"] = codes.get("knowledge")
        records = _log_records(logs / "knowledge.log")
        if log_to is not None:
            shutil.copyfile(logs / "knowledge.log", log_to)
    long_ = [r for r in records if r.get("msg") == "collector pause" and t0 <= float(r.get("at", 0)) <= t1 + 1]
    summary = next((r for r in records if r.get("msg") == "collector pauses"), {})
    out["service_pauses"] = {"over_20ms_in_window": len(long_),
                             "longest_in_window_ms": max((float(r["ms"]) for r in long_), default=0.0),
                             "longest_cpu_in_window_ms": max((float(r.get("cpu_ms", 0)) for r in long_), default=0.0),
                             "longest_since_live_ms": summary.get("longest_ms"),
                             "longest_cpu_since_live_ms": summary.get("longest_cpu_ms"),
                             "collections": summary.get("collections"), "full_collections": summary.get("full_collections")}
    out["loadavg_after"] = [round(x, 2) for x in os.getloadavg()]
    worst = max(out["sequential"]["update"]["p99_ms"], out["sequential"]["ondemand"]["p99_ms"],
                out["concurrent"]["update"]["p99_ms"], out["concurrent"]["ondemand"]["p99_ms"])
    longest = summary.get("longest_ms")
    out["target"] = {"p99_ms": TARGET_P99_MS, "pause_ms": TARGET_PAUSE_MS}
    out["met"] = {"p99": worst < TARGET_P99_MS,
                  "pause": longest is not None and float(longest) <= TARGET_PAUSE_MS}
    return out


def report(row: dict[str, Any]) -> str:
    def leg(name: str, x: dict[str, Any]) -> str:
        return (f"{name} n={x['n']} p50/p90/p99/max {x['p50_ms']}/{x['p90_ms']}/{x['p99_ms']}/{x['max_ms']} ms")

    lines = [f"{row['site']} over Zenoh (one knowledge process started from its store, one client session on loopback "
             f"TCP; {row['rounds']} updates per leg; {row['robots']} robots; load average {row['loadavg_before']} -> "
             f"{row['loadavg_after']}):",
             "    " + leg("bus floor (info key, idle)", row["floor_idle"]),
             f"    the first update after the start: {row['first_update_ms']} ms (it builds the reasoner, or waits for the "
             "build the service began once idle: a start's cost, not in the legs below)"]
    for name in ("sequential", "concurrent"):
        x = row[name]
        lines.append(f"    {name}: " + "; ".join((leg("map update", x["update"]), leg("on-demand fetch (since)", x["ondemand"]),
                                                  leg("floor", x["floor"]))))
    p = row["service_pauses"]
    met = row["met"]
    if p["longest_since_live_ms"] is None:
        pauses = "not reported (the service logged no `collector pauses` at its stop)"
    else:
        pauses = (f"longest pause since live {p['longest_since_live_ms']} ms ({p['longest_cpu_since_live_ms']} ms of CPU) "
                  f"in {p['collections']} collections ({p['full_collections']} full), {p['over_20ms_in_window']} over "
                  f"20 ms while measured (the longest {p['longest_in_window_ms']} ms, {p['longest_cpu_in_window_ms']} ms "
                  "of CPU)")
    lines.append(f"    service collector: {pauses} (target <= {TARGET_PAUSE_MS:g} ms: {'met' if met['pause'] else 'MISSED'}); "
                 f"p99 of updates and fetches target < {TARGET_P99_MS:g} ms: {'met' if met['p99'] else 'MISSED'}")
    c = row["client_pauses"]
    lines.append(f"    the client's own collector meanwhile: longest pause {c['longest_ms']} ms ({c['longest_cpu_ms']} ms of CPU), "
                 f"{c['over_20ms']} over 20 ms, {c['full_collections']} full collections")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--site", default="x10")
    ap.add_argument("--rounds", type=int, default=200)
    ap.add_argument("--store-from", type=Path, default=None, help="copy this store (built before) instead of building one")
    ap.add_argument("--log-to", type=Path, default=None, help="keep the service's log here")
    args = ap.parse_args()
    res = measure_bus(args.site, args.rounds, store_from=args.store_from, log_to=args.log_to)
    print(report(res))
    print(json.dumps(res))


if __name__ == "__main__":
    main()
