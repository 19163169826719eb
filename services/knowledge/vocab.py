"""IRIs of the TOSM vocabulary: the one place that spells them.

Every service and the data files use this namespace. Individuals of a site live in the same
namespace as the T-box (as in the paper's Protégé files), so the paper's names (`corridor11`,
`elevator2`) are simply `tosm:corridor11`.
"""

from __future__ import annotations

from typing import Final

NS: Final = "https://w3id.org/tosmnav/tosm#"
ONTOLOGY_IRI: Final = "https://w3id.org/tosmnav/tosm"
RDF: Final = "http://www.w3.org/1999/02/22-rdf-syntax-ns#"
RDFS: Final = "http://www.w3.org/2000/01/rdf-schema#"
OWL: Final = "http://www.w3.org/2002/07/owl#"
XSD: Final = "http://www.w3.org/2001/XMLSchema#"
SWRL: Final = "http://www.w3.org/2003/11/swrl#"
SWRLB: Final = "http://www.w3.org/2003/11/swrlb#"

RDF_TYPE: Final = RDF + "type"
RDFS_SUBCLASSOF: Final = RDFS + "subClassOf"
RDFS_SUBPROPERTYOF: Final = RDFS + "subPropertyOf"
OWL_TRANSITIVE: Final = OWL + "TransitiveProperty"

# Named graphs of the store: what was asserted, what the rules inferred, and the T-box.
G_TBOX: Final = "urn:tosmnav:graph:tbox"
G_ASSERTED: Final = "urn:tosmnav:graph:asserted"
G_INFERRED: Final = "urn:tosmnav:graph:inferred"


def iri(local: str) -> str:
    """Full IRI of a TOSM name (`corridor11` -> `https://w3id.org/tosmnav/tosm#corridor11`)."""
    return NS + local


def local(full: str) -> str:
    """Local name of a TOSM IRI; other IRIs are returned unchanged."""
    return full[len(NS):] if full.startswith(NS) else full


# Classes (a subset the code relies on; the T-box has the full hierarchy).
ENVIRONMENTAL_ELEMENT: Final = iri("EnvironmentalElement")
OBJECT: Final = iri("Object")
PLACE: Final = iri("Place")
ROBOT: Final = iri("Robot")
BUILDING: Final = iri("Building")
FLOOR: Final = iri("Floor")
OUTDOOR: Final = iri("Outdoor")
CORRIDOR: Final = iri("Corridor")
ROOM: Final = iri("Room")
DOORWAY: Final = iri("Doorway")
ELEVATOR: Final = iri("Elevator")
ROAD: Final = iri("Road")
SIDEWALK: Final = iri("Sidewalk")
DOOR: Final = iri("Door")
AUTOMATIC_DOOR: Final = iri("AutomaticDoor")
HINGED_DOOR: Final = iri("HingedDoor")
GATE: Final = iri("Gate")
STUFF: Final = iri("Stuff")
TRICYCLE_ROBOT: Final = iri("TricycleRobot")
DIFFERENTIAL_ROBOT: Final = iri("DifferentialRobot")
OMNIDIRECTIONAL_ROBOT: Final = iri("OmnidirectionalRobot")

# Object properties.
IS_INSIDE_OF: Final = iri("isInsideOf")  # transitive
IS_CONNECTED_TO: Final = iri("isConnectedTo")  # symmetric
IS_LOCATED_AT: Final = iri("isLocatedAt")
ROBOT_RELATIONSHIP: Final = iri("robotRelationship")
CAN_WORKING_AT: Final = iri("canWorkingAt")
CAN_GO_THROUGH: Final = iri("canGoThrough")
CAN_NOT_GO_THROUGH: Final = iri("canNotGoThrough")  # disjoint with canGoThrough
CAN_NOT_ROTATE_IN_PLACE: Final = iri("canNotRotateInPlace")

# Data properties: groups.
EXPLICIT_MODEL: Final = iri("explicitModel")
IMPLICIT_MODEL: Final = iri("implicitModel")
SYMBOLIC_MODEL: Final = iri("symbolicModel")
# implicitModel
AVAILABLE_START_TIME: Final = iri("availableStartTime")  # xsd:double, hours of the day
AVAILABLE_END_TIME: Final = iri("availableEndTime")  # xsd:double, hours of the day
ASSIGNED_TASK_AT: Final = iri("assignedTaskAt")  # xsd:double, hours of the day
CAN_BE_OPENED_BY_ROBOT: Final = iri("canBeOpenedByRobot")  # xsd:boolean
IS_LEAF_PLACE: Final = iri("isLeafPlace")  # xsd:boolean
MATERIAL: Final = iri("material")  # xsd:string: glass | wood | steel
SENSING: Final = iri("sensingModality")  # xsd:string implied by material: ultrasonic | depth
DOOR_STATE: Final = iri("doorState")  # xsd:string: open | closed | ajar | unknown
IS_BLOCKED: Final = iri("isBlocked")  # xsd:boolean
SINGLE_ROBOT: Final = iri("singleRobot")  # xsd:boolean: one robot at a time
HAS_MANIPULATOR: Final = iri("hasManipulator")  # xsd:boolean
CAN_CLIMB_STAIRS: Final = iri("canClimbStairs")  # xsd:boolean, absent: false
# explicitModel
ENTRANCE_SIZE: Final = iri("entranceSize")  # xsd:double, metres
FOOTPRINT_SIZE: Final = iri("footPrintSize")  # xsd:double, metres
POSITION_X: Final = iri("positionX")  # xsd:double, metres, site frame
POSITION_Y: Final = iri("positionY")
POSITION_Z: Final = iri("positionZ")
FLOOR_LEVEL: Final = iri("floorLevel")  # xsd:integer (0 = outdoors)
BOUNDARY: Final = iri("boundary")  # xsd:string, WKT POLYGON in the site frame
VELOCITY: Final = iri("velocity")  # xsd:double, m/s
WIDTH: Final = iri("width")
LENGTH: Final = iri("length")
HEIGHT: Final = iri("height")
# symbolicModel
HAS_ID: Final = iri("hasID")  # xsd:integer
HAS_NAME: Final = iri("hasName")  # xsd:string
