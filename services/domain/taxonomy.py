"""The TOSM class hierarchy (services/knowledge/ontology/tosm.ttl) as data, for the services
that hold only most specific classes.

The on-demand database lists each individual's *most specific* asserted classes
(`PassengerElevator`, `AutomaticDoor`), so the planner, the gateway and the simulator need
ancestry to treat them as `Elevator` or `Door`. The table is kept by hand and tested against the
ontology's named rdfs:subClassOf axioms (tests/domain/test_taxonomy.py), plus LeafPlace -> Place,
which the ontology states as an equivalent-class intersection. `is_a` also accepts class lists that
already contain the ancestors; a class the table does not know is only an instance of itself.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from typing import Final

__all__ = ["PARENT", "ancestors", "is_a", "lineage"]

PARENT: Final[dict[str, str]] = {
    "Object": "EnvironmentalElement", "Place": "EnvironmentalElement", "Robot": "EnvironmentalElement",
    "Door": "Object", "Furniture": "Object", "Appliance": "Object", "Fixture": "Object",
    "Plant": "Object", "Stuff": "Object", "Obstacle": "Object",
    "AutomaticDoor": "Door", "HingedDoor": "Door", "SlidingDoor": "Door", "Gate": "Door",
    **dict.fromkeys(("Table", "Chair", "Desk", "Sofa", "Shelf", "Cabinet", "Bench"), "Furniture"),
    **dict.fromkeys(("Printer", "VendingMachine", "Refrigerator", "WaterPurifier", "Monitor", "CoffeeMachine"),
                    "Appliance"),
    **dict.fromkeys(("FireExtinguisher", "TrashCan", "ElevatorButton", "Sign", "Pillar", "StreetLamp", "Bollard",
                     "FireHydrant"), "Fixture"),
    "PottedPlant": "Plant", "Tree": "Plant",
    "Cup": "Stuff", "Parcel": "Stuff", "Box": "Stuff", "Barricade": "Obstacle",
    "Building": "Place", "Floor": "Place", "Outdoor": "Place", "LeafPlace": "Place",
    "Corridor": "Place", "Room": "Place", "Doorway": "Place", "Elevator": "Place", "Stair": "Place",
    "Road": "Place", "Sidewalk": "Place", "Crosswalk": "Place", "ParkingLot": "Place",
    "Office": "Room", "Laboratory": "Room", "MeetingRoom": "Room", "Restroom": "Room",
    "Cafe": "Room", "Lobby": "Room",
    "PassengerElevator": "Elevator", "FreightElevator": "Elevator",
    "TricycleRobot": "Robot", "DifferentialRobot": "Robot", "OmnidirectionalRobot": "Robot",
}


@functools.cache
def lineage(cls: str) -> tuple[str, ...]:
    """`cls` then its ancestors, nearest first (`PassengerElevator, Elevator, Place, ...`)."""
    out = [cls]
    while out[-1] in PARENT and len(out) < 32:
        out.append(PARENT[out[-1]])
    return tuple(out)


def ancestors(classes: Iterable[str]) -> frozenset[str]:
    """Every class an individual with these asserted classes belongs to."""
    return _ancestors(classes if isinstance(classes, tuple) else tuple(classes))


@functools.cache
def _ancestors(classes: tuple[str, ...]) -> frozenset[str]:
    return frozenset(c for cls in classes for c in lineage(cls))


def is_a(classes: Iterable[str], cls: str) -> bool:
    return cls in ancestors(classes)
