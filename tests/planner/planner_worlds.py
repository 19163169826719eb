"""Small hand-built on-demand databases with known answers, shared by the planner's tests.

`mini()`: building1 with two floors and outdoor1 with a 3x3 road grid.

    floor 2:   c23(0,0) - c22(10,0) - c21(20,0) -[ev1_d2]- ev1 (freight, 25,0)
    floor 1:   c11(0,0) - c12(10,0) - c13(20,0) -[ev1_d1]- ev1;  ev1 -[ev1_out]- r20
               c12 -[doorway14: glass automatic door, closed]- room14 (10,8)
               c13 -[doorway15: wooden hinged door, closed]- room15 (20,8)   (unusable)
               c12 -[doorway16: entrance 0.4 m]- room16 (10,-6)               (too narrow)
               c11 -[dw_lobby: hours 7.0-22.0]- r00
               ev2 (passenger, cannot be opened) joins c11 and c23 through ev2_d1 / ev2_d2
    outdoor:   r00(0,-10) r10(10,-10) r20(20,-10) / r01 r11 r21 (y=-20) / r02 r12 r22 (y=-30), 4-connected
Robot bot1: velocity 1.0 m/s, footprint 0.5 m, canWorkingAt building1 and outdoor1, at c11, 10.0 h.
"""

from __future__ import annotations

from schemas.messages import DoorState, ObjectInfo, OnDemandDatabase, PlaceInfo, SensorKind


def _p(name: str, cls: str, x: float | None, y: float | None, inside: str, floor: int, **kw: object) -> PlaceInfo:
    return PlaceInfo(name=name, classes=(cls,), is_leaf=True, inside=(inside,), x=x, y=y, floor=floor, **kw)  # type: ignore[arg-type]


def mini(*, robot: str = "bot1", at: str = "c11", assigned_at: float = 10.0, manipulator: bool = False,
         blocked: tuple[str, ...] = (), extra_cnt: tuple[str, ...] = ()) -> OnDemandDatabase:
    places = [
        PlaceInfo(name="building1", classes=("Building",), is_leaf=False),
        PlaceInfo(name="floor1", classes=("Floor",), is_leaf=False, inside=("building1",), floor=1),
        PlaceInfo(name="floor2", classes=("Floor",), is_leaf=False, inside=("building1",), floor=2),
        PlaceInfo(name="outdoor1", classes=("Outdoor",), is_leaf=False),
        _p("c11", "Corridor", 0, 0, "floor1", 1), _p("c12", "Corridor", 10, 0, "floor1", 1),
        _p("c13", "Corridor", 20, 0, "floor1", 1),
        _p("room14", "Office", 10, 8, "floor1", 1), _p("room15", "Laboratory", 20, 8, "floor1", 1),
        _p("room16", "Office", 10, -6, "floor1", 1),
        _p("doorway14", "Doorway", 10, 4, "floor1", 1, entrance_size=1.2),
        _p("doorway15", "Doorway", 20, 4, "floor1", 1, entrance_size=1.2),
        _p("doorway16", "Doorway", 10, -3, "floor1", 1, entrance_size=0.4),
        _p("dw_lobby", "Doorway", 0, -5, "floor1", 1, entrance_size=2.0, available_start=7.0, available_end=22.0),
        _p("ev1_d1", "Doorway", 23, 0, "floor1", 1, entrance_size=2.0),
        _p("ev1_out", "Doorway", 25, -4, "floor1", 1, entrance_size=2.0),
        _p("ev1_d2", "Doorway", 23, 0, "floor2", 2, entrance_size=2.0),
        PlaceInfo(name="ev1", classes=("FreightElevator",), is_leaf=True, inside=("building1",), x=25, y=0,
                  can_be_opened_by_robot=True),
        _p("ev2_d1", "Doorway", -2, 0, "floor1", 1, entrance_size=1.0),
        _p("ev2_d2", "Doorway", -2, 0, "floor2", 2, entrance_size=1.0),
        PlaceInfo(name="ev2", classes=("PassengerElevator",), is_leaf=True, inside=("building1",), x=-5, y=0,
                  can_be_opened_by_robot=False),
        _p("c21", "Corridor", 20, 0, "floor2", 2), _p("c22", "Corridor", 10, 0, "floor2", 2),
        _p("c23", "Corridor", 0, 0, "floor2", 2),
    ]
    links = [("c11", "c12"), ("c12", "c13"), ("c12", "doorway14"), ("doorway14", "room14"),
             ("c13", "doorway15"), ("doorway15", "room15"), ("c12", "doorway16"), ("doorway16", "room16"),
             ("c11", "dw_lobby"), ("dw_lobby", "r00"), ("c13", "ev1_d1"), ("ev1_d1", "ev1"), ("ev1", "ev1_out"),
             ("ev1_out", "r20"), ("ev1", "ev1_d2"), ("ev1_d2", "c21"), ("c21", "c22"), ("c22", "c23"),
             ("c11", "ev2_d1"), ("ev2_d1", "ev2"), ("ev2", "ev2_d2"), ("ev2_d2", "c23")]
    for cx in range(3):
        for cy in range(3):
            name = f"r{cx}{cy}"
            places.append(_p(name, "Road", cx * 10.0, -10.0 - cy * 10.0, "outdoor1", 0,
                             blocked=name in blocked))
            if cx:
                links.append((f"r{cx - 1}{cy}", name))
            if cy:
                links.append((f"r{cx}{cy - 1}", name))
    objects = [
        ObjectInfo(name="automaticdoor14", classes=("AutomaticDoor",), inside="doorway14", material="glass",
                   sensing=SensorKind.ULTRASONIC, state=DoorState.CLOSED),
        ObjectInfo(name="door15", classes=("HingedDoor",), inside="doorway15", material="wood", sensing=SensorKind.DEPTH,
                   state=DoorState.CLOSED),
        ObjectInfo(name="door16", classes=("HingedDoor",), inside="doorway16", material="steel", state=DoorState.OPEN),
        ObjectInfo(name="lobbydoor", classes=("AutomaticDoor",), inside="dw_lobby", material="glass", state=DoorState.CLOSED),
        ObjectInfo(name="cup1", classes=("Cup",), inside="room14"),
    ]
    leaf = sorted(p.name for p in places if p.is_leaf)
    ev = "ev2"
    cnt = {ev, "doorway16", *extra_cnt}
    if not 7.0 <= assigned_at <= 22.0:
        cnt.add("dw_lobby")
    return OnDemandDatabase(
        robot=robot, robot_classes=("DifferentialRobot",), revision=7, velocity=1.0, footprint=0.5,
        has_manipulator=manipulator, assigned_at=assigned_at, located_at=at,
        can_working_at_asserted=("building1", "outdoor1"), can_working_at=tuple(leaf),
        can_not_go_through=tuple(sorted(cnt)), places=tuple(places), objects=tuple(objects),
        connections=tuple(sorted({(a, b) if a <= b else (b, a) for a, b in links})), relationships=len(links))
