"""The simulated world: the map's explicit-model geometry, and the changes that happen in it.

`SiteMap` is built from on-demand databases (the union over the fleet's robots): leaf places with
centroids, boundaries and heights, doors in doorways, connections. `World` adds what changes:

- hinged doors keep the map's state until an event opens or closes them;
- automatic doors open on their doorway's access hours (`availableStartTime`..`EndTime`, the hour
  of the day being `start_hour + t / 3600`) unless an event closes (locks) them;
- elevators answer wireless calls unless an event cut their communication (the driver adds the
  seeded per-call loss);
- places get blocked and cleared by events (road3's boxes);
- places that take one robot at a time (`services.domain.shared`: elevator cars, doorways narrower
  than two robots, `tosm:singleRobot` places) hold one robot: `enter` refuses a second one
  (`Exclusive.REFUSE`, the default: a failed move), or lets it in and records the violation
  (`Exclusive.COUNT`, for measuring what reservations prevent), or does not look (`Exclusive.OFF`).

Scheduled events (`at` set) are evaluated against the asking robot's own simulated clock. Live
events (`at` None, e.g. from the `<ns>/world/events` key) take effect at once for every robot and
stay in force for their subject until another live event about it. Thread-safe.
"""

from __future__ import annotations

import bisect
import enum
import math
import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from schemas.messages import OnDemandDatabase
from schemas.robot import WorldAck, WorldEvent, WorldEventKind
from services.domain.geometry import contains
from services.domain.shared import shared_places

__all__ = ["PlaceGeo", "DoorGeo", "SiteMap", "World", "Exclusive", "Violation"]


class Exclusive(enum.StrEnum):
    REFUSE = "refuse"  # a second robot may not enter: its move fails (OCCUPIED)
    COUNT = "count"  # it enters, and the violation is recorded (reservations-off comparisons only)
    OFF = "off"


@dataclass(frozen=True)
class Violation:
    place: str
    robot: str  # the robot that entered
    holder: str  # the robot already in it
    t: float  # the entering robot's simulated time


@dataclass(frozen=True)
class PlaceGeo:
    name: str
    classes: tuple[str, ...]
    x: float
    y: float
    z: float
    floor: int | None
    boundary: tuple[tuple[float, float], ...]
    hours: tuple[float | None, float | None] = (None, None)

    def is_a(self, cls: str) -> bool:
        return any(c == cls or c.endswith(cls) for c in self.classes)


@dataclass(frozen=True)
class DoorGeo:
    name: str
    doorway: str
    state: str  # the map's state when the world was built
    automatic: bool
    material: str | None = None


@dataclass(frozen=True)
class SiteMap:
    places: Mapping[str, PlaceGeo]
    doors: Mapping[str, DoorGeo]
    links: Mapping[str, frozenset[str]]
    blocked: frozenset[str] = frozenset()
    shared: Mapping[str, str] = field(default_factory=dict)  # place -> why it takes one robot at a time

    @classmethod
    def from_databases(cls, databases: Iterable[OnDemandDatabase]) -> SiteMap:
        dbs = list(databases)
        places: dict[str, PlaceGeo] = {}
        doors: dict[str, DoorGeo] = {}
        links: dict[str, set[str]] = {}
        blocked: set[str] = set()
        for db in dbs:
            for p in db.places:
                if p.is_leaf and p.x is not None and p.y is not None and p.name not in places:
                    places[p.name] = PlaceGeo(p.name, p.classes, float(p.x), float(p.y), float(p.z or 0.0), p.floor,
                                              tuple(p.boundary), (p.available_start, p.available_end))
                    if p.blocked:
                        blocked.add(p.name)
            for o in db.objects:
                if o.inside is not None and any(c.endswith("Door") or c == "Gate" for c in o.classes):
                    doors.setdefault(o.name, DoorGeo(o.name, o.inside, o.state or "open",
                                                     "AutomaticDoor" in o.classes, o.material))
            for a, b in db.connections:
                links.setdefault(a, set()).add(b)
                links.setdefault(b, set()).add(a)
        return cls(places=places, doors=doors, links={k: frozenset(v) for k, v in links.items()},
                   blocked=frozenset(blocked), shared=shared_places(dbs))

    def place(self, name: str) -> PlaceGeo:
        from ..errors import DriverError

        p = self.places.get(name)
        if p is None:
            raise DriverError(f"{name} is not a leaf place with a position on the simulated map")
        return p

    def leaf_at(self, x: float, y: float, z: float, hint: str = "") -> str | None:
        """The leaf place whose boundary holds (x, y) at height z; `hint` wins ties (shared edges)."""
        h = self.places.get(hint)
        if h is not None and abs(h.z - z) < 1.5 and h.boundary and contains(h.boundary, x, y):
            return hint
        for p in self.places.values():
            if abs(p.z - z) < 1.5 and p.boundary and contains(p.boundary, x, y):
                return p.name
        return None

    def doors_in(self, doorway: str) -> tuple[DoorGeo, ...]:
        return tuple(sorted((d for d in self.doors.values() if d.doorway == doorway), key=lambda d: d.name))

    def elevator_stop(self, elevator: str, *, z: float | None = None, floor: int | None = None,
                      towards: str | None = None) -> PlaceGeo | None:
        """The doorway in front of `elevator` at height z, on a floor, or leading to `towards`."""
        for name in sorted(self.links.get(elevator, ())):
            dw = self.places.get(name)
            if dw is None:
                continue
            if towards is not None and towards in self.links.get(name, ()):
                return dw
            if z is not None and abs(dw.z - z) < 1.5 and towards is None and floor is None:
                return dw
            if floor is not None and (dw.floor == floor or any(
                    self.places[n].floor == floor for n in self.links.get(name, ()) if n in self.places and n != elevator)):
                return dw
        return None


