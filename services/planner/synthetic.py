"""Synthetic on-demand databases of any size, for tests and benchmarks (seeded, deterministic).

One building with `floors` floors; each floor a chain of `segments` corridor segments with a
room behind a doorway at every segment (hinged wooden doors, some closed when `closed_every`),
a passenger elevator at the west end and a freight elevator at the east end, both with one
doorway per floor; a lobby doorway with a glass automatic door (hours 7.0-22.0) joins floor 1 to
an outdoor road grid of `grid` = (columns, rows) roads, some roads missing. Coordinates jitter
with the seed so that shortest paths are unique.
"""

from __future__ import annotations

import random

from schemas.messages import DoorState, ObjectInfo, OnDemandDatabase, PlaceInfo, SensorKind

__all__ = ["synthetic_db"]


def synthetic_db(*, floors: int = 3, segments: int = 10, grid: tuple[int, int] = (6, 7), seed: int = 1,
                 robot: str = "robot1", velocity: float = 0.5, closed_every: int = 0,
                 missing_roads: int = 3, assigned_at: float = 10.0) -> OnDemandDatabase:
    rng = random.Random(seed)

    def j() -> float:
        return round(rng.uniform(-0.4, 0.4), 3)

    places: list[PlaceInfo] = [
        PlaceInfo(name="building1", classes=("Building",), is_leaf=False),
        PlaceInfo(name="outdoor1", classes=("Outdoor",), is_leaf=False),
    ]
    objects: list[ObjectInfo] = []
    links: list[tuple[str, str]] = []
    cols, rows = grid
    east = segments * 6.0
    for f in range(1, floors + 1):
        fl = f"floor{f}"
        z = (f - 1) * 4.0
        places.append(PlaceInfo(name=fl, classes=("Floor",), is_leaf=False, inside=("building1",), floor=f))
        for i in range(segments):
            c, room, dw = f"corridor{f}_{i}", f"room{f}_{i}", f"doorway{f}_{i}"
            places += [
                PlaceInfo(name=c, classes=("Corridor",), is_leaf=True, inside=(fl,), x=i * 6.0 + j(), y=j(), z=z, floor=f),
                PlaceInfo(name=room, classes=("Office",), is_leaf=True, inside=(fl,), x=i * 6.0 + j(), y=7.0 + j(),
                          z=z, floor=f),
                PlaceInfo(name=dw, classes=("Doorway",), is_leaf=True, inside=(fl,), x=i * 6.0, y=3.0, z=z, floor=f,
                          entrance_size=1.2),
            ]
            state = DoorState.CLOSED if closed_every and (f * segments + i) % closed_every == 0 else DoorState.OPEN
            objects.append(ObjectInfo(name=f"door{f}_{i}", classes=("HingedDoor",), inside=dw, x=i * 6.0, y=3.0, z=z,
                                      material="wood", sensing=SensorKind.DEPTH, state=state))
            links += [(c, dw), (dw, room)]
            if i:
                links.append((f"corridor{f}_{i - 1}", c))
        for ev, x, end in (("elevator1", -3.0, 0), ("elevator2", east, segments - 1)):
            dw = f"{ev}_doorway{f}"
            places.append(PlaceInfo(name=dw, classes=("Doorway",), is_leaf=True, inside=(fl,), x=x + (1.5 if end == 0 else -1.5),
                                    y=0.0, z=z, floor=f, entrance_size=1.5))
            links += [(f"corridor{f}_{end}", dw), (dw, ev)]
    places.append(PlaceInfo(name="elevator1", classes=("PassengerElevator",), is_leaf=True, inside=("building1",),
                            x=-3.0, y=0.0, can_be_opened_by_robot=True))
    places.append(PlaceInfo(name="elevator2", classes=("FreightElevator",), is_leaf=True, inside=("building1",),
                            x=east, y=0.0, can_be_opened_by_robot=True))
    # the lobby door and the outdoor grid south of the building
    places.append(PlaceInfo(name="doorway_lobby", classes=("Doorway",), is_leaf=True, inside=("floor1",), x=0.0, y=-3.0,
                            floor=1, entrance_size=2.0, available_start=7.0, available_end=22.0))
    objects.append(ObjectInfo(name="automaticdoor_lobby", classes=("AutomaticDoor",), inside="doorway_lobby",
                              x=0.0, y=-3.0, material="glass", sensing=SensorKind.ULTRASONIC,
                              state=DoorState.CLOSED))
    links.append(("corridor1_0", "doorway_lobby"))
    gone: set[tuple[int, int]] = set()
    while len(gone) < min(missing_roads, max(0, cols * rows - 2)):
        gone.add((rng.randrange(cols), rng.randrange(1, rows) if rows > 1 else 0))
    for cx in range(cols):
        for cy in range(rows):
            if (cx, cy) in gone:
                continue
            name = f"road{cx}_{cy}"
            places.append(PlaceInfo(name=name, classes=("Road",), is_leaf=True, inside=("outdoor1",),
                                    x=cx * 9.0 + j() * 3, y=-8.0 - cy * 9.0 + j() * 3, floor=0))
            if cx and (cx - 1, cy) not in gone:
                links.append((f"road{cx - 1}_{cy}", name))
            if cy and (cx, cy - 1) not in gone:
                links.append((f"road{cx}_{cy - 1}", name))
    links.append(("doorway_lobby", "road0_0"))
    leafs = sorted(p.name for p in places if p.is_leaf)
    return OnDemandDatabase(
        robot=robot, robot_classes=("DifferentialRobot",), revision=1, velocity=velocity, footprint=0.6,
        has_manipulator=False, assigned_at=assigned_at, located_at="corridor1_1",
        can_working_at_asserted=("building1", "outdoor1"), can_working_at=tuple(leafs),
        places=tuple(places), objects=tuple(objects),
        connections=tuple(sorted({(a, b) if a <= b else (b, a) for a, b in links})),
        relationships=len(links))
