"""The site data (paper, SKKU, generated) and `resolve_site`.

The inference used here is written out independently of the project's reasoner (class closure,
transitive isInsideOf, symmetric isConnectedTo, Rules 1-7), and routes are searched with a small
Dijkstra that follows the planner semantics of brief A, so these tests check the data, not the code
that will consume it.
"""

from __future__ import annotations

import heapq
import math
import time
from typing import Any

import pytest
import rdflib

from schemas.errors import ErrorCode, TosmError
from services.domain.taxonomy import PARENT
from services.knowledge import vocab as V
from services.knowledge.sitegen import counts, generate, paper, skku
from services.knowledge.sitegen.turtle import render
from services.knowledge.sites import DATA_DIR, SiteNotFound, resolve_site
from services.knowledge.terms import Lit
from tosmnav.scenarios import LISTING_1, LISTING_2

L = V.local


def parse(turtle: str) -> frozenset:
    g = rdflib.Graph()
    g.parse(data=turtle, format="turtle")
    out = set()
    for s, p, o in g:
        if isinstance(s, rdflib.BNode) or isinstance(o, rdflib.BNode):
            continue  # SWRL rule structure
        oo = Lit(str(o), str(o.datatype or V.XSD + "string")) if isinstance(o, rdflib.Literal) else str(o)
        out.add((str(s), str(p), oo))
    return frozenset(out)


# a literal's Python value, by its datatype: bool, int, float or str
Values = dict[tuple[str, str], Any]


def infer(asserted: frozenset) -> frozenset:
    """What the reasoner must entail for the counts: returns only facts not asserted."""
    types: dict[str, set[str]] = {}
    for s, p, o in asserted:
        if p == V.RDF_TYPE and o.startswith(V.NS):
            c: str | None = L(o)
            while c:
                types.setdefault(s, set()).add(c)
                c = PARENT.get(c)
    val: Values = {(s, p): o.value() for s, p, o in asserted if isinstance(o, Lit)}
    leaf = {s for (s, p), v in val.items() if p == V.IS_LEAF_PLACE and v is True}
    up: dict[str, set[str]] = {}
    for s, p, o in asserted:
        if p == V.IS_INSIDE_OF:
            up.setdefault(s, set()).add(o)

    def ancestors(x: str) -> set[str]:
        seen, todo = set(), [x]
        while todo:
            for q in up.get(todo.pop(), ()):
                if q not in seen:
                    seen.add(q)
                    todo.append(q)
        return seen

    facts = {(s, V.RDF_TYPE, V.iri(c)) for s, cs in types.items() for c in cs}
    facts |= {(s, V.RDF_TYPE, V.iri("LeafPlace")) for s in leaf}
    facts |= {(s, V.IS_INSIDE_OF, q) for s in up for q in ancestors(s)}
    facts |= {(o, V.IS_CONNECTED_TO, s) for s, p, o in asserted if p == V.IS_CONNECTED_TO}
    cwa = {(s, o) for s, p, o in asserted if p == V.CAN_WORKING_AT}
    cwa |= {(r, lp) for r, p in cwa for lp in leaf if p in ancestors(lp)}  # Rule 1
    facts |= {(r, V.CAN_WORKING_AT, p) for r, p in cwa}
    for r in (s for s, cs in types.items() if "Robot" in cs):
        at, fs = val[(r, V.ASSIGNED_TASK_AT)], val[(r, V.FOOTPRINT_SIZE)]
        for x, cs in types.items():
            st, et, es = (val.get((x, q)) for q in (V.AVAILABLE_START_TIME, V.AVAILABLE_END_TIME, V.ENTRANCE_SIZE))
            if "Doorway" in cs and ((st is not None and at < st) or (et is not None and at > et)
                                    or (es is not None and fs > es)):  # Rules 2-4
                facts.add((r, V.CAN_NOT_GO_THROUGH, x))
            if "Elevator" in cs and val.get((x, V.CAN_BE_OPENED_BY_ROBOT)) is False:  # Rule 5
                facts.add((r, V.CAN_NOT_GO_THROUGH, x))
        if "TricycleRobot" in types[r] and (V.iri("elevator2"), V.RDF_TYPE, V.iri("FreightElevator")) in asserted:
            facts.add((r, V.CAN_NOT_ROTATE_IN_PLACE, V.iri("elevator2")))  # Rule 7
            facts.add((r, V.CAN_NOT_GO_THROUGH, V.iri("doorway115")))  # Rule 6
    return frozenset(facts) - asserted