@dataclass
class World:
    site: SiteMap
    start_hour: float = 10.0  # the hour of the day at simulated time 0
    _timeline: list[tuple[float, int, WorldEvent]] = field(default_factory=list, repr=False)
    _live: dict[tuple[str, str], WorldEvent] = field(default_factory=dict, repr=False)
    exclusive: Exclusive = Exclusive.REFUSE
    violations: list[Violation] = field(default_factory=list)
    _seq: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _occupants: dict[str, set[str]] = field(default_factory=dict, repr=False)  # shared place -> robots in it
    _removed: set[str] = field(default_factory=set, repr=False)  # robots taken out of the building

    # ----------------------------------------------------------------- one robot at a time
    def enter(self, robot: str, place: str, t: float) -> str:
        """A robot starts entering `place`: "" when it may, else why not (another robot is in it)."""
        if place not in self.site.shared or self.exclusive is Exclusive.OFF:
            return ""
        with self._lock:
            if robot in self._removed:
                return ""  # taken out of the building: it occupies nothing any more
            inside = self._occupants.setdefault(place, set())
            others = sorted(inside - {robot})
            if others and self.exclusive is Exclusive.REFUSE:
                return (f"{others[0]} is in {place} ({self.site.shared[place]}): {robot} may not enter "
                        f"at t={t:.1f} s")
            if others and self.exclusive is Exclusive.COUNT:
                self.violations.append(Violation(place=place, robot=robot, holder=others[0], t=round(t, 3)))
            inside.add(robot)
        return ""

    def leave(self, robot: str, place: str) -> None:
        with self._lock:
            self._occupants.get(place, set()).discard(robot)

    def remove(self, robot: str) -> None:
        """The robot is taken out of the building (a dead robot carried away): out of every shared
        place now, and in none it would still enter (its driver may run on until it is stopped)."""
        with self._lock:
            self._removed.add(robot)
            for inside in self._occupants.values():
                inside.discard(robot)

    def occupants(self, place: str) -> tuple[str, ...]:
        with self._lock:
            return tuple(sorted(self._occupants.get(place, ())))

    def hour(self, t: float) -> float:
        return (self.start_hour + t / 3600.0) % 24.0

    # ----------------------------------------------------------------- changes
    def apply(self, event: WorldEvent) -> WorldAck:
        why = self._check(event)
        if why:
            return WorldAck(applied=False, reason=why, events=self.count())
        with self._lock:
            self._seq += 1
            if event.at is None:
                self._live[(_topic(event.kind), event.subject)] = event
            else:
                bisect.insort(self._timeline, (event.at, self._seq, event), key=lambda e: (e[0], e[1]))
            n = len(self._timeline) + len(self._live)
        return WorldAck(applied=True, events=n)

    def count(self) -> int:
        with self._lock:
            return len(self._timeline) + len(self._live)

    def _check(self, e: WorldEvent) -> str:
        topic = _topic(e.kind)
        if topic == "place" and e.subject not in self.site.places:
            return f"{e.subject} is not a leaf place of the simulated map"
        if topic == "door" and e.subject not in self.site.doors:
            return f"{e.subject} is not a door of the simulated map (doors: hinged, automatic, gates)"
        if topic == "elevator" and not (e.subject in self.site.places and self.site.places[e.subject].is_a("Elevator")):
            return f"{e.subject} is not an elevator of the simulated map"
        if e.at is not None and (not math.isfinite(e.at) or e.at < 0):
            return f"event time {e.at} must be a finite number of simulated seconds >= 0"
        return ""

    def _latest(self, topic: str, subject: str, t: float) -> WorldEvent | None:
        with self._lock:
            live = self._live.get((topic, subject))
            if live is not None:
                return live
            last = None
            for at, _seq, ev in self._timeline:
                if at > t:
                    break
                if ev.subject == subject and _topic(ev.kind) == topic:
                    last = ev
            return last

    # ------------------------------------------------------------------ state
    def blocked(self, place: str, t: float) -> bool:
        ev = self._latest("place", place, t)
        return ev.kind is WorldEventKind.PLACE_BLOCKED if ev is not None else place in self.site.blocked

    def door_state(self, door: str, t: float) -> str:
        d = self.site.doors.get(door)
        ev = self._latest("door", door, t)
        if ev is not None:
            if ev.kind is WorldEventKind.DOOR_CLOSED:
                return "closed"
            if d is None or not d.automatic:
                return "open"
        if d is None:
            return "unknown"
        if d.automatic:
            dw = self.site.places.get(d.doorway)
            start, end = dw.hours if dw is not None else (None, None)
            h = self.hour(t)
            return "closed" if (start is not None and h < start) or (end is not None and h > end) else "open"
        return d.state

    def elevator_comm(self, elevator: str, t: float) -> bool:
        ev = self._latest("elevator", elevator, t)
        return ev is None or ev.kind is not WorldEventKind.ELEVATOR_COMM_LOST


def _topic(kind: WorldEventKind) -> str:
    return {WorldEventKind.PLACE_BLOCKED: "place", WorldEventKind.PLACE_CLEARED: "place",
            WorldEventKind.DOOR_OPENED: "door", WorldEventKind.DOOR_CLOSED: "door",
            WorldEventKind.ELEVATOR_COMM_LOST: "elevator", WorldEventKind.ELEVATOR_COMM_RESTORED: "elevator",
            WorldEventKind.ROBOT_PLACED: "robot"}[kind]
