"""The paper's scenarios on its own environments: Listings 1 and 2 exactly, optimality against an
independent shortest path, VAL on every plan, refusals and the lobby door at night."""

from __future__ import annotations

import heapq
import math
from functools import cache

import pytest

from schemas import OnDemandDatabase, PlanReply, PlanRequest, PlanStatus, TaskKind
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.core import PlannerCore, Prepared
from services.planner.pddl import domain_text, problem_text
from tests.planner.test_validate import _val
from tosmnav.scenarios import LISTING_1, LISTING_2, SCENARIOS, Scenario


@cache
def _cores(site: str) -> tuple[KnowledgeCore, PlannerCore]:
    kc = KnowledgeCore(resolve_site(site).turtle, site_name=site)
    return kc, PlannerCore(ondemand=kc.ondemand)


def _plan(sc: Scenario) -> PlanReply:
    return _cores(sc.site)[1].plan(sc.request)


@pytest.mark.parametrize("sc", SCENARIOS, ids=lambda s: s.name)
def test_every_scenario_is_solved_and_valid(sc: Scenario) -> None:
    reply = _plan(sc)
    assert reply.status.value.startswith("solved"), reply.reason
    assert reply.pddl_valid
    if sc.expected is not None:
        assert reply.behaviors == sc.expected
    if sc.paper_behaviors and sc.request.task is not TaskKind.PATROL:
        assert len(reply.behaviors) == sc.paper_behaviors
    if sc.paper_duration:
        assert abs(reply.duration - sc.paper_duration) / sc.paper_duration < 0.05


def test_listings_differ_by_robot_as_in_figure_5() -> None:
    assert LISTING_1 != LISTING_2
    l1 = _plan(SCENARIOS[0]).behaviors
    assert any(b[0] == "goto_place" and b[3].startswith("sidewalk") for b in l1)  # outdoors
    assert all("sidewalk" not in " ".join(b) for b in _plan(SCENARIOS[1]).behaviors)  # indoors


def _dijkstra(db: OnDemandDatabase, start: str, goal: str) -> float:
    """An independent shortest path over the robot's usable places (the brief's semantics)."""
    usable = set(db.can_working_at) - set(db.can_not_go_through)
    places = {p.name: p for p in db.places}
    closed = {o.inside for o in db.objects if o.state == "closed" and "AutomaticDoor" not in o.classes}
    usable -= closed
    kind = {n: ("doorway" if "Doorway" in places[n].classes else
                "elevator" if any(c.endswith("Elevator") for c in places[n].classes) else "node") for n in usable}
    nb: dict[str, set[str]] = {n: set() for n in usable}
    for a, b in db.connections:
        if a in usable and b in usable:
            nb[a].add(b)
            nb[b].add(a)

    def d(a: str, b: str) -> float:
        pa, pb = places[a], places[b]
        return math.hypot((pa.x or 0) - (pb.x or 0), (pa.y or 0) - (pb.y or 0))

    edges: dict[str, list[tuple[float, str]]] = {n: [] for n in usable if kind[n] == "node"}
    for a in edges:
        for b in nb[a]:
            if kind[b] == "node":
                edges[a].append((d(a, b) / db.velocity, b))
            elif kind[b] == "doorway":
                for c in nb[b]:
                    if c != a and kind.get(c) == "node":
                        edges[a].append(((d(a, b) + d(b, c)) / db.velocity, c))
                    elif kind.get(c) == "elevator":
                        for dw2 in nb[c]:
                            if dw2 != b and kind.get(dw2) == "doorway":
                                edges[a] += [(60.0, t) for t in nb[dw2] if t != a and kind.get(t) == "node"]
    best = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        cost, n = heapq.heappop(heap)
        if n == goal:
            return cost
        if cost > best.get(n, math.inf):
            continue
        for w, m in edges.get(n, ()):
            if cost + w < best.get(m, math.inf):
                best[m] = cost + w
                heapq.heappush(heap, (cost + w, m))
    return math.inf


@pytest.mark.parametrize(("robot", "start", "goal"), [
    ("kirobot1", "corridor32", "corridor11"), ("nrlab04_1", "corridor32", "road17"),
    ("nrlab02_1", "corridor31", "corridor16"), ("smartcookie1", "road1", "road17"),
    ("nrlab04_1", "road17", "corridor11")])
def test_point_to_point_duration_equals_the_shortest_path(robot: str, start: str, goal: str) -> None:
    kc, pc = _cores("paper")
    reply = pc.plan(PlanRequest(robot=robot, task=TaskKind.GUIDANCE, start=start, goal=goal))
    assert reply.status is PlanStatus.SOLVED_OPTIMAL, reply.reason
    # distances are rounded to 0.1 mm in the PDDL numbers (services/planner/model.py)
    assert abs(reply.duration - _dijkstra(kc.ondemand(robot), start, goal)) < 1e-3


@pytest.mark.parametrize("sc", [s for s in SCENARIOS if s.site == "paper"][:5], ids=lambda s: s.name)
def test_val_accepts_the_scenario_plans(sc: Scenario) -> None:
    kc, pc = _cores(sc.site)
    prep = pc.prepare(sc.request)
    assert isinstance(prep, Prepared), prep
    reply = pc.plan(sc.request)
    lines, t = [], 0.0
    for b in reply.plan:
        lines.append(f"{t:.3f}: ({b.behavior[0]} {' '.join(prep.names.pddl(a) for a in b.behavior[1:])}) "
                     f"[{b.duration:.4f}]")
        t += b.duration + 0.01
    out = _val(domain_text(), problem_text(prep.problem, prep.names), "\n".join(lines) + "\n")
    assert "Plan valid" in out, out[-2000:]


def test_a_robot_asked_to_go_where_it_cannot_work_is_refused() -> None:
    _kc, pc = _cores("paper")
    r = pc.plan(PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, start="corridor32", goal="road17"))
    assert r.status is PlanStatus.REFUSED and "road17" in r.reason and not r.behaviors
    r = pc.plan(PlanRequest(robot="smartcookie1", task=TaskKind.GUIDANCE, start="road1", goal="corridor11"))
    assert r.status is PlanStatus.REFUSED and "corridor11" in r.reason


def test_the_lobby_door_at_night() -> None:
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    pc = PlannerCore(ondemand=kc.ondemand)
    day = pc.plan(PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, start="corridor11", goal="corridor32",
                              assigned_at=10.0))
    assert any("doorway121" in b for b in day.behaviors)
    night = pc.plan(PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, start="corridor11", goal="corridor32",
                                assigned_at=23.0))
    if night.status is PlanStatus.UNSOLVABLE:
        assert "doorway121" in night.reason  # the answer says which door cuts the robot off
    else:
        assert night.status is PlanStatus.SOLVED_OPTIMAL and not any("doorway121" in b for b in night.behaviors)