class Routes:
    """Brief A's planner semantics: behaviours between planning nodes, Dijkstra counting ties."""

    def __init__(self, facts: frozenset, robot: str, cut: tuple[tuple[str, str], ...] = ()) -> None:
        self.val: Values = {(L(s), L(p)): o.value() for s, p, o in facts if isinstance(o, Lit)}
        types: dict[str, set[str]] = {}
        for s, p, o in facts:
            if p == V.RDF_TYPE:
                types.setdefault(L(s), set()).add(L(o))
        r = V.iri(robot)
        ok = {L(o) for s, p, o in facts if s == r and p == V.CAN_WORKING_AT}
        ok -= {L(o) for s, p, o in facts if s == r and p == V.CAN_NOT_GO_THROUGH}
        ok = {x for x in ok if self.val.get((x, "isLeafPlace")) is True}
        self.v = self.val[(robot, "velocity")]
        cuts = {frozenset(c) for c in cut}
        adj: dict[str, set[str]] = {}
        for s, p, o in facts:
            if p == V.IS_CONNECTED_TO and {L(s), L(o)} <= ok and frozenset((L(s), L(o))) not in cuts:
                adj.setdefault(L(s), set()).add(L(o))
                adj.setdefault(L(o), set()).add(L(s))

        def kind(x: str) -> str:
            return "dw" if "Doorway" in types[x] else "ev" if "Elevator" in types[x] else "node"

        self.nodes = sorted(x for x in ok if kind(x) == "node")
        self.edges: dict[str, list] = {}
        for a in self.nodes:
            for n in adj.get(a, ()):
                if kind(n) == "node":
                    self._add(a, n, self.d(a, n) / self.v, ("goto_place", robot, a, n))
                    continue
                for b in adj.get(n, ()):
                    if kind(n) == "dw" and b != a and kind(b) == "node":
                        self._add(a, b, (self.d(a, n) + self.d(n, b)) / self.v, ("goto_place_through_doorway", robot, a, b, n))
                    elif kind(n) == "dw" and kind(b) == "ev":
                        for dw2 in adj.get(b, set()) - {n}:
                            for c in adj.get(dw2, set()) - {b}:
                                if kind(dw2) == "dw" and kind(c) == "node":
                                    self._add(a, c, 60.0,
                                              ("move_floor_using_elevator", robot, a, c, n, dw2, b))

    def d(self, a: str, b: str) -> float:
        return math.dist((self.val[(a, "positionX")], self.val[(a, "positionY")]),
                         (self.val[(b, "positionX")], self.val[(b, "positionY")]))

    def _add(self, a: str, b: str, seconds: float, beh: tuple) -> None:
        self.edges.setdefault(a, []).append((b, seconds, beh))

    def shortest(self, a: str, b: str) -> tuple[float, list[tuple], int]:
        """(seconds, behaviours, number of optimal behaviour sequences)."""
        dist: dict[str, float] = {a: 0.0}
        ways = {a: 1}
        prev: dict[str, tuple[str, tuple] | None] = {a: None}
        done: set[str] = set()
        heap = [(0.0, a)]
        while heap:
            c, x = heapq.heappop(heap)
            if x in done:
                continue
            done.add(x)
            for y, w, beh in self.edges.get(x, ()):
                if y not in dist or c + w < dist[y] - 1e-6:
                    dist[y], ways[y], prev[y] = c + w, ways[x], (x, beh)
                    heapq.heappush(heap, (c + w, y))
                elif abs(c + w - dist[y]) <= 1e-6 and y not in done:
                    ways[y] += ways[x]
        assert b in dist, f"no route {a} -> {b}"
        seq: list[tuple] = []
        x = b
        while (step := prev[x]) is not None:
            x, beh = step
            seq.append(beh)
        return dist[b], seq[::-1], ways[b]


@pytest.fixture(scope="module")
def paper_facts() -> tuple[frozenset, frozenset]:
    asserted = parse((DATA_DIR / "paper_site.ttl").read_text())
    return asserted, infer(asserted)


@pytest.fixture(scope="module")
def skku_facts() -> tuple[frozenset, frozenset]:
    asserted = parse((DATA_DIR / "skku.ttl").read_text())
    return asserted, infer(asserted)


def _all(facts: tuple[frozenset, frozenset]) -> frozenset:
    return facts[0] | facts[1]


