"""Unit tests of the rule engine: each characteristic, each rule, retraction, conflicts, refusals."""

from __future__ import annotations

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from reasoner_fixture import PREFIXES, RULES_6_7, site_triples, tbox_triples  # noqa: E402

from services.knowledge.reasoner import (  # noqa: E402
    ConflictKind,
    InconsistentOntologyError,
    NotAssertedError,
    Reasoner,
    RuleCompileError,
    SchemaChangeError,
    UnsupportedAxiomError,
)
from services.knowledge.reasoner.rdfio import parse_turtle  # noqa: E402
from services.knowledge.terms import Lit, lit  # noqa: E402
from services.knowledge.vocab import RDF_TYPE, iri  # noqa: E402

TBOX = tbox_triples()


def T(s: str, p: str, o: object) -> tuple:
    """A triple from local names; `a` is rdf:type; non-str objects become literals."""
    obj = o if isinstance(o, Lit) else iri(o) if isinstance(o, str) else lit(o)
    return (iri(s), RDF_TYPE if p == "a" else iri(p), obj)


def make(abox: str, extra_rules: str = "") -> Reasoner:
    return Reasoner(TBOX + parse_turtle(PREFIXES + abox + extra_rules))


# ---------------------------------------------------------------- characteristics

def test_subclass_types_are_inferred() -> None:
    r = make("tosm:room1 a tosm:Office .")
    assert {T("room1", "a", c) for c in ("Room", "Place", "EnvironmentalElement")} <= r.inferred()
    assert T("room1", "a", "Office") in r.asserted() and T("room1", "a", "Office") not in r.inferred()
    assert T("room1", "a", "Object") not in r.inferred()


def test_subproperty_values_object_and_data() -> None:
    r = make("tosm:r1 tosm:canWorkingAt tosm:b1 . tosm:dw1 tosm:availableStartTime 7.0e0 .")
    assert T("r1", "robotRelationship", "b1") in r.inferred()
    assert T("dw1", "implicitModel", 7.0) in r.inferred()


def test_domain_and_range_typing_including_unions() -> None:
    r = make("tosm:r1 tosm:canWorkingAt tosm:b1 . tosm:cup1 tosm:isInsideOf tosm:room1 . "
             "tosm:dw1 tosm:entranceSize 0.9e0 .")
    inf = r.inferred()
    assert T("r1", "a", "Robot") in inf and T("b1", "a", "Place") in inf
    assert T("cup1", "a", "EnvironmentalElement") in inf  # domain Object or Place: their common superclass
    assert T("cup1", "a", "Object") not in inf and T("cup1", "a", "Place") not in inf
    assert T("dw1", "a", "Doorway") in inf


def test_transitive_closure_and_its_retraction() -> None:
    r = make("tosm:a tosm:isInsideOf tosm:b . tosm:b tosm:isInsideOf tosm:c . tosm:c tosm:isInsideOf tosm:d .")
    assert {T("a", "isInsideOf", "c"), T("a", "isInsideOf", "d"), T("b", "isInsideOf", "d")} <= r.inferred()
    d = r.apply(remove=[T("b", "isInsideOf", "c")])
    # c was a Place only as the range of b isInsideOf c
    assert d.removed == {T("a", "isInsideOf", "c"), T("a", "isInsideOf", "d"), T("b", "isInsideOf", "d"),
                         T("c", "a", "Place")}
    assert T("c", "isInsideOf", "d") in r.asserted()


def test_transitive_cycle_retracts_completely() -> None:
    r = make("tosm:a tosm:isInsideOf tosm:b . tosm:b tosm:isInsideOf tosm:a .")
    assert T("a", "isInsideOf", "a") in r.inferred() and T("b", "isInsideOf", "b") in r.inferred()
    r.apply(remove=[T("b", "isInsideOf", "a")])
    assert not any(t[1] == iri("isInsideOf") for t in r.inferred())


def test_symmetric_and_inverse() -> None:
    r = make("tosm:p1 tosm:isConnectedTo tosm:p2 . tosm:x tosm:isLeftOf tosm:y . tosm:u tosm:isBehindOf tosm:v .")
    inf = r.inferred()
    assert T("p2", "isConnectedTo", "p1") in inf
    assert T("y", "isRightOf", "x") in inf and T("v", "isInFrontOf", "u") in inf
    r.apply(remove=[T("p1", "isConnectedTo", "p2")])
    assert T("p2", "isConnectedTo", "p1") not in r.inferred()


