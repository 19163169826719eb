"""Generated sites for scaling runs: N buildings x floors x rooms per floor, elevators in every
building, an outdoor road grid joining the buildings' entrances, objects in every room, and the
paper's four robot kinds. Seeded and deterministic: the same parameters give byte-identical Turtle.

Layout of building k (x offset 40 m apart per 8 m corridor segment): elevator shafts at the west end,
a corridor spine (y 8..12) of ceil(rooms/2) segments, rooms south and north of it, each behind a
doorway with a door; the entrance on floor 1 leads from the last segment to the nearest cell of the
road grid, which lies south of the buildings.
"""

from __future__ import annotations

import dataclasses
import math
import random
import re

from .model import FLOOR_HEIGHT, Rect, RobotSpec, SiteBuilder, SiteModel

__all__ = ["GenParams", "SIZES", "build", "parse_params", "GenSpecError"]

_FURNITURE = ("Table", "Chair", "Desk", "Shelf", "Cabinet", "Printer", "Monitor", "TrashCan",
              "FireExtinguisher", "PottedPlant", "WaterPurifier", "Sofa")
_ROOMS = ("Office", "Laboratory", "MeetingRoom", "Office", "Restroom", "Office")
_SEG = 8.0  # corridor segment length (m)
_CELL = 12.0  # road cell size (m)


class GenSpecError(ValueError):
    """A generator specification that does not parse or has values out of range."""


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class GenParams:
    buildings: int = 3
    floors: int = 4
    rooms: int = 10
    elevators: int = 2
    grid: tuple[int, int] = (6, 7)
    objects: int = 2  # per room
    seed: int = 42

    def __post_init__(self) -> None:
        for f in ("buildings", "floors", "rooms", "elevators", "objects"):
            v = getattr(self, f)
            if not (0 <= v <= 10_000) or (f != "objects" and v < 1):
                raise GenSpecError(f"{f}={v} is out of range")
        if min(self.grid) < 1 or max(self.grid) > 1000:
            raise GenSpecError(f"grid={self.grid[0]}x{self.grid[1]} is out of range")

    @property
    def name(self) -> str:
        g = f"{self.grid[0]}x{self.grid[1]}"
        return (f"gen_b{self.buildings}_f{self.floors}_r{self.rooms}_e{self.elevators}_g{g}"
                f"_o{self.objects}_s{self.seed}")


# About 10x and 100x the paper site's 270 individuals.
SIZES = {
    "x10": GenParams(buildings=6, floors=6, rooms=12, elevators=2, grid=(10, 10), objects=2, seed=10),
    "x100": GenParams(buildings=20, floors=10, rooms=20, elevators=3, grid=(30, 30), objects=3, seed=100),
}

_KEYS = {"buildings", "floors", "rooms", "elevators", "grid", "objects", "seed"}


def parse_params(text: str) -> GenParams:
    """`buildings=3,floors=4,rooms=10,grid=6x7,seed=42` (any subset; the rest default)."""
    kw: dict[str, object] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, value = part.partition("=")
        key = key.strip()
        if not sep or key not in _KEYS:
            raise GenSpecError(f"bad generator parameter {part!r}; known: {', '.join(sorted(_KEYS))}")
        if key == "grid":
            m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", value)
            if not m:
                raise GenSpecError(f"grid must look like 6x7, not {value!r}")
            kw["grid"] = (int(m.group(1)), int(m.group(2)))
        else:
            try:
                kw[key] = int(value)
            except ValueError:
                raise GenSpecError(f"{key} must be an integer, not {value!r}") from None
    return GenParams(**kw)  # type: ignore[arg-type]