def _within(value: int, target: int, rel: float = 0.10) -> bool:
    return abs(value - target) <= rel * target


# ------------------------------------------------------------------------------- Table 4 and 5

def test_paper_table4(paper_facts):
    t = counts.table4(*paper_facts)
    assert (t.objects, t.places, t.robots) == (114, 152, 4)
    assert _within(t.object_property_assertions, 432), t
    assert _within(t.data_property_assertions, 2096), t


# (canWorkingAt (a), canWorkingAt (i), canNotGoThrough, objects, places); the paper's Table 5 except
# smartcookie1's places: 45 under our definition where the paper says 42 (data/README.md).
TABLE5 = {
    "nrlab04_1": (("building1", "outdoor1"), 138, 2, 114, 152),
    "kirobot1": (("building1",), 95, 1, 94, 110),
    "nrlab02_1": (("building1",), 95, 2, 94, 110),
    "smartcookie1": (("outdoor1",), 43, 0, 20, 45),
}


def test_paper_table5(paper_facts):
    got = counts.table5(*paper_facts)
    assert {r: (c.can_working_at_asserted, c.can_working_at, c.can_not_go_through, c.objects, c.places)
            for r, c in got.items()} == TABLE5


def test_table5_cannotgothrough_are_the_papers(paper_facts):
    every = _all(paper_facts)

    def cngt(robot: str) -> set[str]:
        leaves = {L(o) for s, p, o in every if s == V.iri(robot) and p == V.CAN_WORKING_AT}
        return {L(o) for s, p, o in every if s == V.iri(robot) and p == V.CAN_NOT_GO_THROUGH} & leaves

    assert cngt("nrlab04_1") == {"elevator1", "doorway115"}  # Rule 5, Rules 7 + 6
    assert cngt("kirobot1") == {"elevator1"}
    assert cngt("nrlab02_1") == {"elevator1", "doorway206"}  # Rule 4: 0.9 m robot, 0.85 m doorway
    assert cngt("smartcookie1") == set()


def test_counts_use_the_inferred_facts_given(paper_facts):
    asserted, inferred = paper_facts
    types_only = frozenset(t for t in inferred if t[1] == V.RDF_TYPE)
    bare = counts.table5(asserted, types_only)  # no rule output given: nothing is re-derived
    assert bare["kirobot1"].can_working_at == 1 and bare["kirobot1"].can_not_go_through == 0
    assert counts.table4(asserted, frozenset()).objects == 0  # subclasses are not typed Object yet
    missing = inferred - {(V.iri("kirobot1"), V.CAN_WORKING_AT, V.iri("corridor11"))}
    assert counts.table5(asserted, missing)["kirobot1"].can_working_at == 94


def test_skku_counts(skku_facts):
    t = counts.table4(*skku_facts)
    assert (t.objects, t.places, t.robots) == (20, 62, 1)
    # the paper's 826 / 531 are not reachable without padding (data/README.md); pin what we have
    assert (t.object_property_assertions, t.data_property_assertions) == (148, 644)
    k = counts.table5(*skku_facts)["kirobot2"]
    assert k.can_working_at_asserted == ("building1",) and k.can_not_go_through == 1  # elevator3 (Rule 5)


# ------------------------------------------------------------------------------ consistency

@pytest.mark.parametrize("which", ["paper_facts", "skku_facts"])
def test_references_exist_and_objects_lie_inside(which, request):
    asserted, _ = request.getfixturevalue(which)
    typed = {s for s, p, o in asserted if p == V.RDF_TYPE}
    for s, p, o in asserted:
        if p in (V.IS_CONNECTED_TO, V.IS_INSIDE_OF, V.IS_LOCATED_AT, V.CAN_WORKING_AT):
            assert o in typed, f"{L(s)} {L(p)} {L(o)}: no such individual"
    val: Values = {(s, p): o.value() for s, p, o in asserted if isinstance(o, Lit)}
    places = {s for (s, p) in val if p == V.BOUNDARY}
    for s, p, o in asserted:
        if p == V.IS_INSIDE_OF and s not in places:  # an object: its position lies in the place
            coords = [tuple(map(float, c.split())) for c in
                      val[(o, V.BOUNDARY)].removeprefix("POLYGON((").removesuffix("))").split(",")]
            xs, ys = [c[0] for c in coords], [c[1] for c in coords]
            x, y = val[(s, V.POSITION_X)], val[(s, V.POSITION_Y)]
            assert min(xs) <= x <= max(xs) and min(ys) <= y <= max(ys), f"{L(s)} outside {L(o)}"
            assert val[(o, V.IS_LEAF_PLACE)] is True, f"{L(s)} is inside the non-leaf {L(o)}"


