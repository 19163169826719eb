"""The T-box file: valid Turtle, the vocabulary of tbox_vocab.md, SWRL Rules 1-5, loadable by owlready2."""

from __future__ import annotations

import io
import os
import sys

import pytest
import rdflib
from rdflib import OWL, RDF, RDFS, Namespace

sys.path.insert(0, os.path.dirname(__file__))
from reasoner_fixture import TBOX_PATH  # noqa: E402

from services.knowledge.reasoner import Reasoner  # noqa: E402
from services.knowledge.reasoner.rdfio import parse_turtle, to_ntriples  # noqa: E402

T = Namespace("https://w3id.org/tosmnav/tosm#")
SWRL = Namespace("http://www.w3.org/2003/11/swrl#")

HIERARCHY = {
    "EnvironmentalElement": None, "Object": "EnvironmentalElement", "Place": "EnvironmentalElement",
    "Robot": "EnvironmentalElement",
    **{c: "Object" for c in ("Door", "Furniture", "Appliance", "Fixture", "Plant", "Stuff", "Obstacle")},
    **{c: "Door" for c in ("AutomaticDoor", "HingedDoor", "SlidingDoor", "Gate")},
    **{c: "Furniture" for c in ("Table", "Chair", "Desk", "Sofa", "Shelf", "Cabinet", "Bench")},
    **{c: "Appliance" for c in ("Printer", "VendingMachine", "Refrigerator", "WaterPurifier", "Monitor",
                                "CoffeeMachine")},
    **{c: "Fixture" for c in ("FireExtinguisher", "TrashCan", "ElevatorButton", "Sign", "Pillar", "StreetLamp",
                              "Bollard", "FireHydrant")},
    "PottedPlant": "Plant", "Tree": "Plant", "Cup": "Stuff", "Parcel": "Stuff", "Box": "Stuff",
    "Barricade": "Obstacle",
    **{c: "Place" for c in ("Building", "Floor", "Outdoor", "Corridor", "Room", "Doorway", "Elevator", "Stair",
                            "Road", "Sidewalk", "Crosswalk", "ParkingLot")},
    **{c: "Room" for c in ("Office", "Laboratory", "MeetingRoom", "Restroom", "Cafe", "Lobby")},
    "PassengerElevator": "Elevator", "FreightElevator": "Elevator",
    **{c: "Robot" for c in ("TricycleRobot", "DifferentialRobot", "OmnidirectionalRobot")},
}
OBJECT_PROPS = ["isInsideOf", "isConnectedTo", "isLocatedAt", "robotRelationship", "canWorkingAt", "canGoThrough",
                "canNotGoThrough", "canNotRotateInPlace", "isLeftOf", "isRightOf", "isInFrontOf", "isBehindOf",
                "isAboveOf", "isBelowOf"]
DATA_PROPS = {
    "implicitModel": ["availableStartTime", "availableEndTime", "assignedTaskAt", "canBeOpenedByRobot",
                      "isLeafPlace", "material", "sensingModality", "doorState", "isBlocked", "hasManipulator"],
    "explicitModel": ["entranceSize", "footPrintSize", "positionX", "positionY", "positionZ", "floorLevel",
                      "boundary", "velocity", "width", "length", "height"],
    "symbolicModel": ["hasID", "hasName"],
}


@pytest.fixture(scope="module")
def g() -> rdflib.Graph:
    graph = rdflib.Graph()
    graph.parse(TBOX_PATH, format="turtle")
    return graph


def test_ontology_header(g: rdflib.Graph) -> None:
    onto = rdflib.URIRef("https://w3id.org/tosmnav/tosm")
    assert (onto, RDF.type, OWL.Ontology) in g
    assert g.value(onto, OWL.versionIRI) is not None
    assert g.value(onto, RDFS.label) is not None


def test_class_hierarchy_is_the_vocabulary(g: rdflib.Graph) -> None:
    declared = {str(c)[len(str(T)):] for c in g.subjects(RDF.type, OWL.Class) if str(c).startswith(str(T))}
    assert declared == set(HIERARCHY) | {"LeafPlace"}
    for c, parent in HIERARCHY.items():
        supers = {str(s)[len(str(T)):] for s in g.objects(T[c], RDFS.subClassOf)}
        assert supers == ({parent} if parent else set()), c
    for c in declared:
        assert g.value(T[c], RDFS.label) is not None and g.value(T[c], RDFS.comment) is not None, c


def test_leaf_place_is_defined(g: rdflib.Graph) -> None:
    eq = g.value(T.LeafPlace, OWL.equivalentClass)
    head = g.value(eq, OWL.intersectionOf)
    assert head is not None, "LeafPlace is not defined as an intersection"
    members = list(rdflib.collection.Collection(g, head))
    assert members[0] == T.Place
    r = members[1]
    assert g.value(r, OWL.onProperty) == T.isLeafPlace
    assert g.value(r, OWL.hasValue) == rdflib.Literal(True)