def test_symmetric_fact_asserted_both_ways_survives_one_removal() -> None:
    r = make("tosm:p1 tosm:isConnectedTo tosm:p2 . tosm:p2 tosm:isConnectedTo tosm:p1 .")
    d = r.apply(remove=[T("p1", "isConnectedTo", "p2")])
    assert d.added == {T("p1", "isConnectedTo", "p2")}  # now inferred from the other direction
    assert r.holds(T("p1", "isConnectedTo", "p2"))


def test_leaf_place_equivalence_both_directions() -> None:
    r = make("tosm:c1 a tosm:Corridor ; tosm:isLeafPlace true . tosm:f1 a tosm:Floor ; tosm:isLeafPlace false . "
             "tosm:r1 tosm:canGoThrough tosm:x1 .")
    inf = r.inferred()
    assert T("c1", "a", "LeafPlace") in inf and T("f1", "a", "LeafPlace") not in inf
    assert {T("x1", "a", "LeafPlace"), T("x1", "a", "Place"), T("x1", "isLeafPlace", True)} <= inf
    r.apply(remove=[T("c1", "isLeafPlace", True)])
    assert T("c1", "a", "LeafPlace") not in r.inferred()


# ---------------------------------------------------------------- rules

ROBOTS_AND_DOORS = """
tosm:b1 a tosm:Building . tosm:f1 a tosm:Floor ; tosm:isInsideOf tosm:b1 ; tosm:isLeafPlace false .
tosm:room1 a tosm:Office ; tosm:isInsideOf tosm:f1 ; tosm:isLeafPlace true .
tosm:dw1 a tosm:Doorway ; tosm:isInsideOf tosm:f1 ; tosm:isLeafPlace true ;
    tosm:availableStartTime 8.0e0 ; tosm:availableEndTime 18.0e0 ; tosm:entranceSize 0.8e0 .
tosm:ev2 a tosm:FreightElevator ; tosm:isInsideOf tosm:b1 ; tosm:isLeafPlace true ; tosm:canBeOpenedByRobot false .
tosm:ev1 a tosm:PassengerElevator ; tosm:isInsideOf tosm:b1 ; tosm:isLeafPlace true ; tosm:canBeOpenedByRobot true .
tosm:rob a tosm:DifferentialRobot ; tosm:canWorkingAt tosm:b1 ; tosm:assignedTaskAt 12.0e0 ; tosm:footPrintSize 0.5e0 .
"""


def test_rule1_working_places_reach_every_leaf_inside() -> None:
    r = make(ROBOTS_AND_DOORS)
    cw = {t[2] for t in r.inferred() if t[0] == iri("rob") and t[1] == iri("canWorkingAt")}
    assert cw == {iri("room1"), iri("dw1"), iri("ev1"), iri("ev2")}  # leaves only; f1 is not a leaf
    r.apply(remove=[T("f1", "isInsideOf", "b1")])
    cw = {t[2] for t in r.inferred() if t[0] == iri("rob") and t[1] == iri("canWorkingAt")}
    assert cw == {iri("ev1"), iri("ev2")}


@pytest.mark.parametrize(("task", "blocked"), [(7.99, True), (8.0, False), (12.0, False), (18.0, False), (18.01, True)])
def test_rules_2_3_time_window_is_strict(task: float, blocked: bool) -> None:
    r = make(ROBOTS_AND_DOORS.replace("tosm:assignedTaskAt 12.0e0", f"tosm:assignedTaskAt {task!r}e0"))
    assert (T("rob", "canNotGoThrough", "dw1") in r.inferred()) is blocked


@pytest.mark.parametrize(("width", "blocked"), [(0.79, False), (0.8, False), (0.81, True)])
def test_rule4_footprint_wider_than_entrance(width: float, blocked: bool) -> None:
    r = make(ROBOTS_AND_DOORS.replace("tosm:footPrintSize 0.5e0", f"tosm:footPrintSize {width!r}e0"))
    assert (T("rob", "canNotGoThrough", "dw1") in r.inferred()) is blocked


def test_rule5_elevator_robots_cannot_open() -> None:
    r = make(ROBOTS_AND_DOORS)
    assert T("rob", "canNotGoThrough", "ev2") in r.inferred()
    assert T("rob", "canNotGoThrough", "ev1") not in r.inferred()


def test_rules_6_and_7_site_rules_from_the_abox() -> None:
    abox = ROBOTS_AND_DOORS + """
    tosm:elevator2 a tosm:FreightElevator ; tosm:isLeafPlace true .
    tosm:doorway115 a tosm:Doorway ; tosm:isLeafPlace true .
    tosm:trike a tosm:TricycleRobot .
    """
    r = make(abox, RULES_6_7)
    assert [x.label for x in r.rules] == [f"Rule {i}" for i in range(1, 8)]
    assert T("trike", "canNotRotateInPlace", "elevator2") in r.inferred()
    assert T("trike", "canNotGoThrough", "doorway115") in r.inferred()
    assert T("rob", "canNotGoThrough", "doorway115") not in r.inferred()
    d = r.apply(remove=[T("trike", "a", "TricycleRobot")], add=[T("trike", "a", "DifferentialRobot")])
    assert {T("trike", "canNotRotateInPlace", "elevator2"), T("trike", "canNotGoThrough", "doorway115")} <= d.removed


