"""Reasoning benchmark: the rule engine against Pellet and the paper's 1346 ms.

    python -m bench.bench_reasoning [--quick]

Full materialisation (Reasoner construction from T-box + A-box triples, parsing excluded; the
support counts that updates need are built by the first update, reported apart as first_update_ms)
and incremental updates (median of N) on the paper site and the generated 10x / 100x sites; Pellet
(through owlready2, in a child process with a time limit) on 1x and, unless --quick, 10x, with its
closure compared to ours; and an independent SPARQL fixpoint of the ontology's axioms and rules
(`services/knowledge/fixpoint.py`) on 1x, 10x and, unless --quick, 100x, compared the same way.
`run(quick)` returns the numbers as a dict for the benchmark report (bench/report.py).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench import owlref, progress
from services.knowledge.fixpoint import compare, fixpoint_closure
from services.knowledge.reasoner import Reasoner
from services.knowledge.reasoner.rdfio import parse_turtle
from services.knowledge.sites import resolve_site
from services.knowledge.terms import Lit, Triple, lit
from services.knowledge.vocab import (
    ASSIGNED_TASK_AT,
    DOOR_STATE,
    IS_CONNECTED_TO,
    IS_INSIDE_OF,
    IS_LEAF_PLACE,
)

PAPER_MS = 1346.0
TARGET_MATERIALISE_MS = 20.0
TARGET_UPDATE_MS = 1.0
TARGET_LEAF_RATIO = 5.0  # the leaf-place move at 100x costs less than 5x its cost at 1x
TBOX = Path(__file__).resolve().parents[1] / "services" / "knowledge" / "ontology" / "tosm.ttl"


def _median_ms(fn: Callable[[], object], n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def _updates(r: Reasoner) -> dict[str, tuple[list[Triple], list[Triple]]]:
    """Typical map/task changes as (forward, backward) pairs of (add, remove), picked from the site."""
    asserted = sorted(r.asserted(), key=repr)
    out: dict[str, tuple[list[Triple], list[Triple]]] = {}
    task = next((t for t in asserted if t[1] == ASSIGNED_TASK_AT), None)
    if task:
        value = task[2].value() if isinstance(task[2], Lit) else None
        moved = (float(value) + 9.5) % 24.0 if isinstance(value, (int, float)) else 21.0
        out["task time moves (Rules 2-3)"] = ([(task[0], task[1], lit(moved))], [task])
    door = next((t for t in asserted if t[1] == DOOR_STATE), None)
    if door:
        out["door state changes"] = ([(door[0], door[1], lit("closed"))], [door])
    link = next((t for t in asserted if t[1] == IS_CONNECTED_TO), None)
    if link:
        out["isConnectedTo removed"] = ([], [link])
    leaves = {t[0] for t in asserted if t[1] == IS_LEAF_PLACE and t[2] == lit(True)}
    inside = next((t for t in asserted if t[1] == IS_INSIDE_OF and t[0] in leaves), None)
    if inside:
        out["leaf place leaves its floor (closure + Rule 1)"] = ([], [inside])
    return out


def _bench_site(name: str, tbox: list[Triple], n_mat: int, n_upd: int) -> dict[str, Any]:
    t0 = time.perf_counter()
    abox = parse_turtle(resolve_site(name).turtle)
    parse_ms = (time.perf_counter() - t0) * 1e3
    triples = tbox + abox
    r = Reasoner(triples)
    res: dict[str, Any] = {
        "site": name, "triples": len(triples), "asserted": len(r.asserted()), "inferred": len(r.inferred()),
        "parse_ms": round(parse_ms, 1), "rules": [x.label for x in r.rules],
        "materialise_ms": round(_median_ms(lambda: Reasoner(triples), n_mat), 3), "updates": {},
    }
    ups = _updates(r)
    if ups:  # the first update of a fresh reasoner also counts the support of the asserted facts
        fresh = Reasoner(triples)
        add, rem = next(iter(ups.values()))
        t0 = time.perf_counter()
        fresh.apply(add=add, remove=rem)
        res["first_update_ms"] = round((time.perf_counter() - t0) * 1e3, 3)
    for label, (add, rem) in ups.items():
        times = []
        changed = 0
        for i in range(n_upd):
            a, b = (add, rem) if i % 2 == 0 else (rem, add)
            t0 = time.perf_counter()
            d = r.apply(add=a, remove=b)
            times.append((time.perf_counter() - t0) * 1e3)
            changed = max(changed, len(d.added) + len(d.removed))
        res["updates"][label] = {"median_ms": round(statistics.median(times), 4), "inferred_changed": changed}
    return res


def _fixpoint(name: str, tbox: list[Triple]) -> dict[str, Any]:
    """Our closure against the naive SPARQL fixpoint of the ontology's axioms and rules."""
    turtle = resolve_site(name).turtle
    t0 = time.perf_counter()
    theirs, rounds = fixpoint_closure(TBOX.read_text(encoding="utf-8"), turtle)
    seconds = time.perf_counter() - t0
    r = Reasoner(tbox + parse_turtle(turtle))
    ours = owlref.engine_facts(r, r.schema)
    only_ours, only_theirs = compare(ours, owlref.individual_facts(theirs, r.schema))
    return {"site": name, "facts": len(ours), "closure_equal": not only_ours and not only_theirs,
            "only_ours": len(only_ours), "only_fixpoint": len(only_theirs), "rounds": rounds,
            "fixpoint_s": round(seconds, 1)}