def test_object_properties(g: rdflib.Graph) -> None:
    for p in OBJECT_PROPS:
        assert (T[p], RDF.type, OWL.ObjectProperty) in g, p
        assert g.value(T[p], RDFS.label) and g.value(T[p], RDFS.comment), p
    assert (T.isInsideOf, RDF.type, OWL.TransitiveProperty) in g
    assert (T.isConnectedTo, RDF.type, OWL.SymmetricProperty) in g
    assert (T.canGoThrough, OWL.propertyDisjointWith, T.canNotGoThrough) in g
    for a, b in (("isLeftOf", "isRightOf"), ("isInFrontOf", "isBehindOf"), ("isAboveOf", "isBelowOf")):
        assert (T[a], OWL.inverseOf, T[b]) in g
    for p in ("canWorkingAt", "canGoThrough", "canNotGoThrough", "canNotRotateInPlace"):
        assert (T[p], RDFS.subPropertyOf, T.robotRelationship) in g
        assert g.value(T[p], RDFS.domain) == T.Robot
    assert g.value(T.canWorkingAt, RDFS.range) == T.Place
    for p in ("canGoThrough", "canNotGoThrough", "canNotRotateInPlace"):
        assert g.value(T[p], RDFS.range) == T.LeafPlace
    assert g.value(T.robotRelationship, RDFS.domain) == T.Robot
    assert g.value(T.isConnectedTo, RDFS.domain) == T.Place and g.value(T.isConnectedTo, RDFS.range) == T.Place


def test_data_properties(g: rdflib.Graph) -> None:
    for group, props in DATA_PROPS.items():
        assert (T[group], RDF.type, OWL.DatatypeProperty) in g
        for p in props:
            assert (T[p], RDF.type, OWL.DatatypeProperty) in g, p
            assert (T[p], RDFS.subPropertyOf, T[group]) in g, p
            assert g.value(T[p], RDFS.range) is not None, p
            assert g.value(T[p], RDFS.label) and g.value(T[p], RDFS.comment), p
    assert g.value(T.availableStartTime, RDFS.range) == rdflib.XSD.double
    assert g.value(T.isLeafPlace, RDFS.range) == rdflib.XSD.boolean
    assert g.value(T.floorLevel, RDFS.range) == rdflib.XSD.integer
    assert g.value(T.entranceSize, RDFS.domain) == T.Doorway


def test_rules_1_to_5_are_standard_swrl_and_match_the_paper() -> None:
    r = Reasoner(parse_turtle(TBOX_PATH.read_text(encoding="utf-8")))
    assert [x.label for x in r.rules] == ["Rule 1", "Rule 2", "Rule 3", "Rule 4", "Rule 5"]
    paper = {
        "Rule 1": "Robot(?r) ^ Place(?p) ^ canWorkingAt(?r, ?p) ^ Place(?lp) ^ isLeafPlace(?lp, true) ^ "
                  "isInsideOf(?lp, ?p) -> canWorkingAt(?r, ?lp)",
        "Rule 2": "Robot(?r) ^ assignedTaskAt(?r, ?amt) ^ Doorway(?dw) ^ availableStartTime(?dw, ?st) ^ "
                  "swrlb:lessThan(?amt, ?st) -> canNotGoThrough(?r, ?dw)",
        "Rule 3": "Robot(?r) ^ assignedTaskAt(?r, ?amt) ^ Doorway(?dw) ^ availableEndTime(?dw, ?et) ^ "
                  "swrlb:greaterThan(?amt, ?et) -> canNotGoThrough(?r, ?dw)",
        "Rule 4": "Robot(?r) ^ footPrintSize(?r, ?fs) ^ Doorway(?dw) ^ entranceSize(?dw, ?es) ^ "
                  "swrlb:greaterThan(?fs, ?es) -> canNotGoThrough(?r, ?dw)",
        "Rule 5": "Robot(?r) ^ Elevator(?ev) ^ canBeOpenedByRobot(?ev, false) -> canNotGoThrough(?r, ?ev)",
    }
    for rule in r.rules:
        assert rule.render() == paper[rule.label]  # compiled from the RDF, not from the comment
        assert rule.text == paper[rule.label]


def test_swrl_uses_the_protege_encoding(g: rdflib.Graph) -> None:
    imps = list(g.subjects(RDF.type, SWRL.Imp))
    assert len(imps) == 5
    for imp in imps:
        for part in (SWRL.body, SWRL.head):
            node = g.value(imp, part)
            while node != RDF.nil:
                assert (node, RDF.type, SWRL.AtomList) in g
                atom = g.value(node, RDF.first)
                assert g.value(atom, RDF.type) in (SWRL.ClassAtom, SWRL.IndividualPropertyAtom,
                                                   SWRL.DatavaluedPropertyAtom, SWRL.BuiltinAtom)
                for arg in g.objects(atom, SWRL.argument1):
                    assert (arg, RDF.type, SWRL.Variable) in g and str(arg).startswith("urn:swrl:var#")
                node = g.value(node, RDF.rest)


def test_loads_in_owlready2_as_ntriples() -> None:
    owlready2 = pytest.importorskip("owlready2")
    world = owlready2.World()
    try:
        nt = to_ntriples(parse_turtle(TBOX_PATH.read_text(encoding="utf-8")))
        onto = world.get_ontology("https://w3id.org/tosmnav/tosm").load(fileobj=io.BytesIO(nt.encode()),
                                                                      format="ntriples")
        assert onto.LeafPlace is not None and onto.Robot is not None
        assert owlready2.TransitiveProperty in onto.isInsideOf.is_a
        assert len(list(world.rules())) == 5
        assert owlready2.SymmetricProperty in onto.isConnectedTo.is_a
        assert onto.canWorkingAt in onto.robotRelationship.subclasses()
    finally:
        world.close()
