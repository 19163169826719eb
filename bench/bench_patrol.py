"""Patrol on the paper map (5.3.4: smartcookie1 checks every leaf place of outdoor1 from road1 and
returns): where the time of one plan goes, and the whole request over Zenoh.

    python -m bench.bench_patrol [--quick]

All in this run, on the same request:
- the tour: its duration and lower bound against the target (no longer than 615 s);
- in process, a plan right after a map change (a door elsewhere opened or closed: a new revision,
  so a new behavior graph with no tour kept), median, and its steps: the places' shortest paths
  (the cost matrix), the tour heuristic, the 1-tree bound, and the core's query, problem and
  validation timings; then the same plan warm (the tour kept on the revision's graph); and new
  patrols (the region's places less one, a different one each: a tour solved from nothing, its legs
  read from the shortest-path trees the revision's graph keeps of the places planned before);
- over Zenoh on loopback (client -> planner -> knowledge -> reply): warm, right after a map
  change and new patrols, p50 and p90, against the target (p50 < 20 ms) and against the bus floor, a round trip
  to an empty queryable on the same sessions;
- Kairos on the same request in process (its whole request against ours right after a change,
  the same scope) and its plan's duration against ours;
- the tour solver against the one before its fast path (`bench/tsp_previous.py`) on the same 40
  cost matrices the planner solves (the patrol and each less one place, as `engine._tour` hands
  them over), same seed: how many tours are longer or shorter, bounds looser or tighter, and the
  solver's median time, each side, with the ratio; and the new patrols over Zenoh again with the
  previous solver in the planner (same run, fresh services), p50 and p99 each.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import random
import statistics
import time
from collections.abc import Iterator, Sequence
from typing import Any

import zenoh

from bench import progress, tsp_previous
from schemas import ChangeKind, DoorState, Keys, MapChange, MapUpdate, PlanReply, PlanRequest, decode, encode
from services.common.lifecycle import open_session
from services.common.matching import wait_queryable
from services.common.zconfig import ZenohSettings, free_port
from services.knowledge import vocab as v
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner import engine, tsp
from services.planner.adapter import planner_setup
from services.planner.core import PlannerCore
from services.planner.graph import BehaviorGraph
from services.planner.pddl import load_domain
from services.planner.tasks import Refusal
from tosmnav.scenarios import SCENARIOS

__all__ = ["run", "TARGET_P50_MS", "TARGET_TOUR_S"]

TARGET_P50_MS = 20.0  # over Zenoh (issue 18)
TARGET_TOUR_S = 615.0  # the tour before this solver (and Kairos' is 23 % longer)


def _pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * (len(xs) - 1) + 0.5))]


def _doors(kc: KnowledgeCore) -> list[str]:
    return sorted(v.local(d) for d in kc.facts.instances(v.DOOR) if not kc.facts.has_type(d, v.GATE))


def _change(i: int, doors: list[str]) -> MapUpdate:
    return MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject=doors[i % len(doors)],
                                        state=DoorState.OPEN if i % 2 else DoorState.CLOSED),))


def _ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3


def _new_patrols(core: PlannerCore, req: PlanRequest, count: int) -> list[PlanRequest]:
    """Patrols of the region's places less one (a different one each): new cost matrices, so
    each is a tour solved from nothing (no kept tour fits; the legs come from the graph's kept trees)."""
    prep = core.prepare(req)
    assert not isinstance(prep, Refusal)
    places = [p for p in prep.spec.places if p != req.start]
    return [PlanRequest(**{**req.__dict__, "region": None, "places": tuple(places[:k] + places[k + 1:])})
            for k in range(min(count, len(places)))]


def _steps(core: PlannerCore, req: PlanRequest, repeats: int) -> dict[str, float]:
    """The patrol's own steps on the request's graph, each timed alone (medians): the cost matrix,
    then the tour heuristic and the bound, today's and the previous solver's."""
    prep = core.prepare(req)
    assert not isinstance(prep, Refusal)
    graph = BehaviorGraph.from_problem(prep.problem, load_domain())
    spec = prep.spec
    nodes = [spec.start, *(p for p in spec.places if p != spec.start)]
    times: dict[str, list[float]] = {k: [] for k in ("matrix", "heuristic", "bound", "prev_heuristic", "prev_bound")}
    for _ in range(repeats):
        t0 = time.perf_counter()
        rows = [graph.dijkstra(a, nodes)[0] for a in nodes]
        mat = [[row[b] for b in nodes] for row in rows]
        times["matrix"].append(_ms(t0))
        for prefix, ils, bound in (("", tsp._ils, tsp.one_tree_bound),
                                   ("prev_", tsp_previous.ils, tsp_previous.one_tree_bound)):
            kicks = tsp.KICKS if not prefix else 100
            t0 = time.perf_counter()
            cyc = ils(mat, random.Random(core.seed), kicks)
            times[prefix + "heuristic"].append(_ms(t0))
            t0 = time.perf_counter()
            bound(mat, tsp._cycle_cost(mat, cyc))
            times[prefix + "bound"].append(_ms(t0))
    med = {k: statistics.median(x) for k, x in times.items()}
    return {"places": len(nodes), "matrix_ms": round(med["matrix"], 2),
            "tour_heuristic_ms": round(med["heuristic"], 2), "lower_bound_ms": round(med["bound"], 2),
            "previous_tour_heuristic_ms": round(med["prev_heuristic"], 2),
            "previous_lower_bound_ms": round(med["prev_bound"], 2),
            "heuristic_previous_over_new": round(med["prev_heuristic"] / med["heuristic"], 2),
            "bound_previous_over_new": round(med["prev_bound"] / med["bound"], 2)}


@contextlib.contextmanager
def _previous_solver(on: bool) -> Iterator[None]:
    """The planner's tour solver for a pass: the one before the fast path when `on`."""
    kept = engine.solve_tour
    if on:
        engine.solve_tour = tsp_previous.solve_tour
    try:
        yield
    finally:
        engine.solve_tour = kept


def _matrices(kc: KnowledgeCore, reqs: Sequence[PlanRequest]) -> list[tuple[list[list[float]], bool]]:
    """The cost matrices the planner hands its tour solver for these patrols (a fresh planner)."""
    got: list[tuple[list[list[float]], bool]] = []
    kept = engine.solve_tour

    def spy(mat: Any, closed: bool, rng: random.Random, **kw: Any) -> tsp.Tour:
        got.append(([list(r) for r in mat], closed))
        return kept(mat, closed, rng, **kw)

    engine.solve_tour = spy  # type: ignore[assignment]
    try:
        core = PlannerCore(ondemand=kc.ondemand)
        for r in reqs:
            core.plan(r)
    finally:
        engine.solve_tour = kept
    return got


def _solvers(kc: KnowledgeCore, req: PlanRequest, seed: int) -> dict[str, Any]:
    """Today's solver against the previous one on the patrol's and its less-one patrols' matrices."""
    core = PlannerCore(ondemand=kc.ondemand)
    mats = _matrices(kc, [req, *_new_patrols(core, req, 1000)])
    longer = shorter = looser = tighter = 0
    diffs, new_ms, old_ms = [], [], []
    for mat, closed in mats:
        t0 = time.perf_counter()
        new = tsp.solve_tour(mat, closed, random.Random(seed))
        new_ms.append(_ms(t0))
        t0 = time.perf_counter()
        old = tsp_previous.solve_tour(mat, closed, random.Random(seed))
        old_ms.append(_ms(t0))
        longer += new.cost > old.cost + 1e-6
        shorter += new.cost < old.cost - 1e-6
        looser += new.lower_bound < old.lower_bound - 1e-6
        tighter += new.lower_bound > old.lower_bound + 1e-6
        diffs.append(new.lower_bound - old.lower_bound)
    new_p50, old_p50 = statistics.median(new_ms), statistics.median(old_ms)
    return {"matrices": len(mats), "tours_longer": longer, "tours_shorter": shorter,
            "bounds_looser": looser, "bounds_tighter": tighter,
            "bound_diff_min_s": round(min(diffs), 3), "bound_diff_mean_s": round(statistics.mean(diffs), 3),
            "solver_p50_ms": round(new_p50, 2), "previous_solver_p50_ms": round(old_p50, 2),
            "solver_previous_over_new": round(old_p50 / new_p50, 2)}


def _in_process(kc: KnowledgeCore, req: PlanRequest, repeats: int) -> dict[str, Any]:
    core = PlannerCore(ondemand=kc.ondemand)
    doors = _doors(kc)
    first = core.plan(req)
    after: list[float] = []
    parts: dict[str, list[float]] = {}
    for i in range(repeats):
        kc.apply(_change(i, doors))
        t0 = time.perf_counter()
        reply = core.plan(req)
        after.append(_ms(t0))
        for k, x in (reply.timings_ms or {}).items():
            parts.setdefault(k, []).append(x)
    warm = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        core.plan(req)
        warm.append(_ms(t0))
    new = []
    for other in _new_patrols(core, req, repeats):
        t0 = time.perf_counter()
        core.plan(other)
        new.append(_ms(t0))
    kairos = []
    kreq = PlanRequest(**{**req.__dict__, "backend": "kairos"})
    kr = core.plan(kreq)
    for _ in range(max(1, repeats // 3)):
        t0 = time.perf_counter()
        kr = core.plan(kreq)
        kairos.append(_ms(t0))
    after_p50 = statistics.median(after)
    row: dict[str, Any] = {
        "status": first.status.value, "behaviors": len(first.behaviors),
        "tour_s": round(first.duration, 2), "lower_bound_s": round(first.lower_bound or 0.0, 2),
        "gap_to_lower_bound_pct": round(100 * (first.duration / (first.lower_bound or first.duration) - 1), 2),
        "target_tour_s": TARGET_TOUR_S, "tour_target_met": first.duration <= TARGET_TOUR_S + 1e-9,
        "after_change_p50_ms": round(after_p50, 2),
        **{f"after_change_{k}_ms": round(statistics.median(x), 2) for k, x in parts.items()},
        "warm_p50_ms": round(statistics.median(warm), 2),
        "new_tour_p50_ms": round(statistics.median(new), 2),
        **_steps(core, req, max(5, repeats // 3)),
        "kairos_ms": round(statistics.median(kairos), 1), "kairos_status": kr.status.value,
        "kairos_request_over_tosm_after_change": round(statistics.median(kairos) / after_p50, 2),
    }
    if kr.behaviors and first.duration:
        row["kairos_tour_over_tosm"] = round(kr.duration / first.duration, 3)
    return row


def _bus_plan(session: Any, keys: Keys, req: PlanRequest) -> PlanReply:
    (r,) = list(session.get(keys.plan, payload=encode(req), encoding=zenoh.Encoding("application/msgpack"),
                            timeout=30))
    return decode(r.ok.payload.to_bytes(), PlanReply)


def _over_zenoh(req: PlanRequest, repeats: int, previous: bool = False) -> dict[str, Any]:
    """The request over Zenoh; with `previous`, the planner runs the solver before its fast path."""
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    doors = _doors(kc)
    keys = Keys("benchpatrol")
    floor_key = "benchpatrol/floor"
    ep = f"tcp/127.0.0.1:{free_port()}"
    with (_previous_solver(previous), open_session(ZenohSettings(listen=(ep,))) as svc,
          open_session(ZenohSettings(connect=(ep,))) as cli):
        handles = knowledge_setup(kc, keys)(svc, "k") + planner_setup(keys)(svc, "p")
        echo = svc.declare_queryable(floor_key, lambda q: q.reply(floor_key, b""))
        for key in (keys.plan, keys.update, floor_key):
            wait_queryable(cli, key)
        floor = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            list(cli.get(floor_key, timeout=10))
            floor.append(_ms(t0))
        _bus_plan(cli, keys, req)
        warm, after = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            _bus_plan(cli, keys, req)
            warm.append(_ms(t0))
        for i in range(repeats):
            list(cli.get(keys.update, payload=encode(_change(i, doors)), timeout=10))
            t0 = time.perf_counter()
            reply = _bus_plan(cli, keys, req)
            after.append(_ms(t0))
        new = []
        for other in _new_patrols(PlannerCore(ondemand=kc.ondemand), req, repeats):
            t0 = time.perf_counter()
            _bus_plan(cli, keys, other)
            new.append(_ms(t0))
        echo.undeclare()
        for h in handles:
            h.undeclare()
    floor_p50 = _pct(floor, 0.5)
    return {"status": reply.status.value, "bus_floor_p50_ms": round(floor_p50, 2),
            "warm_p50_ms": round(_pct(warm, 0.5), 2), "warm_p90_ms": round(_pct(warm, 0.9), 2),
            "after_change_p50_ms": round(_pct(after, 0.5), 2), "after_change_p90_ms": round(_pct(after, 0.9), 2),
            "new_tour_p50_ms": round(_pct(new, 0.5), 2), "new_tour_p99_ms": round(_pct(new, 0.99), 2),
            "new_tours": len(new), "target_p50_ms": TARGET_P50_MS,
            "warm_target_met": _pct(warm, 0.5) < TARGET_P50_MS,
            "after_change_target_met": _pct(after, 0.5) < TARGET_P50_MS,
            "new_tour_target_met": _pct(new, 0.5) < TARGET_P50_MS,
            "warm_over_bus_floor": round(_pct(warm, 0.5) / floor_p50, 1),
            "after_change_over_bus_floor": round(_pct(after, 0.5) / floor_p50, 1)}


def run(quick: bool = False) -> dict[str, Any]:
    repeats = 7 if quick else 25
    req = next(s for s in SCENARIOS if s.name == "patrol").request
    progress.total(4)
    progress.step("paper patrol in process")
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    out = {"in_process": _in_process(kc, req, repeats)}
    progress.step("tour solver against the previous one")
    out["solver"] = _solvers(kc, req, PlannerCore(ondemand=kc.ondemand).seed)
    progress.step("paper patrol over Zenoh")
    out["over_zenoh"] = _over_zenoh(req, repeats)
    progress.step("new patrols over Zenoh, previous solver")
    prev = _over_zenoh(req, repeats, previous=True)
    out["over_zenoh"].update({
        "previous_solver_new_tour_p50_ms": prev["new_tour_p50_ms"],
        "previous_solver_new_tour_p99_ms": prev["new_tour_p99_ms"],
        "new_tour_p50_previous_over_new": round(prev["new_tour_p50_ms"] / out["over_zenoh"]["new_tour_p50_ms"], 2)})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    for name, row in run(args.quick).items():
        print(f"{name:<12} {json.dumps(row)}")


if __name__ == "__main__":
    main()