def run(quick: bool = False) -> dict[str, Any]:
    tbox = parse_turtle(TBOX.read_text(encoding="utf-8"))
    sizes = [("paper", 21 if quick else 51, 41 if quick else 201), ("x10", 5 if quick else 11, 21 if quick else 101)]
    if not quick:
        sizes.append(("x100", 3, 21))
    out: dict[str, Any] = {"paper_pellet_ms": PAPER_MS, "sites": []}
    pellet_sites = [("paper", 600.0)] + ([] if quick else [("x10", 900.0)])
    progress.total(len(sizes) + len(pellet_sites))
    for name, n_mat, n_upd in sizes:
        progress.step(f"materialise and update {name}")
        out["sites"].append(_bench_site(name, tbox, n_mat, n_upd))
    pellet = []
    for name, timeout in pellet_sites:
        progress.step(f"Pellet {name}")
        triples = tbox + parse_turtle(resolve_site(name).turtle)
        run_ = owlref.run_pellet(triples, timeout_s=timeout, java_memory_mb=6000)
        entry: dict[str, Any] = {"site": name, "status": run_.status.value, "seconds": round(run_.seconds, 2),
                                    "reason": run_.reason}
        if run_.facts:
            r = Reasoner(triples)
            ours = owlref.engine_facts(r, r.schema)
            entry["closure_equal"] = ours == run_.facts
            entry["only_ours"], entry["only_pellet"] = len(ours - run_.facts), len(run_.facts - ours)
        pellet.append(entry)
    out["pellet"] = pellet
    out["fixpoint"] = [_fixpoint(name, tbox) for name in (("paper", "x10") if quick else ("paper", "x10", "x100"))]
    leaf = "leaf place leaves its floor (closure + Rule 1)"
    by_site = {x["site"]: x["updates"].get(leaf, {}).get("median_ms") for x in out["sites"]}
    big = "x100" if by_site.get("x100") else "x10"
    if by_site.get("paper") and by_site.get(big):
        out["leaf_move"] = {"site": big, "ratio_over_paper": round(by_site[big] / by_site["paper"], 2),
                            "target_ratio": TARGET_LEAF_RATIO}
    return out


def _report(res: dict[str, Any]) -> str:
    lines = ["Reasoning benchmark (median wall ms)", ""]
    pellet_ms = {p["site"]: p["seconds"] * 1e3 for p in res["pellet"] if p["status"] == "ok"}
    lines.insert(1, "ours: in process, the Reasoner built from parsed triples (parsing apart); Pellet here: a child "
                    "process (JVM start, load, reason), set against our parse + materialise; the paper's Pellet: "
                    "its published figure, another machine")
    for s in res["sites"]:
        mat = s["materialise_ms"]
        whole = mat + s["parse_ms"]
        vs = (f", Pellet's child process here {pellet_ms[s['site']]:.0f} ms over our parse + materialise "
              f"{whole:.0f} ms = {pellet_ms[s['site']] / whole:.0f}x") if s["site"] in pellet_ms else ""
        # the paper's figure is for its 1x map: set against ours on that map only
        paper = f"the paper's Pellet {PAPER_MS:.0f} ms on its map = {PAPER_MS / mat:.0f}x" if s["site"] == "paper" else ""
        ok = "" if s["site"] != "paper" else f"  [target < {TARGET_MATERIALISE_MS:.0f} ms: {'met' if mat < TARGET_MATERIALISE_MS else 'MISSED'}]"
        lines.append(f"{s['site']}: {s['asserted']} asserted -> {s['inferred']} inferred; materialise {mat:.2f} ms"
                     f"{' (' + (paper + vs).lstrip(', ') + ')' if paper or vs else ''}{ok}; first update "
                     f"{s.get('first_update_ms', float('nan')):.2f} ms (builds the support counts)")
        for label, u in s["updates"].items():
            flag = "" if s["site"] != "paper" else f"  [target < {TARGET_UPDATE_MS:g} ms: {'met' if u['median_ms'] < TARGET_UPDATE_MS else 'MISSED'}]"
            lines.append(f"    update {label}: {u['median_ms']:.3f} ms ({u['inferred_changed']} inferred facts change){flag}")
    lm = res.get("leaf_move")
    if lm:
        lines.append(f"leaf-place move on {lm['site']} over the paper map: x{lm['ratio_over_paper']} "
                     f"[target < {lm['target_ratio']:g}x: {'met' if lm['ratio_over_paper'] < lm['target_ratio'] else 'MISSED'}]")
    for f in res.get("fixpoint", ()):
        lines.append(f"SPARQL fixpoint {f['site']}: closure equal to ours: {f['closure_equal']} ({f['facts']} facts, "
                     f"only ours {f['only_ours']}, only the fixpoint's {f['only_fixpoint']}; {f['rounds']} rounds, "
                     f"{f['fixpoint_s']} s)")
    lines.append("")
    for p in res["pellet"]:
        extra = f", closure equal to ours: {p.get('closure_equal')}" if "closure_equal" in p else ""
        lines.append(f"Pellet {p['site']}: {p['status']} in {p['seconds']:.1f} s{extra} {p['reason']}".rstrip())
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="paper + 10x only, fewer repetitions, Pellet on 1x only")
    ap.add_argument("--json", type=Path, help="also write the results to this file")
    args = ap.parse_args()
    res = run(args.quick)
    print(_report(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
