"""A small TOSM site for the reasoner tests (until and besides the real site files).

Shaped like the paper's map: a building with two floors, an outdoor area, doorways with time
windows and widths, an elevator robots cannot open, the paper's Rules 6-7 as SWRL RDF, objects
with spatial relations, and four robots of the three kinematic classes.
"""

from __future__ import annotations

from pathlib import Path

from services.knowledge.reasoner.rdfio import parse_turtle
from services.knowledge.terms import Triple

TBOX_PATH = Path(__file__).resolve().parents[2] / "services" / "knowledge" / "ontology" / "tosm.ttl"

PREFIXES = """@prefix tosm: <https://w3id.org/tosmnav/tosm#> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdf: <http://www.w3.org/1999/02/22-rdf-syntax-ns#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .
@prefix swrl: <http://www.w3.org/2003/11/swrl#> .
@prefix swrlb: <http://www.w3.org/2003/11/swrlb#> .
"""

RULES_6_7 = """
<urn:swrl:var#r> rdf:type swrl:Variable .
[ rdf:type swrl:Imp ; rdfs:label "Rule 6" ;
  rdfs:comment "Robot(?r) ^ canNotRotateInPlace(?r, elevator2) -> canNotGoThrough(?r, doorway115)" ;
  swrl:body [ rdf:type swrl:AtomList ;
    rdf:first [ rdf:type swrl:ClassAtom ; swrl:classPredicate tosm:Robot ; swrl:argument1 <urn:swrl:var#r> ] ;
    rdf:rest [ rdf:type swrl:AtomList ;
      rdf:first [ rdf:type swrl:IndividualPropertyAtom ; swrl:propertyPredicate tosm:canNotRotateInPlace ;
                  swrl:argument1 <urn:swrl:var#r> ; swrl:argument2 tosm:elevator2 ] ;
      rdf:rest rdf:nil ] ] ;
  swrl:head [ rdf:type swrl:AtomList ;
    rdf:first [ rdf:type swrl:IndividualPropertyAtom ; swrl:propertyPredicate tosm:canNotGoThrough ;
                swrl:argument1 <urn:swrl:var#r> ; swrl:argument2 tosm:doorway115 ] ;
    rdf:rest rdf:nil ] ] .
[ rdf:type swrl:Imp ; rdfs:label "Rule 7" ;
  rdfs:comment "TricycleRobot(?r) -> canNotRotateInPlace(?r, elevator2)" ;
  swrl:body [ rdf:type swrl:AtomList ;
    rdf:first [ rdf:type swrl:ClassAtom ; swrl:classPredicate tosm:TricycleRobot ; swrl:argument1 <urn:swrl:var#r> ] ;
    rdf:rest rdf:nil ] ;
  swrl:head [ rdf:type swrl:AtomList ;
    rdf:first [ rdf:type swrl:IndividualPropertyAtom ; swrl:propertyPredicate tosm:canNotRotateInPlace ;
                swrl:argument1 <urn:swrl:var#r> ; swrl:argument2 tosm:elevator2 ] ;
    rdf:rest rdf:nil ] ] .
"""


def _ind(name: str, cls: str, **props: str) -> str:
    lines = [f"tosm:{name} rdf:type owl:NamedIndividual, tosm:{cls}"]
    lines += [f"    tosm:{p} {o}" for p, o in props.items()]
    return " ;\n".join(lines) + " .\n"


def _d(v: float) -> str:
    return f'"{v}"^^xsd:double'