def test_leaf_places_do_not_overlap(paper_facts):
    asserted, _ = paper_facts
    val: Values = {(L(s), L(p)): o.value() for s, p, o in asserted if isinstance(o, Lit)}
    boxes: dict[int, list] = {}
    for (s, p), v in val.items():
        if p == "boundary" and val[(s, "isLeafPlace")]:
            pts = [tuple(map(float, c.split())) for c in v[9:-2].split(",")]
            box = (min(x for x, _ in pts), min(y for _, y in pts), max(x for x, _ in pts), max(y for _, y in pts))
            boxes.setdefault(val[(s, "floorLevel")], []).append((s, box))
    for level, items in boxes.items():
        for i, (a, ba) in enumerate(items):
            for b, bb in items[i + 1:]:
                overlap = min(ba[2], bb[2]) - max(ba[0], bb[0]) > 1e-6 and min(ba[3], bb[3]) - max(ba[1], bb[1]) > 1e-6
                assert not overlap, f"{a} and {b} overlap on floor level {level}"


def test_paper_facts_the_text_names(paper_facts):
    asserted, inferred = paper_facts
    val: Values = {(L(s), L(p)): o.value() for s, p, o in asserted if isinstance(o, Lit)}
    assert (val[("doorway121", "availableStartTime")], val[("doorway121", "availableEndTime")]) == (7.0, 22.0)
    assert val[("elevator1", "canBeOpenedByRobot")] is False and val[("elevator2", "canBeOpenedByRobot")] is True
    assert val[("automaticdoor114", "material")] == "glass" and val[("automaticdoor121", "sensingModality")] == "ultrasonic"
    for s, p, o in asserted:
        if p == V.RDF_TYPE and L(o) == "Gate":
            assert val[(L(s), "doorState")] == "closed"
    sens = {"glass": "ultrasonic", "wood": "depth", "steel": "depth"}
    for (s, p), v in val.items():
        if p == "material":
            assert val[(s, "sensingModality")] == sens[v]
    links = {(L(s), L(o)) for s, p, o in asserted | inferred if p == V.IS_CONNECTED_TO}
    assert {("elevator2", d) for d in ("doorway113", "doorway115", "doorway216", "doorway317")} <= links
    assert ("road17", "gateway2") in links and ("gateway2", "building2") in links
    assert (V.iri("stuff1"), V.IS_LOCATED_AT, V.iri("corridor11")) in asserted
    assert (V.iri("nrlab04_1"), V.IS_LOCATED_AT, V.iri("corridor11")) in asserted
    names = {L(s) for s, p, o in asserted if p == V.RDF_TYPE}
    assert {f"corridor{n}" for n in (*range(11, 18), *range(31, 40), 313)} | {
        "room311", "sidewalk1", "sidewalk4", "road1", "road2", "road3", "road17", "building3", "floor3"} <= names


def test_paper_rules_6_and_7_are_swrl():
    g = rdflib.Graph()
    g.parse(DATA_DIR / "paper_site.ttl", format="turtle")
    swrl = rdflib.Namespace(V.SWRL)
    labels = {str(g.value(imp, rdflib.RDFS.label)) for imp in g.subjects(rdflib.RDF.type, swrl.Imp)}
    assert labels == {"Rule 6", "Rule 7"}
    heads = {str(g.value(g.value(g.value(i, swrl.head), rdflib.RDF.first), swrl.argument2))
             for i in g.subjects(rdflib.RDF.type, swrl.Imp)}
    assert heads == {V.iri("doorway115"), V.iri("elevator2")}
    assert (rdflib.URIRef("https://w3id.org/tosmnav/site/paper"), rdflib.OWL.imports,
            rdflib.URIRef(V.ONTOLOGY_IRI)) in g


@pytest.mark.parametrize("name,builder", [("paper_site.ttl", paper.build), ("skku.ttl", skku.build)])
def test_committed_file_is_the_builders_output(name, builder):
    assert (DATA_DIR / name).read_text() == render(builder()), (
        f"{name} differs from its builder: port the edit into sitegen, then `python -m services.knowledge.sitegen all`")


# ------------------------------------------------------------------------------------ routes

