"""The site model the builders fill in: places, objects, robots and connections as plain records.

A builder (`paper.py`, `skku.py`, `generate.py`) calls `SiteBuilder` methods; `build()` checks every
reference and returns a frozen `SiteModel`, which `turtle.py` renders. Pure: no I/O.

Conventions (shared with the rest of tosmnav): metres in the site frame, places are axis-aligned
rectangles (their centroid is the place's position), floors are 4 m apart in z, floorLevel 0 is
outdoors, times of day are hours.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

__all__ = [
    "Rect", "PlaceSpec", "ObjectSpec", "RobotSpec", "SiteModel", "SiteBuilder", "SiteModelError",
    "FLOOR_HEIGHT", "SENSING_OF",
]

FLOOR_HEIGHT = 4.0
SENSING_OF = {"glass": "ultrasonic", "wood": "depth", "steel": "depth"}


class SiteModelError(ValueError):
    """A builder referred to something that does not exist, or defined a name twice."""


@dataclasses.dataclass(frozen=True, slots=True)
class Rect:
    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self) -> None:
        if not (self.x1 > self.x0 and self.y1 > self.y0):
            raise SiteModelError(f"empty rectangle {self}")

    @property
    def centre(self) -> tuple[float, float]:
        return ((self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2)

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def length(self) -> float:
        return self.y1 - self.y0

    def corners(self) -> tuple[tuple[float, float], ...]:
        return ((self.x0, self.y0), (self.x1, self.y0), (self.x1, self.y1), (self.x0, self.y1))

    def contains(self, x: float, y: float) -> bool:
        return self.x0 <= x <= self.x1 and self.y0 <= y <= self.y1

    def at(self, fx: float, fy: float) -> tuple[float, float]:
        """The point at fractions (fx, fy) of the rectangle (0..1 each)."""
        return (self.x0 + fx * self.width, self.y0 + fy * self.length)

    def wkt(self) -> str:
        pts = self.corners() + (self.corners()[0],)
        return "POLYGON((" + ", ".join(f"{_n(x)} {_n(y)}" for x, y in pts) + "))"


def _n(v: float) -> str:
    r = round(float(v), 3)
    return repr(r + 0.0)  # -0.0 -> 0.0


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class PlaceSpec:
    name: str
    cls: str
    parents: tuple[str, ...]
    rect: Rect
    floor: int
    z: float
    entrance: float | None = None  # doorways
    start: float | None = None  # doorways with fixed access hours
    end: float | None = None
    can_open: bool | None = None  # elevators
    height: float | None = None


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class ObjectSpec:
    name: str
    cls: str
    inside: str
    x: float
    y: float
    z: float
    material: str | None = None  # doors
    state: str | None = None  # doors
    located_at: str | None = None  # movable stuff also says where it is


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class RobotSpec:
    name: str
    cls: str
    working_at: tuple[str, ...]
    footprint: float
    velocity: float
    manipulator: bool
    assigned_at: float
    located_at: str


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class SiteModel:
    name: str
    label: str
    comment: str
    places: tuple[PlaceSpec, ...]
    objects: tuple[ObjectSpec, ...]
    robots: tuple[RobotSpec, ...]
    connections: tuple[tuple[str, str], ...]  # each unordered pair once, in insertion order
    place_extent: bool = True  # write width/length of places
    rules: tuple[str, ...] = ()  # rule keys understood by turtle.render (site-specific SWRL)

    def leaf_names(self) -> frozenset[str]:
        parents = {p for pl in self.places for p in pl.parents}
        return frozenset(pl.name for pl in self.places if pl.name not in parents)

    def place(self, name: str) -> PlaceSpec:
        for pl in self.places:
            if pl.name == name:
                return pl
        raise KeyError(name)


class SiteBuilder:
    """Collects a site; names are TOSM local names (`corridor11`)."""

    def __init__(self, name: str, label: str, comment: str) -> None:
        self._name, self._label, self._comment = name, label, comment
        self._places: dict[str, PlaceSpec] = {}
        self._objects: dict[str, ObjectSpec] = {}
        self._robots: dict[str, RobotSpec] = {}
        self._conn: dict[frozenset[str], tuple[str, str]] = {}
        self._counters: dict[str, int] = {}

    # ------------------------------------------------------------------ places
    def place(self, name: str, cls: str, parents: str | Iterable[str], rect: Rect, floor: int,
              z: float | None = None, *, entrance: float | None = None, start: float | None = None,
              end: float | None = None, can_open: bool | None = None, height: float | None = None) -> str:
        if name in self._places or name in self._objects:
            raise SiteModelError(f"{name} defined twice")
        par = (parents,) if isinstance(parents, str) else tuple(parents)
        zz = z if z is not None else (FLOOR_HEIGHT * (floor - 1) if floor > 0 else 0.0)
        self._places[name] = PlaceSpec(name=name, cls=cls, parents=par, rect=rect, floor=floor, z=zz,
                                       entrance=entrance, start=start, end=end, can_open=can_open, height=height)
        return name

    def connect(self, a: str, b: str) -> None:
        if a == b:
            raise SiteModelError(f"{a} connected to itself")
        self._conn.setdefault(frozenset((a, b)), (a, b))

    def chain(self, *names: str) -> None:
        for a, b in zip(names, names[1:], strict=False):
            self.connect(a, b)

    def doorway(self, name: str, parents: str | Iterable[str], rect: Rect, floor: int, sides: tuple[str, str],
                entrance: float, start: float | None = None, end: float | None = None) -> str:
        """A doorway place joining `sides` (both get an isConnectedTo to it)."""
        self.place(name, "Doorway", parents, rect, floor, entrance=entrance, start=start, end=end)
        self.connect(sides[0], name)
        self.connect(name, sides[1])
        return name

    def has_place(self, name: str) -> bool:
        return name in self._places

    def rect_of(self, name: str) -> Rect:
        return self._places[name].rect

    # ----------------------------------------------------------------- objects
    def obj(self, cls: str, inside: str, fx: float = 0.5, fy: float = 0.5, dz: float = 0.0,
            name: str | None = None, **extra: object) -> str:
        if inside not in self._places:
            raise SiteModelError(f"object inside unknown place {inside}")
        if name is None:
            key = cls.lower()
            self._counters[key] = self._counters.get(key, 0) + 1
            name = f"{key}{self._counters[key]}"
            while name in self._objects or name in self._places:
                self._counters[key] += 1
                name = f"{key}{self._counters[key]}"
        if name in self._objects or name in self._places:
            raise SiteModelError(f"{name} defined twice")
        pl = self._places[inside]
        x, y = pl.rect.at(fx, fy)
        self._objects[name] = ObjectSpec(name=name, cls=cls, inside=inside, x=x, y=y, z=pl.z + dz,
                                         **extra)  # type: ignore[arg-type]
        return name

    def door(self, cls: str, doorway: str, material: str, state: str, name: str | None = None) -> str:
        return self.obj(cls, doorway, 0.5, 0.5, 1.0, name=name, material=material, state=state)

    # ------------------------------------------------------------------ robots
    def robot(self, spec: RobotSpec) -> None:
        if spec.name in self._robots:
            raise SiteModelError(f"{spec.name} defined twice")
        self._robots[spec.name] = spec

    # ------------------------------------------------------------------- build
    def build(self, place_extent: bool = True, rules: tuple[str, ...] = ()) -> SiteModel:
        names = set(self._places)
        for pl in self._places.values():
            for p in pl.parents:
                if p not in names:
                    raise SiteModelError(f"{pl.name} is inside unknown place {p}")
        for a, b in self._conn.values():
            for n in (a, b):
                if n not in names:
                    raise SiteModelError(f"connection to unknown place {n}")
        for o in self._objects.values():
            if o.located_at is not None and o.located_at not in names:
                raise SiteModelError(f"{o.name} located at unknown place {o.located_at}")
        for r in self._robots.values():
            for n in (*r.working_at, r.located_at):
                if n not in names:
                    raise SiteModelError(f"{r.name} refers to unknown place {n}")
        return SiteModel(name=self._name, label=self._label, comment=self._comment,
                         places=tuple(self._places.values()), objects=tuple(self._objects.values()),
                         robots=tuple(self._robots.values()), connections=tuple(self._conn.values()),
                         place_extent=place_extent, rules=rules)
