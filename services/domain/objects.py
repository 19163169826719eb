"""The object classes perception knows and the simulator paints: ontology class, nominal size,
and the fiducial code on each side face (both ends must read the same table). Pure data.

Why fiducials: no package on the registry ships detector weights for the TOSM classes, so the
default detector reads ArUco markers (DICT_4X4_250, built into OpenCV). A marker encodes the CLASS
and the FACE of the box it is painted on — never the individual — so identity still has to come
from position and class, as it would with a learned detector (YOLO gives a class and a box). The
face tells which half-extent to shift by to get from the visible surface to the object's centre.

Sizes (width along the object's x, depth along y, height; metres) stand in for the TOSM implicit
model, which the site data does not carry; they are typical dimensions of each kind of thing.
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["ObjectClass", "CLASSES", "BY_NAME", "marker_id", "from_marker", "FACES", "half_extent",
           "size_radius", "MARKER_DICT"]

MARKER_DICT = "DICT_4X4_250"
FACES = 4  # side faces: 0 = +x, 1 = +y, 2 = -x, 3 = -y (object frame)


@dataclasses.dataclass(frozen=True)
class ObjectClass:
    name: str
    size: tuple[float, float, float]  # w (x), d (y), h (z)
    code: int  # index in CLASSES


_SIZES: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("Table", (1.2, 0.8, 0.75)), ("Chair", (0.5, 0.5, 0.9)), ("Desk", (1.4, 0.7, 0.75)),
    ("Sofa", (1.8, 0.8, 0.8)), ("Shelf", (1.0, 0.4, 1.8)), ("Cabinet", (0.8, 0.5, 1.2)),
    ("Bench", (1.5, 0.45, 0.45)), ("Printer", (0.6, 0.5, 0.5)), ("VendingMachine", (1.0, 0.8, 1.8)),
    ("Refrigerator", (0.7, 0.7, 1.7)), ("WaterPurifier", (0.35, 0.35, 1.1)), ("Monitor", (0.6, 0.2, 0.45)),
    ("CoffeeMachine", (0.4, 0.4, 0.5)), ("FireExtinguisher", (0.3, 0.3, 0.6)), ("TrashCan", (0.4, 0.4, 0.7)),
    ("ElevatorButton", (0.3, 0.1, 0.4)), ("Sign", (0.6, 0.1, 1.2)), ("Pillar", (0.6, 0.6, 2.5)),
    ("StreetLamp", (0.3, 0.3, 3.0)), ("Bollard", (0.25, 0.25, 0.9)), ("FireHydrant", (0.35, 0.35, 0.8)),
    ("PottedPlant", (0.5, 0.5, 1.0)), ("Tree", (0.6, 0.6, 3.0)), ("Cup", (0.1, 0.1, 0.12)),
    ("Parcel", (0.4, 0.3, 0.3)), ("Box", (0.5, 0.5, 0.5)), ("Barricade", (1.5, 0.4, 1.0)),
)

CLASSES: tuple[ObjectClass, ...] = tuple(ObjectClass(n, s, i) for i, (n, s) in enumerate(_SIZES))
BY_NAME: dict[str, ObjectClass] = {c.name: c for c in CLASSES}


def marker_id(cls: str, face: int) -> int:
    return BY_NAME[cls].code * FACES + face


def from_marker(marker: int) -> tuple[ObjectClass, int] | None:
    code, face = divmod(int(marker), FACES)
    if not 0 <= code < len(CLASSES):
        return None
    return CLASSES[code], face


def half_extent(cls: str, face: int) -> float:
    """Distance from the centre of a side face to the object's vertical axis."""
    w, d, _h = BY_NAME[cls].size
    return (w if face % 2 == 0 else d) / 2.0


def size_radius(cls: str) -> float:
    """Half the footprint diagonal (m); 0.25 for a class we have no size for."""
    c = BY_NAME.get(cls)
    if c is None:
        return 0.25
    return 0.5 * math.hypot(c.size[0], c.size[1])


TEXTURE_PPM = 200.0  # texture pixels per metre of face
MARKER_FRACTION = 0.7  # white marker square: this fraction of the face's smaller side


def marker_layout(face_w: float, face_h: float) -> tuple[int, int, int, int]:
    """How the simulator paints a face: (texture width, height, white square side, quiet zone) in
    texture pixels; the black marker is `side - 2 * quiet` pixels wide, centred on the face."""
    tw, th = max(8, int(face_w * TEXTURE_PPM)), max(8, int(face_h * TEXTURE_PPM))
    side = int(min(tw, th) * MARKER_FRACTION)
    return tw, th, side, max(2, side // 6)


def marker_black_side(face_w: float, face_h: float) -> float:
    """Side of the black marker square in metres, as painted (the corners ArUco finds)."""
    tw, _th, side, quiet = marker_layout(face_w, face_h)
    return (side - 2 * quiet) * face_w / (tw - 1)