BUILTIN_RULE = """
<urn:swrl:var#a> a swrl:Variable . <urn:swrl:var#x> a swrl:Variable .
[ a swrl:Imp ; rdfs:label "{label}" ;
  swrl:body ( [ a swrl:DatavaluedPropertyAtom ; swrl:propertyPredicate tosm:width ;
                swrl:argument1 <urn:swrl:var#a> ; swrl:argument2 <urn:swrl:var#x> ]
              [ a swrl:BuiltinAtom ; swrl:builtin swrlb:{op} ; swrl:arguments ( <urn:swrl:var#x> 2.0e0 ) ] ) ;
  swrl:head ( [ a swrl:ClassAtom ; swrl:classPredicate tosm:Box ; swrl:argument1 <urn:swrl:var#a> ] ) ] .
"""


@pytest.mark.parametrize(("op", "expected"), [
    ("lessThan", {"w1"}), ("lessThanOrEqual", {"w1", "w2"}), ("greaterThan", {"w3"}),
    ("greaterThanOrEqual", {"w2", "w3"}), ("equal", {"w2"}), ("notEqual", {"w1", "w3", "w4"})])
def test_builtins_on_numbers(op: str, expected: set[str]) -> None:
    abox = "tosm:w1 tosm:width 1.5e0 . tosm:w2 tosm:width 2 . tosm:w3 tosm:width 2.5 . tosm:w4 tosm:width \"two\" ."
    r = make(abox, BUILTIN_RULE.replace("{label}", op).replace("{op}", op))
    boxes = {t[0] for t in r.inferred() if t[1] == RDF_TYPE and t[2] == iri("Box")}
    assert boxes == {iri(x) for x in expected}  # w4's non-numeric value is only ever notEqual


# ---------------------------------------------------------------- the paper-like fixture

@pytest.fixture()
def site() -> Reasoner:
    return Reasoner(site_triples())


def test_door_closed_then_reopened_restores_inferences_exactly(site: Reasoner) -> None:
    before_inf, before_ass = site.inferred(), site.asserted()
    closing = [T("door101", "doorState", lit("closed")), T("doorway101", "isBlocked", True)]
    opened = [T("door101", "doorState", lit("open"))]
    cut = [T("doorway101", "isConnectedTo", "room101"), T("doorway101", "isConnectedTo", "corridor11")]
    d1 = site.apply(add=closing, remove=opened + cut)
    assert not d1.conflicts
    assert T("room101", "isConnectedTo", "doorway101") in d1.removed
    d2 = site.apply(add=opened + cut, remove=closing)
    assert site.inferred() == before_inf and site.asserted() == before_ass
    assert d2.added == d1.removed and d2.removed == d1.added


def test_task_time_moves(site: Reasoner) -> None:
    old, new = T("kirobot", "assignedTaskAt", 8.5), T("kirobot", "assignedTaskAt", 20.0)
    d = site.apply(add=[new], remove=[old])
    assert T("kirobot", "canNotGoThrough", "doorway103") in d.removed  # 8.5 < 10 (start)
    assert T("kirobot", "canNotGoThrough", "doorway101") in d.added  # 20.0 > 19 (end)
    assert T("kirobot", "a", "Robot") not in d.removed  # its other facts stay (no over-deletion shows)
    assert d.added == site.inferred() - Reasoner(site_triples()).inferred()


def test_delta_is_the_change_of_inferred(site: Reasoner) -> None:
    before = site.inferred()
    d = site.apply(remove=[T("floor1", "isInsideOf", "building1")], add=[T("floor1", "isInsideOf", "outdoor1")])
    assert d.added == site.inferred() - before and d.removed == before - site.inferred()
    assert d.added and d.removed


def test_asserting_an_inferred_fact_then_removing_it(site: Reasoner) -> None:
    fact = T("room101", "a", "Place")
    assert fact in site.inferred()
    d = site.apply(add=[fact])
    assert fact in site.asserted() and fact not in site.inferred() and d.removed == {fact}
    d = site.apply(remove=[fact])
    assert fact in site.inferred() and d.added == {fact}


# ---------------------------------------------------------------- consistency