def build(p: GenParams) -> SiteModel:
    rng = random.Random(p.seed)
    b = SiteBuilder(p.name, f"Generated TOSM site {p.name}",
                    "Synthetic site from services/knowledge/sitegen/generate.py: "
                    f"{p.buildings} buildings x {p.floors} floors x {p.rooms} rooms, {p.elevators} elevators "
                    f"each, a {p.grid[0]}x{p.grid[1]} road grid, seed {p.seed}.")
    segs = math.ceil(p.rooms / 2)
    width = 6.0 + segs * _SEG
    pitch = width + 10.0
    gx, gy = p.grid
    total = max(pitch * p.buildings, gx * _CELL)
    cell_w = total / gx
    b.place("outdoor1", "Outdoor", (), Rect(0, -gy * _CELL - 4, total, 0), 0)
    for i in range(gy):
        for j in range(gx):
            y1 = -4 - i * _CELL
            b.place(f"road{i}_{j}", "Road", "outdoor1", Rect(j * cell_w, y1 - _CELL, (j + 1) * cell_w, y1), 0)
            if j:
                b.connect(f"road{i}_{j - 1}", f"road{i}_{j}")
            if i:
                b.connect(f"road{i - 1}_{j}", f"road{i}_{j}")
    for j in range(0, gx, 3):
        b.obj("StreetLamp", f"road0_{j}", 0.5, 0.5, 2.0)
    buildings = [f"building{k + 1}" for k in range(p.buildings)]
    for k in range(p.buildings):
        _building(b, rng, p, k + 1, k * pitch, width, segs, cell_w)
    first = "corridor1_1_1"
    robots = (
        ("nrlab04_1", "TricycleRobot", (*buildings, "outdoor1"), 0.8, 0.27, False, first),
        ("kirobot1", "DifferentialRobot", tuple(buildings), 0.55, 0.64, True, first),
        ("nrlab02_1", "DifferentialRobot", tuple(buildings), 0.9, 0.6, False, first),
        ("smartcookie1", "OmnidirectionalRobot", ("outdoor1",), 1.2, 1.2, False, "road0_0"),
    )
    for name, cls, where, fp, v, manip, loc in robots:
        b.robot(RobotSpec(name=name, cls=cls, working_at=where, footprint=fp, velocity=v, manipulator=manip,
                          assigned_at=10.0, located_at=loc))
    b.obj("Box", first, 0.5, 0.5, 0.3, name="stuff1", located_at=first)
    return b.build()


def _building(b: SiteBuilder, rng: random.Random, p: GenParams, k: int, x0: float, width: float, segs: int,
              cell_w: float) -> None:
    bname = f"building{k}"
    b.place(bname, "Building", (), Rect(x0, 0, x0 + width, 20), 1)
    shaft_h = 20.0 / p.elevators
    elevators = []
    for e in range(p.elevators):
        ev = f"elevator{k}_{e + 1}"
        kind = "FreightElevator" if e == p.elevators - 1 else "PassengerElevator"
        b.place(ev, kind, bname, Rect(x0, e * shaft_h, x0 + 5.4, (e + 1) * shaft_h), 1,
                can_open=(e != 0 or p.elevators == 1), height=p.floors * FLOOR_HEIGHT)
        elevators.append(ev)
    for f in range(1, p.floors + 1):
        floor = f"floor{k}_{f}"
        b.place(floor, "Floor", bname, Rect(x0, 0, x0 + width, 20), f, height=FLOOR_HEIGHT)
        corridors = []
        for s in range(segs):
            cx = x0 + 6.0 + s * _SEG
            corridors.append(b.place(f"corridor{k}_{f}_{s + 1}", "Corridor", floor, Rect(cx, 8, cx + _SEG, 12), f))
        b.chain(*corridors)
        for e, ev in enumerate(elevators):
            y = e * shaft_h
            b.doorway(f"doorway{k}_{f}_e{e + 1}", floor, Rect(x0 + 5.4, y + 0.2, x0 + 6.0, y + shaft_h - 0.2), f,
                      (corridors[0], ev), 1.4)
        for r in range(p.rooms):
            s, north = divmod(r, 2)
            cx = x0 + 6.0 + s * _SEG
            room = b.place(f"room{k}_{f}_{r + 1}", _ROOMS[r % len(_ROOMS)], floor,
                           Rect(cx, 12.6, cx + _SEG, 20) if north else Rect(cx, 0, cx + _SEG, 7.4), f)
            dy = (12.0, 12.6) if north else (7.4, 8.0)
            dw = b.doorway(f"doorway{k}_{f}_{r + 1}", floor, Rect(cx + 3.5, dy[0], cx + 4.5, dy[1]), f,
                           (room, corridors[s]), 1.0)
            material = "steel" if rng.random() < 0.3 else "wood"
            b.door("HingedDoor", dw, material, "closed" if rng.random() < 0.1 else "open")
            for _ in range(p.objects):
                b.obj(rng.choice(_FURNITURE), room, rng.uniform(0.1, 0.9), rng.uniform(0.1, 0.9), 0.5)
    # the entrance: from the last corridor segment of floor 1 to the road cell below the building
    last = f"corridor{k}_1_{segs}"
    column = min(int((x0 + width / 2) / cell_w), p.grid[0] - 1)
    dw = b.doorway(f"doorway{k}_entrance", f"floor{k}_1", Rect(x0 + width - 4, 0, x0 + width - 2, 0.6), 1,
                   (last, f"road0_{column}"), 1.8)
    b.door("AutomaticDoor", dw, "glass", "closed")
