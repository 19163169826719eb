"""The benchmark report, from the results of `python -m bench`: Markdown tables (a benchmark's own
`report()` text where it has one, its figures as tables where it has not) and an SVG plot of how
costs grow with the map (bench/plot.py, no plotting library)."""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

from .scopes import scope_table

__all__ = ["write_report"]


def _get(results: dict[str, Any], name: str) -> Any:
    b = results["benches"].get(name)
    return b["result"] if b and b.get("ok") else None


def _tables_section() -> list[str]:
    from tosmnav.tables import PAPER_TABLE4, PAPER_TABLE5, compute

    tb, t4, t5, totals = compute("paper")
    ours4 = {**tb, "objects": t4.objects, "places": t4.places, "robots": t4.robots,
             "object property assertions": t4.object_property_assertions,
             "data property assertions": t4.data_property_assertions}
    lines = ["## Table 4 and Table 5 (paper's experiment site)", "", "| Table 4 | ours | paper |", "|---|---|---|"]
    lines += [f"| {k} | {ours4[k]} | {PAPER_TABLE4[k]} |" for k in PAPER_TABLE4]
    lines += ["", "| robot | canWorkingAt (i) | canNotGoThrough | objects | places | total relationships |",
              "|---|---|---|---|---|---|"]
    for r, c in sorted(t5.items()):
        p = PAPER_TABLE5[r]
        lines.append(f"| {r} | {c.can_working_at} ({p[1]}) | {c.can_not_go_through} ({p[2]}) | {c.objects} ({p[3]}) "
                     f"| {c.places} ({p[4]}) | {totals[r]} ({p[5]}) |")
    lines += ["", "Ours (paper). Where they differ, `services/knowledge/data/README.md` says why.", ""]
    return lines


def _figure9_section(sc: Any) -> list[str]:
    if not sc:
        return ["## Figure 9: not measured (bench_scenarios failed or was not run)", ""]
    lines = ["## Figure 9: the paper's scenarios", "",
             "| scenario | behaviors (paper) | duration s (paper) | in-process warm query (cache hit) / problem / planning "
             "/ validation ms | query from nothing / fresh planner's whole request ms "
             "| paper query / problem / planning ms | over Zenoh warm p50 / p90 ms | after a map change p50 ms "
             "| paper total ms | Kairos whole request ms (ours), duration ratio |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    notes: list[str] = []
    for site, rows in sc.items():
        for name, r in rows.items():
            if "behaviors" not in r:
                continue
            pm = " / ".join(str(int(x)) for x in r["paper_ms"]) if r.get("paper_ms") else "—"
            gap = f" (gap to lower bound {r['gap_to_lower_bound_pct']} %)" if r.get("gap_to_lower_bound_pct") else ""
            lines.append(
                f"| {site}/{name} | {r['behaviors']} ({r.get('paper_behaviors') or '—'}) | {r['duration_s']}{gap} "
                f"({r.get('paper_duration_s') or '—'}) | {r.get('query_ms', 0):.2f} / {r.get('problem_ms', 0):.2f} / "
                f"{r.get('planning_ms', 0):.2f} / {r.get('validation_ms', 0):.2f} | "
                f"{r.get('query_from_nothing_ms', '—')} / {r.get('request_fresh_planner_ms', '—')} | {pm} | "
                f"{r.get('bus_warm_p50_ms', '—')} / {r.get('bus_warm_p90_ms', '—')} | {r.get('bus_cold_p50_ms', '—')} | "
                f"{r.get('paper_total_ms', '—')} | {r.get('kairos_ms', '—')} ({r.get('request_ms', 0):.2f}), "
                f"{r.get('kairos_duration_ratio', '—')} |")
        for task in ("guidance", "delivery"):
            x = rows.get(task) if site == "x100" else None
            if x:
                verdict = "met" if x.get("met", x["bus_warm_p50_ms"] < x["target_ms"]) else "MISSED"
                notes.append(f"On the generated 100x map ({x['places']} places for the robot), a {task} over Zenoh "
                             f"(status {x['status']}): warm p50 {x['bus_warm_p50_ms']} ms (target {x['target_ms']} ms: "
                             f"{verdict}); right after a map change p50 {x['bus_after_map_change_p50_ms']} ms.")
        if "replan_after_block" in rows:
            rb = rows["replan_after_block"]
            notes.append(f"Re-plan after road3 is blocked ({site}; map update + new plan over Zenoh): p50 "
                         f"{rb['update_plus_plan_p50_ms']} ms, p90 {rb['p90_ms']} ms.")
    lines += ["", *notes, "", "Warm: the planner holds the robot's on-demand database of this map revision; cold: the request "
              "right after a map change, so the database is fetched from the knowledge service again. "
              "Fast Downward (optional `up-fast-downward`, GPL) is measured in bench_planner, on the cost "
              "compilation of the same PDDL.", ""]
    return lines


def _scaling_plot(results: dict[str, Any], out: Path) -> str | None:
    from .plot import line_chart

    series: list[tuple[str, list[tuple[float, float]]]] = []
    rz = _get(results, "bench_reasoning")
    if rz:
        series.append(("materialisation (rule engine)", [(s["asserted"], s["materialise_ms"]) for s in rz["sites"]]))
    kn = _get(results, "bench_knowledge")
    if kn:
        sizes = [r for r in kn.values() if "asserted" in r]  # the sites, not the pause figures
        series.append(("on-demand database from nothing", [(r["asserted"], r["ondemand_cold_ms"]) for r in sizes]))
        series.append(("SPARQL on-demand bundle (Oxigraph)", [(r["asserted"], r["sparql_bundle_ms"]) for r in sizes]))
        rdf = [(r["asserted"], r["rdflib_bundle_ms"]) for r in sizes if "rdflib_bundle_ms" in r]
        if rdf:
            series.append(("same bundle on rdflib", rdf))
    pl = _get(results, "bench_planner")
    if pl:
        pts = [(r["places"] * 20, r["tosm"]["planning_ms"] + r["tosm"].get("problem_ms", 0))
               for k, r in pl.items() if k.endswith("p2p_floors")]
        if pts:
            series.append(("point-to-point plan (x: 20 facts per place)", pts))
    if not series:
        return None
    svg = line_chart(series, title="How costs grow with the map", x_label="map size (asserted facts)",
                     y_label="ms (median)", hlines=[("paper: Pellet 1346 ms", 1346.0)])
    path = out / "scaling.svg"
    path.write_text(svg, encoding="utf-8")
    return path.name


# ------------------------------------------------------------------ a benchmark's figures as tables

def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float, str))


