"""The part of the TOSM class hierarchy the planner relies on (tbox_vocab.md), as data.

The on-demand database lists each individual's *most specific* asserted classes
(`PassengerElevator`, `AutomaticDoor`), so the planner needs ancestry to treat them as `Elevator`
or `Door`. Decision: this small table is the planner's source of ancestry; `is_a` also accepts
class lists that already contain the ancestors, and a class the table does not know is only an
instance of itself. Keep it in step with `services/knowledge/ontology/tosm.ttl`.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from typing import Final

__all__ = ["PARENT", "ancestors", "is_a", "lineage"]

PARENT: Final[dict[str, str]] = {
    "Object": "EnvironmentalElement", "Place": "EnvironmentalElement",
    "Door": "Object", "Furniture": "Object", "Appliance": "Object", "Fixture": "Object",
    "Plant": "Object", "Stuff": "Object", "Obstacle": "Object",
    "AutomaticDoor": "Door", "HingedDoor": "Door", "SlidingDoor": "Door", "Gate": "Door",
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