# the paper's Listings (tosmnav.scenarios, the one copy) without get_stuff and give_stuff: the routes
LISTING1 = [b for b in LISTING_1 if b[0].startswith(("goto", "move"))]
LISTING2 = [b for b in LISTING_2 if b[0].startswith(("goto", "move"))]
GET_GIVE = 20.0  # get_stuff + give_stuff, 10 s each (services/planner/domain.pddl)


@pytest.mark.parametrize("robot,listing", [("nrlab04_1", LISTING1), ("kirobot1", LISTING2)])
def test_listings_are_the_unique_shortest_routes(paper_facts, robot, listing):
    _, seq, ways = Routes(_all(paper_facts), robot).shortest("corridor11", "corridor32")
    assert seq == listing
    assert ways == 1


def test_nrlab04_cannot_take_the_kirobot_route(paper_facts):
    routes = Routes(_all(paper_facts), "nrlab04_1")
    assert not any(b[-3] == "doorway115" for e in routes.edges.values() for _, _, b in e if len(b) == 7)
    assert not any("elevator1" in b for e in routes.edges.values() for _, _, b in e)


def test_delivery_uses_road3_and_replans_around_it(paper_facts):
    routes = Routes(_all(paper_facts), "nrlab04_1")
    secs, seq, ways = routes.shortest("corridor32", "road17")
    assert ways == 1 and len(seq) + 2 == 16  # + get_stuff, give_stuff
    assert ("goto_place", "nrlab04_1", "road2", "road3") in seq
    assert secs + GET_GIVE == pytest.approx(563, rel=0.03)
    _, detour, _ = Routes(_all(paper_facts), "nrlab04_1", cut=(("road2", "road3"),)).shortest("road2", "road17")
    assert detour and all("road3" not in b for b in detour)


def test_guidance_and_surveillance_match_the_paper(paper_facts):
    every = _all(paper_facts)
    secs, seq, ways = Routes(every, "kirobot1").shortest("corridor32", "corridor11")
    assert (len(seq), ways) == (7, 1) and secs == pytest.approx(172, rel=0.03)
    nr = Routes(every, "nrlab02_1")
    legs = [nr.shortest(a, b) for a, b in (("room311", "corridor38"), ("corridor38", "corridor39"),
                                            ("corridor39", "room311"))]
    assert sum(len(s) for _, s, _ in legs) + 2 == 12  # + two inspections
    assert sum(c for c, _, _ in legs) + 120 == pytest.approx(259, rel=0.03)
    assert all(nr.val[(p, "floorLevel")] == 3 for _, s, _ in legs for b in s for p in b[2:4])


def test_patrol_reaches_every_outdoor_place_and_smartcookie_is_fastest(paper_facts):
    every = _all(paper_facts)
    sc = Routes(every, "smartcookie1")
    outdoor = {L(s) for s, p, o in every if p == V.IS_INSIDE_OF and o == V.iri("outdoor1")
               and (s, V.RDF_TYPE, V.iri("Place")) in every and (s, V.RDF_TYPE, V.iri("Doorway")) not in every}
    assert set(sc.nodes) == outdoor and len(outdoor) == 40
    dist = {a: {b: sc.shortest(a, b)[0] for b in sc.nodes} for a in sc.nodes}
    tour = ["road1"]  # nearest neighbour, then 2-opt
    while len(tour) < len(sc.nodes):
        tour.append(min((n for n in sc.nodes if n not in tour), key=lambda n: (dist[tour[-1]][n], n)))
    improved = True
    while improved:
        improved = False
        for i in range(1, len(tour) - 1):
            for j in range(i + 1, len(tour)):
                a, b, c, d = tour[i - 1], tour[i], tour[j], tour[(j + 1) % len(tour)]
                if dist[a][c] + dist[b][d] < dist[a][b] + dist[c][d] - 1e-9:
                    tour[i:j + 1] = tour[i:j + 1][::-1]
                    improved = True
    secs = sum(dist[tour[k]][tour[(k + 1) % len(tour)]] for k in range(len(tour))) + 2.0 * len(tour)  # check 2 s
    assert secs == pytest.approx(626, rel=0.15)
    v = {r: Routes(every, r).v for r in ("nrlab04_1", "kirobot1", "nrlab02_1")}
    assert all(sc.v > x for x in v.values())