def _cell(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)) and all(_scalar(x) for x in v):
        v = ", ".join(_cell(x) for x in v)
    text = str(v).replace("|", "\\|").replace("\n", " ")
    return text if len(text) <= 80 else text[:77] + "..."


def _flat(d: dict[str, Any], prefix: str = "", depth: int = 0) -> dict[str, Any]:
    """Scalars (and short lists of them) of a dict, nested dicts' as `a.b`, two levels deep."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if _scalar(v) or (isinstance(v, list) and len(v) <= 6 and all(_scalar(x) for x in v)):
            out[f"{prefix}{k}"] = v
        elif isinstance(v, dict) and depth < 1:
            out.update(_flat(v, f"{prefix}{k}.", depth + 1))
    return out


def _table(rows: dict[str, dict[str, Any]], head: str, width: int = 9) -> list[str]:
    """One Markdown table per `width` columns, the row names repeated."""
    cols: list[str] = []
    for r in rows.values():
        cols += [c for c in r if c not in cols]
    lines: list[str] = []
    for i in range(0, len(cols), width):
        part = cols[i:i + width]
        lines += [f"| {head} | " + " | ".join(part) + " |", "|---" * (len(part) + 1) + "|"]
        lines += [f"| {name} | " + " | ".join(_cell(r.get(c)) for c in part) + " |" for name, r in rows.items()]
        lines.append("")
    return lines


def _short(v: Any) -> bool:
    return _scalar(v) or (isinstance(v, list) and len(v) <= 6 and all(_scalar(x) for x in v))


def figures(obj: Any, title: str = "", level: int = 3) -> list[str]:
    """A result as tables: cases with the same figures are one table (a row each), a dict's own
    figures a two-column table, a list of records a table with a row each; the rest subsections."""
    if isinstance(obj, list) and obj and all(isinstance(x, dict) for x in obj):
        return _table({str(i + 1): _flat(x) for i, x in enumerate(obj)}, "#")
    if not isinstance(obj, dict):
        return [_cell(obj), ""]
    lines: list[str] = []
    if len(obj) > 1 and all(isinstance(v, dict) and v for v in obj.values()):
        flats = {k: _flat(v) for k, v in obj.items()}
        common = set.intersection(*(set(f) for f in flats.values()))
        if common and all(2 * len(common) >= len(f) for f in flats.values()):  # alike: one table
            lines += _table(flats, "case")
            for k, v in obj.items():  # what the rows could not hold
                for kk, vv in v.items():
                    if isinstance(vv, (dict, list)) and vv and not any(c.startswith(f"{kk}.") or c == kk
                                                                       for c in flats[k]) and level <= 5:
                        lines += [f"{'#' * level} {title}{k} / {kk}", "", *figures(vv, "", level + 1)]
            return lines
    own = {k: v for k, v in obj.items() if _short(v)}
    if own:
        lines += ["| figure | value |", "|---|---|", *[f"| {k} | {_cell(v)} |" for k, v in own.items()], ""]
    for k, v in obj.items():
        if k not in own and isinstance(v, (dict, list)) and v and level <= 5:
            lines += [f"{'#' * level} {title}{k}", "", *figures(v, f"{title}{k} / ", level + 1)]
    return lines


def write_report(results: dict[str, Any], modules: list[tuple[str, Any]], out: Path) -> Path:
    lines = ["# tosmnav benchmark report", "",
             f"Run {results['started']}, {'quick' if results['quick'] else 'full'} mode, {os.cpu_count()} cores, "
             f"Python {platform.python_version()}. Every figure is measured in this run; ratios compare against "
             "peers measured in the same run or the paper's published figures.", ""]
    lines += scope_table()
    lines += ["| benchmark | status | seconds |", "|---|---|---|"]
    for name, b in results["benches"].items():
        lines.append(f"| {name} | {'ok' if b['ok'] else 'FAILED: ' + b['error'][:120]} | {b['seconds']} |")
    lines.append("")
    try:
        lines += _tables_section()
    except Exception as exc:  # noqa: BLE001 - the report still shows the rest
        lines += [f"Tables could not be computed: {exc!r}", ""]
    lines += _figure9_section(_get(results, "bench_scenarios"))
    plot = _scaling_plot(results, out)
    if plot:
        lines += ["## How costs grow with map size (1x, 10x, 100x)", "", f"![scaling]({plot})", ""]
    for name, mod in modules:
        res = _get(results, name)
        if res is None:
            continue
        text_fn = getattr(mod, "report", None) or getattr(mod, "_report", None)
        lines += [f"## {name}", ""]
        if text_fn is not None:
            try:
                lines += ["```", text_fn(res), "```", ""]
                continue
            except Exception:  # noqa: BLE001 - fall back to the figures as tables
                pass
        lines += figures(res)
    path = out / "REPORT.md"
    path.write_text("\n".join(lines))
    return path
