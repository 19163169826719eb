"""`tosmnav tables`: the paper's Table 4 and Table 5 beside ours, from the real reasoner's output."""

from __future__ import annotations

from services.knowledge import vocab as v
from services.knowledge.core import KnowledgeCore
from services.knowledge.sitegen.counts import RobotCounts, Table4, table4, table5
from services.knowledge.sites import resolve_site

__all__ = ["tbox_counts", "compute", "print_tables", "PAPER_TABLE4", "PAPER_TABLE5"]

PAPER_TABLE4 = {"classes": 63, "object properties": 13, "data properties": 32, "objects": 114, "places": 152,
                "robots": 4, "object property assertions": 432, "data property assertions": 2096}
PAPER_TABLE4_SKKU = {"objects": 20, "places": 62, "robots": 1, "object property assertions": 826,
                     "data property assertions": 531}
PAPER_TABLE5 = {  # canWorkingAt (a), canWorkingAt (i), canNotGoThrough, objects, places, total relationships
    "nrlab04_1": (("building1", "outdoor1"), 138, 2, 114, 152, 1924),
    "kirobot1": (("building1",), 95, 1, 94, 110, 1572),
    "nrlab02_1": (("building1",), 95, 2, 94, 110, 1573),
    "smartcookie1": (("outdoor1",), 43, 0, 20, 42, 255),
}


def tbox_counts(core: KnowledgeCore) -> dict[str, int]:
    tbox = [t for t in core.triples_of(v.G_TBOX)]
    kinds = {"classes": v.OWL + "Class", "object properties": v.OWL + "ObjectProperty",
             "data properties": v.OWL + "DatatypeProperty"}
    return {name: sum(1 for s, p, o in tbox if p == v.RDF_TYPE and o == iri and s.startswith(v.NS))
            for name, iri in kinds.items()}


def compute(site: str) -> tuple[dict[str, int], Table4, dict[str, RobotCounts], dict[str, int]]:
    core = KnowledgeCore(resolve_site(site).turtle, site_name=site)
    tbox = {t for t in core.triples_of(v.G_TBOX)}
    abox = [t for t in core.asserted() if t not in tbox]
    t5 = table5(abox, core.inferred())
    totals = {r: core.ondemand(r).relationships for r in t5}
    return tbox_counts(core), table4(abox, core.inferred()), t5, totals


def _cmp(ours: int, paper: int | None) -> str:
    if paper is None:
        return f"{ours}"
    dev = 100.0 * (ours - paper) / paper if paper else 0.0
    return f"{ours} ({paper}, {dev:+.0f} %)" if ours != paper else f"{ours} (= {paper})"


def print_tables(site: str) -> int:
    tb, t4, t5, totals = compute(site)
    paper4 = PAPER_TABLE4 if site == "paper" else PAPER_TABLE4_SKKU if site == "skku" else {}
    print(f"Table 4 — metric information of the semantic database ({site}): ours (paper, deviation)")
    rows = {**tb, "objects": t4.objects, "places": t4.places, "robots": t4.robots,
            "object property assertions": t4.object_property_assertions,
            "data property assertions": t4.data_property_assertions}
    for name, ours in rows.items():
        print(f"  {name:<28} {_cmp(ours, paper4.get(name))}")
    print(f"\nTable 5 — on-demand database per robot ({site}): ours (paper)")
    head = ["robot", "canWorkingAt (a)", "canWorkingAt (i)", "canNotGoThrough", "objects", "places", "total"]
    print("  " + "  ".join(f"{h:<22}" for h in head))
    worst = 0
    for robot, c in sorted(t5.items()):
        p = PAPER_TABLE5.get(robot) if site == "paper" else None
        cells = [robot, ", ".join(c.can_working_at_asserted) + (f" ({', '.join(p[0])})" if p else ""),
                 _cmp(c.can_working_at, p[1] if p else None), _cmp(c.can_not_go_through, p[2] if p else None),
                 _cmp(c.objects, p[3] if p else None), _cmp(c.places, p[4] if p else None),
                 _cmp(totals[robot], p[5] if p else None)]
        print("  " + "  ".join(f"{x:<22}" for x in cells))
        if p:
            worst += sum(int(a != b) for a, b in zip((c.can_working_at, c.can_not_go_through, c.objects, c.places),
                                                     p[1:5], strict=True))
    if site == "paper":
        print("\n  Where ours differs, services/knowledge/data/README.md says why (the paper's counts cannot all"
              " hold under one definition).")
    return 0