def test_skku_coffee_delivery_takes_two_elevator_rides(skku_facts):
    k = Routes(_all(skku_facts), "kirobot2")
    there, back = k.shortest("corridor717", "cafe1"), k.shortest("cafe1", "corridor717")
    seq = there[1] + back[1]
    assert sum(b[0] == "move_floor_using_elevator" for b in seq) == 2
    assert len(seq) + 2 == 14
    assert there[0] + back[0] + GET_GIVE == pytest.approx(412, rel=0.03)


# --------------------------------------------------------------------------------- generator

def test_generator_is_deterministic_and_seeded():
    p = generate.parse_params("buildings=2,floors=2,rooms=4,grid=3x3,seed=7")
    assert render(generate.build(p)) == render(generate.build(p))
    other = generate.parse_params("buildings=2,floors=2,rooms=4,grid=3x3,seed=8")
    assert render(generate.build(p)) != render(generate.build(other))


def test_generated_site_is_consistent():
    text = resolve_site("gen:buildings=2,floors=3,rooms=5,elevators=2,grid=4x3,objects=2,seed=1").turtle
    asserted = parse(text)
    inferred = infer(asserted)
    t = counts.table4(asserted, inferred)
    # places: 2 buildings x (itself + 3 floors + 3 floors x (3 corridors + 2 elevator doorways + 5 rooms
    # + 5 doorways) + 2 elevators + 1 entrance) + outdoor1 + 12 roads
    assert t.places == 2 * (1 + 3 + 3 * 15 + 2 + 1) + 1 + 12
    assert t.robots == 4 and t.objects == 2 * 3 * 5 * 3 + 2 * 1 + 2 + 1  # rooms: door + 2 things; entrances; lamps; stuff1
    c = counts.table5(asserted, inferred)
    leaves_in_buildings = 2 * (3 * 15 + 2 + 1)
    assert c["kirobot1"].can_working_at == 2 + leaves_in_buildings
    assert c["smartcookie1"].can_working_at == 1 + 12
    r = Routes(asserted | inferred, "nrlab04_1")
    secs, seq, _ = r.shortest("room1_3_5", "room2_3_5")  # building to building over the road grid
    assert any(b[0] == "move_floor_using_elevator" for b in seq) and any(b[2].startswith("road") for b in seq)


def test_named_sizes_scale_and_stay_fast():
    base = len(paper.build().places) + len(paper.build().objects) + len(paper.build().robots)
    for name, factor in (("x10", 10), ("x100", 100)):
        t0 = time.perf_counter()
        model = generate.build(generate.SIZES[name])
        text = render(model)
        elapsed = time.perf_counter() - t0
        n = len(model.places) + len(model.objects) + len(model.robots)
        assert 0.8 * factor <= n / base <= 1.25 * factor, (name, n)
        assert elapsed < 5.0, f"{name} took {elapsed:.1f} s"
        assert text.count(" rdf:type owl:NamedIndividual") == n


@pytest.mark.parametrize("spec", ["buildings=0", "grid=3", "floors=x", "colour=red", "rooms"])
def test_bad_generator_specs(spec):
    with pytest.raises(generate.GenSpecError):
        generate.parse_params(spec)


# ------------------------------------------------------------------------------- resolve_site

def test_resolve_names_files_and_sizes(tmp_path):
    p = resolve_site("paper")
    assert p.name == "paper" and "tosm:corridor11 rdf:type" in p.turtle and "152 places" in p.description
    assert resolve_site("skku").turtle == (DATA_DIR / "skku.ttl").read_text()
    f = tmp_path / "mine.ttl"
    f.write_text(resolve_site("skku").turtle)
    mine = resolve_site(str(f))
    assert mine.name == "mine" and mine.turtle == f.read_text()
    x10 = resolve_site("x10")
    assert x10.name == "x10" and x10.turtle == render(generate.build(generate.SIZES["x10"]))
    g = resolve_site("gen:buildings=1,floors=2,rooms=2,grid=2x2,seed=3")
    assert g.name == "gen_b1_f2_r2_e2_g2x2_o2_s3"
    with pytest.raises(AttributeError):
        g.name = "other"  # type: ignore[misc]  # frozen: the assignment must fail


@pytest.mark.parametrize("spec", ["atlantis", "gen:floors=zero", "/nonexistent/site.ttl", "x1000"])
def test_resolve_unknown_specs(spec):
    with pytest.raises(SiteNotFound) as info:
        resolve_site(spec)
    err = info.value
    assert isinstance(err, TosmError) and err.code == ErrorCode.NOT_FOUND
    assert "paper" in err.message and "x100" in err.message and repr(spec) in err.message
