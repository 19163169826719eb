"""The paper's scenarios (section 5.3, 5.4; Listings 1–2; Figures 8–9) as data, and their printout."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

from schemas import ErrorCode, PlanReply, PlanRequest, TaskKind, TosmError

__all__ = ["Scenario", "SCENARIOS", "LISTING_1", "LISTING_2", "print_scenarios", "plan_all", "format_row"]

LISTING_1: tuple[tuple[str, ...], ...] = (
    ("get_stuff", "nrlab04_1", "stuff1"),
    ("goto_place", "nrlab04_1", "corridor11", "corridor14"),
    ("goto_place_through_doorway", "nrlab04_1", "corridor14", "corridor17", "doorway114"),
    ("goto_place_through_doorway", "nrlab04_1", "corridor17", "sidewalk1", "doorway121"),
    ("goto_place", "nrlab04_1", "sidewalk1", "sidewalk2"),
    ("goto_place", "nrlab04_1", "sidewalk2", "sidewalk3"),
    ("goto_place", "nrlab04_1", "sidewalk3", "sidewalk4"),
    ("move_floor_using_elevator", "nrlab04_1", "sidewalk4", "corridor35", "doorway113", "doorway317", "elevator2"),
    ("goto_place", "nrlab04_1", "corridor35", "corridor39"),
    ("goto_place", "nrlab04_1", "corridor39", "corridor31"),
    ("goto_place", "nrlab04_1", "corridor31", "corridor32"),
    ("give_stuff", "nrlab04_1", "stuff1"),
)
LISTING_2: tuple[tuple[str, ...], ...] = (
    ("get_stuff", "kirobot1", "stuff1"),
    ("goto_place", "kirobot1", "corridor11", "corridor13"),
    ("goto_place", "kirobot1", "corridor13", "corridor16"),
    ("goto_place", "kirobot1", "corridor16", "corridor15"),
    ("move_floor_using_elevator", "kirobot1", "corridor15", "corridor35", "doorway115", "doorway317", "elevator2"),
    ("goto_place", "kirobot1", "corridor35", "corridor39"),
    ("goto_place", "kirobot1", "corridor39", "corridor31"),
    ("goto_place", "kirobot1", "corridor31", "corridor32"),
    ("give_stuff", "kirobot1", "stuff1"),
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Scenario:
    name: str
    title: str
    site: str
    request: PlanRequest
    paper_behaviors: int | None = None
    paper_duration: float | None = None
    paper_ms: tuple[float, float, float] | None = None  # query, problem file, planning (Figure 9)
    expected: tuple[tuple[str, ...], ...] | None = None  # exact behaviors, where the paper lists them
    blocked_after: str | None = None  # a place that gets blocked during execution (Figure 8)
    replan_from: str | None = None


def _req(**kw: object) -> PlanRequest:
    return PlanRequest(**kw)  # type: ignore[arg-type]


SCENARIOS: tuple[Scenario, ...] = (
    Scenario(name="listing1", title="Listing 1: nrlab04_1 delivers stuff1 corridor11 -> corridor32", site="paper",
             request=_req(robot="nrlab04_1", task=TaskKind.DELIVERY, stuff="stuff1", goal="corridor32",
                          start="corridor11", pickup="corridor11"),
             paper_behaviors=12, expected=LISTING_1),
    Scenario(name="listing2", title="Listing 2: kirobot1, the same task indoors", site="paper",
             request=_req(robot="kirobot1", task=TaskKind.DELIVERY, stuff="stuff1", goal="corridor32",
                          start="corridor11", pickup="corridor11"),
             paper_behaviors=9, expected=LISTING_2),
    Scenario(name="delivery", title="Delivery: nrlab04_1 corridor32 -> road17 (5.3.1)", site="paper",
             request=_req(robot="nrlab04_1", task=TaskKind.DELIVERY, stuff="stuff1", goal="road17",
                          start="corridor32", pickup="corridor32"),
             paper_behaviors=16, paper_duration=563.0, paper_ms=(348.0, 622.0, 49.0),
             blocked_after="road3", replan_from="road2"),
    Scenario(name="guidance", title="Guidance: kirobot1 corridor32 -> corridor11 (5.3.2)", site="paper",
             request=_req(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor11", start="corridor32"),
             paper_behaviors=7, paper_duration=172.0, paper_ms=(280.0, 430.0, 36.0)),
    Scenario(name="surveillance", title="Surveillance: nrlab02_1 inspects corridor38, corridor39, returns (5.3.3)",
             site="paper",
             request=_req(robot="nrlab02_1", task=TaskKind.SURVEILLANCE, places=("corridor38", "corridor39"),
                          return_home=True),
             paper_behaviors=12, paper_duration=259.0, paper_ms=(285.0, 442.0, 42.0)),
    Scenario(name="patrol", title="Patrol: smartcookie1 checks every leaf place of outdoor1 from road1 (5.3.4)",
             site="paper",
             request=_req(robot="smartcookie1", task=TaskKind.PATROL, region="outdoor1", start="road1",
                          return_home=True),
             paper_behaviors=53, paper_duration=626.0, paper_ms=(122.0, 184.0, 1120.0)),
    Scenario(name="skku-coffee", title="SKKU: kirobot2 brings coffee1 from cafe1 to corridor717 (5.4)", site="skku",
             request=_req(robot="kirobot2", task=TaskKind.DELIVERY, stuff="coffee1", pickup="cafe1",
                          goal="corridor717", start="corridor717"),
             paper_behaviors=14, paper_duration=412.0, paper_ms=(232.0, 368.0, 73.0)),
)


def plan_all(plan: Callable[[PlanRequest], PlanReply], scenarios: tuple[Scenario, ...] = SCENARIOS
             ) -> list[tuple[Scenario, PlanReply, float]]:
    out = []
    for sc in scenarios:
        t0 = time.perf_counter()
        reply = plan(sc.request)
        out.append((sc, reply, (time.perf_counter() - t0) * 1e3))
    return out


def _paper(v: float | int | None, fmt: str = "{}") -> str:
    return "—" if v is None else fmt.format(v)


def format_row(sc: Scenario, reply: PlanReply, wall_ms: float) -> list[str]:
    """One row of `table`: ours beside the paper's figure in each pair of columns (fits 120 columns)."""
    t = reply.timings_ms or {}
    ours_ms = f"{t.get('query', 0):.1f}/{t.get('problem', 0):.1f}/{t.get('planning', 0):.1f}"
    paper_ms = "/".join(f"{x:.0f}" for x in sc.paper_ms) if sc.paper_ms else "—"
    match = ""
    if sc.expected is not None:
        match = "exact" if reply.behaviors == sc.expected else "DIFFERS"
    gap = f"{100 * (reply.duration / reply.lower_bound - 1):.1f} %" if reply.lower_bound else "—"
    return [sc.name, sc.request.robot, reply.status.value.removeprefix("solved_"),
            f"{len(reply.behaviors)} ({_paper(sc.paper_behaviors)})",
            f"{reply.duration:.0f} ({_paper(sc.paper_duration, '{:.0f}')})", gap,
            f"{ours_ms} ({paper_ms})", f"{wall_ms:.1f}", match]