def test_go_through_against_inferred_cannot_is_a_conflict_and_changes_nothing(site: Reasoner) -> None:
    before = (site.asserted(), site.inferred())
    bad = T("nrlab04", "canGoThrough", "doorway115")
    d = site.apply(add=[bad, T("nrlab04", "isLocatedAt", "road1")])
    assert len(d.conflicts) == 1 and not d.added and not d.removed
    c = d.conflicts[0]
    assert c.kind is ConflictKind.DISJOINT_PROPERTIES
    assert set(c.facts) == {bad, T("nrlab04", "canNotGoThrough", "doorway115")}
    assert "Rule 6" in c.reason and "asserted" in c.reason
    assert (site.asserted(), site.inferred()) == before


def test_conflict_through_a_removal_is_refused_too(site: Reasoner) -> None:
    fine = T("kirobot", "canGoThrough", "doorway101")
    assert not site.apply(add=[fine]).conflicts
    before = (site.asserted(), site.inferred())
    d = site.apply(add=[T("kirobot", "assignedTaskAt", 6.0)], remove=[T("kirobot", "assignedTaskAt", 8.5)])
    assert d.conflicts and (site.asserted(), site.inferred()) == before


def test_disjoint_classes_and_union_domain_conflicts(site: Reasoner) -> None:
    d = site.apply(add=[T("doorway101", "a", "HingedDoor")])
    assert d.conflicts and d.conflicts[0].kind is ConflictKind.DISJOINT_CLASSES
    d = site.apply(add=[T("kirobot", "isInsideOf", "room101")])
    assert any(c.kind is ConflictKind.DOMAIN_RANGE for c in d.conflicts)


def test_inconsistent_input_is_refused_at_construction() -> None:
    with pytest.raises(InconsistentOntologyError) as e:
        make("tosm:r a tosm:Robot ; tosm:canGoThrough tosm:d ; tosm:canNotGoThrough tosm:d .")
    assert e.value.conflicts and e.value.conflicts[0].kind is ConflictKind.DISJOINT_PROPERTIES


# ---------------------------------------------------------------- refusals

@pytest.mark.parametrize("triple", [
    (iri("Kiosk"), "http://www.w3.org/2000/01/rdf-schema#subClassOf", iri("Place")),
    (iri("isConnectedTo"), RDF_TYPE, "http://www.w3.org/2002/07/owl#TransitiveProperty"),
    (iri("Robot"), "http://www.w3.org/2000/01/rdf-schema#label", lit("R")),
    ("_:rule", RDF_TYPE, "http://www.w3.org/2003/11/swrl#Imp"),
])
def test_schema_changes_are_refused(site: Reasoner, triple: tuple) -> None:
    before = (site.asserted(), site.inferred())
    with pytest.raises(SchemaChangeError):
        site.apply(add=[triple])
    with pytest.raises(SchemaChangeError):
        site.apply(remove=[triple])
    assert (site.asserted(), site.inferred()) == before


def test_removing_an_inferred_fact_is_refused(site: Reasoner) -> None:
    with pytest.raises(NotAssertedError, match="Rule 6"):
        site.apply(remove=[T("nrlab04", "canNotGoThrough", "doorway115")])


def test_unknown_removal_and_repeated_add_are_no_ops(site: Reasoner) -> None:
    assert site.apply(remove=[T("nobody", "isInsideOf", "nowhere")]) == site.apply(add=[T("kirobot", "a",
                                                                                            "DifferentialRobot")])


def test_unsupported_constructs_are_refused() -> None:
    with pytest.raises(UnsupportedAxiomError, match="FunctionalProperty"):
        Reasoner(TBOX + parse_turtle(PREFIXES + "tosm:hasID a owl:FunctionalProperty ."))
    bad = BUILTIN_RULE.replace("{label}", "x").replace("{op}", "add")
    with pytest.raises(RuleCompileError, match="add"):
        make("", bad)
    unsafe = BUILTIN_RULE.replace("{label}", "u").replace("{op}", "lessThan").replace(
        "swrl:classPredicate tosm:Box ; swrl:argument1 <urn:swrl:var#a>",
        "swrl:classPredicate tosm:Box ; swrl:argument1 <urn:swrl:var#zz>") + "<urn:swrl:var#zz> a swrl:Variable ."
    with pytest.raises(RuleCompileError, match="unsafe"):
        make("", unsafe)


def test_why_names_the_rule(site: Reasoner) -> None:
    why = site.why(T("nrlab04", "canNotGoThrough", "doorway115"))
    assert why is not None
    label, premises = why
    assert label == "Rule 6" and T("nrlab04", "canNotRotateInPlace", "elevator2") in premises
    assert site.why(T("kirobot", "a", "DifferentialRobot")) is None