def site_turtle(copies: int = 1, rules: bool = True) -> str:
    """The A-box; copies > 1 repeats the building (prefix sK_) for scale, robots work in all of them."""
    out = [PREFIXES]
    buildings = []
    for k in range(copies):
        p = "" if k == 0 else f"s{k}_"
        b = f"{p}building1"
        buildings.append(b)
        out.append(_ind(b, "Building", hasName='"building1"', isLeafPlace="false"))
        for f in (1, 2):
            fl = f"{p}floor{f}"
            out.append(_ind(fl, "Floor", isInsideOf=f"tosm:{b}", isLeafPlace="false", floorLevel=str(f)))
            cor = f"{p}corridor{f}1"
            out.append(_ind(cor, "Corridor", isInsideOf=f"tosm:{fl}", isLeafPlace="true",
                            positionX=_d(10.0), positionY=_d(2.0 + f)))
            for r in range(1, 4):
                room = f"{p}room{f}0{r}"
                dw = f"{p}doorway{f}0{r}"
                out.append(_ind(room, "Office" if r == 1 else "Laboratory", isInsideOf=f"tosm:{fl}",
                                isLeafPlace="true"))
                out.append(_ind(dw, "Doorway", isInsideOf=f"tosm:{fl}", isLeafPlace="true",
                                isConnectedTo=f"tosm:{room}, tosm:{cor}",
                                availableStartTime=_d(7.0 + r), availableEndTime=_d(18.0 + r),
                                entranceSize=_d(0.6 + 0.2 * r)))
                door = f"{p}door{f}0{r}"
                out.append(_ind(door, "HingedDoor" if r != 2 else "AutomaticDoor", isInsideOf=f"tosm:{dw}",
                                material='"glass"' if r == 2 else '"wood"', doorState='"open"'))
            obj = f"{p}printer{f}"
            out.append(_ind(obj, "Printer", isInsideOf=f"tosm:{p}room{f}01", isLocatedAt=f"tosm:{p}room{f}01",
                            isLeftOf=f"tosm:{p}desk{f}"))
            out.append(_ind(f"{p}desk{f}", "Desk", isInsideOf=f"tosm:{p}room{f}01", isAboveOf=f"tosm:{p}box{f}"))
            out.append(_ind(f"{p}box{f}", "Box", isInsideOf=f"tosm:{p}room{f}01"))
        ev1, ev2 = f"{p}elevator1", ("elevator2" if k == 0 else f"{p}elevator2")
        out.append(_ind(ev1, "PassengerElevator", isInsideOf=f"tosm:{b}", isLeafPlace="true",
                        canBeOpenedByRobot="true", isConnectedTo=f"tosm:{p}corridor11, tosm:{p}corridor21"))
        out.append(_ind(ev2, "FreightElevator", isInsideOf=f"tosm:{b}", isLeafPlace="true",
                        canBeOpenedByRobot="false", isConnectedTo=f"tosm:{p}doorway115"))
        out.append(_ind(f"{p}doorway115", "Doorway", isInsideOf=f"tosm:{p}floor1", isLeafPlace="true",
                        isConnectedTo=f"tosm:{p}corridor11", entranceSize=_d(1.5)))
    out.append(_ind("outdoor1", "Outdoor", isLeafPlace="false"))
    out.append(_ind("road1", "Road", isInsideOf="tosm:outdoor1", isLeafPlace="true", isConnectedTo="tosm:sidewalk1"))
    out.append(_ind("sidewalk1", "Sidewalk", isInsideOf="tosm:outdoor1", isLeafPlace="true",
                    isConnectedTo="tosm:doorway101"))
    out.append(_ind("tree1", "Tree", isInsideOf="tosm:sidewalk1"))
    all_b = ", ".join(f"tosm:{b}" for b in buildings)
    out.append(_ind("nrlab04", "TricycleRobot", canWorkingAt=f"{all_b}, tosm:outdoor1", footPrintSize=_d(0.9),
                    assignedTaskAt=_d(12.0), isLocatedAt="tosm:corridor11"))
    out.append(_ind("kirobot", "DifferentialRobot", canWorkingAt=all_b, footPrintSize=_d(0.5),
                    assignedTaskAt=_d(8.5), hasManipulator="true"))
    out.append(_ind("nrlab02", "DifferentialRobot", canWorkingAt="tosm:floor2", footPrintSize=_d(0.7),
                    assignedTaskAt=_d(20.5)))
    out.append(_ind("smartcookie", "OmnidirectionalRobot", canWorkingAt="tosm:outdoor1", footPrintSize=_d(1.2),
                    assignedTaskAt=_d(6.0)))
    if rules:
        out.append(RULES_6_7)
    return "\n".join(out)


def tbox_triples() -> list[Triple]:
    return parse_turtle(TBOX_PATH.read_text(encoding="utf-8"))


def site_triples(copies: int = 1, rules: bool = True) -> list[Triple]:
    return tbox_triples() + parse_turtle(site_turtle(copies, rules))