HEADER = ["scenario", "robot", "solved", "behaviors", "seconds", "gap", "query/problem/plan ms", "req ms", "listing"]
LEGEND = ("(in parentheses: the paper's figure; gap: the plan's duration over its lower bound; "
          "req ms: the whole request)")


def table(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [HEADER, *rows]) for i in range(len(HEADER))]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()  # noqa: E731
    return "\n".join([line(HEADER), line(["-" * w for w in widths]), *(line(r) for r in rows), LEGEND])


def print_scenarios(only: list[str]) -> int:
    """Plan every scenario in-process (no bus) and print it beside the paper's figures."""
    from services.knowledge.core import KnowledgeCore
    from services.knowledge.sites import resolve_site
    from services.planner.core import PlannerCore

    unknown = sorted(set(only) - {s.name for s in SCENARIOS})
    if unknown:
        raise TosmError(f"no scenario {', '.join(unknown)}; known: {', '.join(s.name for s in SCENARIOS)}",
                        ErrorCode.BAD_REQUEST)
    chosen = tuple(s for s in SCENARIOS if not only or s.name in only)
    cores: dict[str, PlannerCore] = {}
    rows = []
    failed = 0
    for sc in chosen:
        if sc.site not in cores:
            kc = KnowledgeCore(resolve_site(sc.site).turtle, site_name=sc.site)
            cores[sc.site] = PlannerCore(ondemand=kc.ondemand)
        ((_, reply, ms),) = plan_all(cores[sc.site].plan, (sc,))
        rows.append(format_row(sc, reply, ms))
        failed += int(sc.expected is not None and reply.behaviors != sc.expected)
        failed += int(not reply.status.value.startswith("solved"))
        print(f"\n{sc.title}: {reply.status.value}, {len(reply.behaviors)} behaviors, {reply.duration:.1f} s")
        for i, b in enumerate(reply.behaviors, 1):
            print(f"  {i:3d} ({' '.join(b)})")
        if reply.reason:
            print(f"  reason: {reply.reason}")
    print()
    print(table(rows))
    return 1 if failed else 0
