"""The experiment site of Joo et al. (2022), sections 3 and 5: building1 (3 floors, a passenger and a
freight elevator), the facilities building2 and building3 behind closed gates, and outdoor1.

Every name the paper gives is used (corridor11..corridor39, corridor313, room311, sidewalk1-4, road1,
road2, road3, road17, doorway113/114/115/121/317, automaticdoor114/121, elevator1/2, building1-3,
floor1-3, outdoor1, stuff1, nrlab04_1, kirobot1, nrlab02_1, smartcookie1). The layout is ours, chosen
so that the paper's Listings 1 and 2 are the unique shortest plans and that the counts of Tables 4
and 5 hold under the definitions in `counts.py` (see data/README.md).

Frame: building1 is x 0..60, y 0..24 (m); floors are 4 m apart; outdoor places are at z 0.
"""

from __future__ import annotations

from .model import FLOOR_HEIGHT, Rect, RobotSpec, SiteBuilder, SiteModel

__all__ = ["build", "VELOCITY"]

# m/s, chosen so the paper's scenario totals come out close (data/README.md lists them).
VELOCITY = {"nrlab04_1": 0.27, "kirobot1": 0.64, "nrlab02_1": 0.6, "smartcookie1": 1.2}
ASSIGNED_AT = 10.0  # every doorway is open at 10:00

_DOOR = 1.0  # entrance size of an ordinary room doorway (m)
_NARROW = 0.85  # the restroom doorway on floor 2 (narrower than nrlab02_1)


def _room(b: SiteBuilder, name: str, cls: str, floor: str, level: int, rect: Rect) -> str:
    return b.place(name, cls, floor, rect, level)


def _composite(b: SiteBuilder, name: str, cls: str, floor: str, level: int, rect: Rect,
               split_x: float) -> tuple[str, str]:
    """A room made of two leaf areas (west `a`, east `b`) that open into each other."""
    b.place(name, cls, floor, rect, level)
    a = b.place(name + "a", cls, name, Rect(rect.x0, rect.y0, split_x, rect.y1), level)
    c = b.place(name + "b", cls, name, Rect(split_x, rect.y0, rect.x1, rect.y1), level)
    b.connect(a, c)
    return a, c


def _door(b: SiteBuilder, name: str, floor: str, level: int, rect: Rect, sides: tuple[str, str],
          material: str = "wood", state: str = "open", entrance: float = _DOOR, door: str = "HingedDoor") -> None:
    b.doorway(name, floor, rect, level, sides, entrance)
    b.door(door, name, material, state, name=door.lower() + name.removeprefix("doorway"))


def _floor1(b: SiteBuilder) -> None:
    f, lv = "floor1", 1
    b.doorway("doorway101", f, Rect(6, 11, 6.6, 15), lv, ("elevator1", "corridor12"), 1.2)
    b.place("corridor12", "Corridor", f, Rect(6.6, 10, 14, 14), lv)
    b.place("corridor11", "Corridor", f, Rect(14, 10, 26, 14), lv)
    b.place("corridor14", "Corridor", f, Rect(26, 10, 40, 14), lv)
    b.place("corridor17", "Corridor", f, Rect(41, 0.6, 54, 14), lv)
    b.place("corridor13", "Corridor", f, Rect(14, 14, 18, 20), lv)
    b.place("corridor16", "Corridor", f, Rect(14, 20, 40, 24), lv)
    b.place("corridor15", "Corridor", f, Rect(40, 20, 53.4, 24), lv)
    b.chain("corridor12", "corridor11", "corridor14")
    b.chain("corridor11", "corridor13", "corridor16", "corridor15")
    _door(b, "doorway114", f, lv, Rect(40, 10, 41, 14), ("corridor14", "corridor17"), "glass", "closed", 1.8,
          "AutomaticDoor")
    # the main lobby door: fixed access hours
    b.doorway("doorway121", f, Rect(46, 0, 50, 0.6), lv, ("corridor17", "sidewalk1"), 1.8, start=7.0, end=22.0)
    b.door("AutomaticDoor", "doorway121", "glass", "closed", name="automaticdoor121")
    b.doorway("doorway115", f, Rect(53.4, 20, 54, 24), lv, ("corridor15", "elevator2"), 2.0)
    b.doorway("doorway113", f, Rect(59.4, 18, 60, 22), lv, ("elevator2", "sidewalk4"), 2.0)
    # south rooms
    _room(b, "room111", "Office", f, lv, Rect(0.6, 0, 8, 9.4))
    _room(b, "room112", "Office", f, lv, Rect(8, 0, 16, 9.4))
    _room(b, "room110", "MeetingRoom", f, lv, Rect(16, 0, 24, 9.4))
    r116a, _ = _composite(b, "room116", "Laboratory", f, lv, Rect(24, 0, 41, 9.4), 32)
    _door(b, "doorway102", f, lv, Rect(6.8, 9.4, 7.8, 10), ("room111", "corridor12"))
    _door(b, "doorway103", f, lv, Rect(10, 9.4, 11, 10), ("room112", "corridor12"))
    _door(b, "doorway104", f, lv, Rect(19, 9.4, 20, 10), ("room110", "corridor11"))
    _door(b, "doorway106", f, lv, Rect(28, 9.4, 29, 10), (r116a, "corridor14"), "steel")
    # the fire exit of room111 (kept closed)
    _door(b, "doorway120", f, lv, Rect(0, 3, 0.6, 5), ("room111", "sidewalk9"), "steel", "closed", 1.2)
    # middle and north
    _room(b, "room117", "Office", f, lv, Rect(0, 16, 13.4, 24))
    _door(b, "doorway105", f, lv, Rect(13.4, 16, 14, 20), ("room117", "corridor13"))
    r118a, r118b = _composite(b, "room118", "Laboratory", f, lv, Rect(18, 14.6, 40, 19.4), 29)
    _door(b, "doorway107", f, lv, Rect(20, 14, 21, 14.6), (r118a, "corridor11"), "steel")
    _door(b, "doorway108", f, lv, Rect(34, 19.4, 35, 20), (r118b, "corridor16"), "steel")
    r119a, _ = _composite(b, "room119", "Office", f, lv, Rect(41, 14.6, 54, 19.4), 47.5)
    _door(b, "doorway109", f, lv, Rect(43, 14, 44, 14.6), (r119a, "corridor17"))
    _room(b, "room123", "Restroom", f, lv, Rect(54.6, 0, 60, 8))
    _room(b, "room124", "Office", f, lv, Rect(54.6, 8, 60, 16))
    _door(b, "doorway110", f, lv, Rect(54, 3, 54.6, 4), ("room123", "corridor17"), state="closed")
    _door(b, "doorway111", f, lv, Rect(54, 11, 54.6, 12), ("room124", "corridor17"))


def _floor2(b: SiteBuilder) -> None:
    f, lv = "floor2", 2
    b.doorway("doorway201", f, Rect(6, 11, 6.6, 15), lv, ("elevator1", "corridor21"), 1.2)
    b.place("corridor21", "Corridor", f, Rect(6.6, 10, 14, 14), lv)
    b.place("corridor22", "Corridor", f, Rect(14, 10, 30, 14), lv)
    b.place("corridor23", "Corridor", f, Rect(30, 10, 46, 14), lv)
    b.place("corridor24", "Corridor", f, Rect(46, 10, 54, 14), lv)
    b.place("corridor26", "Corridor", f, Rect(14, 14, 18, 20), lv)
    b.place("corridor27", "Corridor", f, Rect(14, 20, 40, 24), lv)
    b.place("corridor25", "Corridor", f, Rect(40, 20, 53.4, 24), lv)
    b.chain("corridor21", "corridor22", "corridor23", "corridor24")
    b.chain("corridor22", "corridor26", "corridor27", "corridor25")
    b.doorway("doorway216", f, Rect(53.4, 20, 54, 24), lv, ("corridor25", "elevator2"), 2.0)
    r211a, _ = _composite(b, "room211", "Office", f, lv, Rect(0, 0, 12, 9.4), 6)
    _room(b, "room212", "Office", f, lv, Rect(12, 0, 24, 9.4))
    _room(b, "room213", "MeetingRoom", f, lv, Rect(24, 0, 36, 9.4))
    r214a, _ = _composite(b, "room214", "Laboratory", f, lv, Rect(36, 0, 48, 9.4), 42)
    _room(b, "room215", "Restroom", f, lv, Rect(48, 0, 60, 9.4))
    _room(b, "room217", "Office", f, lv, Rect(0, 16, 13.4, 24))
    r218a, _ = _composite(b, "room218", "Laboratory", f, lv, Rect(18, 14.6, 50, 19.4), 34)
    _door(b, "doorway202", f, lv, Rect(8, 9.4, 9, 10), (r211a, "corridor21"))
    _door(b, "doorway203", f, lv, Rect(16, 9.4, 17, 10), ("room212", "corridor22"))
    _door(b, "doorway204", f, lv, Rect(26, 9.4, 27, 10), ("room213", "corridor22"))
    _door(b, "doorway205", f, lv, Rect(38, 9.4, 39, 10), (r214a, "corridor23"), "steel")
    _door(b, "doorway206", f, lv, Rect(50, 9.4, 51, 10), ("room215", "corridor24"), entrance=_NARROW)
    _door(b, "doorway207", f, lv, Rect(13.4, 16, 14, 20), ("room217", "corridor26"))
    _door(b, "doorway208", f, lv, Rect(20, 14, 21, 14.6), (r218a, "corridor22"), "steel")


def _floor3(b: SiteBuilder) -> None:
    f, lv = "floor3", 3
    b.doorway("doorway301", f, Rect(6, 11, 6.6, 15), lv, ("elevator1", "corridor33"), 1.2)
    b.place("corridor33", "Corridor", f, Rect(6.6, 10, 14, 14), lv)
    b.place("corridor32", "Corridor", f, Rect(14, 10, 24, 14), lv)
    b.place("corridor31", "Corridor", f, Rect(24, 10, 34, 14), lv)
    b.place("corridor39", "Corridor", f, Rect(34, 10, 44, 14), lv)
    b.place("corridor35", "Corridor", f, Rect(44, 10, 60, 15.4), lv)
    b.place("corridor313", "Corridor", f, Rect(14, 14, 18, 20), lv)
    b.place("corridor38", "Corridor", f, Rect(36, 14, 40, 20), lv)
    b.place("corridor34", "Corridor", f, Rect(14, 20, 30, 24), lv)
    b.place("corridor36", "Corridor", f, Rect(30, 20, 44, 24), lv)
    b.place("corridor37", "Corridor", f, Rect(44, 20, 54, 24), lv)
    b.chain("corridor33", "corridor32", "corridor31", "corridor39", "corridor35")
    b.chain("corridor32", "corridor313", "corridor34", "corridor36", "corridor37")
    b.chain("corridor39", "corridor38", "corridor36")
    b.doorway("doorway317", f, Rect(55, 15.4, 59, 16), lv, ("corridor35", "elevator2"), 2.0)
    _room(b, "room311", "Laboratory", f, lv, Rect(0, 0, 12, 9.4))
    r312a, _ = _composite(b, "room312", "Office", f, lv, Rect(12, 0, 28, 9.4), 20)
    _room(b, "room314", "Office", f, lv, Rect(28, 0, 38, 9.4))
    _room(b, "room315", "MeetingRoom", f, lv, Rect(38, 0, 48, 9.4))
    _room(b, "room316", "Office", f, lv, Rect(48, 0, 60, 9.4))
    _room(b, "room318", "Office", f, lv, Rect(0, 16, 13.4, 24))
    r319a, _ = _composite(b, "room319", "Laboratory", f, lv, Rect(18, 14.6, 36, 19.4), 27)
    _, r320b = _composite(b, "room320", "Office", f, lv, Rect(40, 15.4, 54, 19.4), 47)
    _door(b, "doorway302", f, lv, Rect(9, 9.4, 10, 10), ("room311", "corridor33"), "steel")
    _door(b, "doorway303", f, lv, Rect(16, 9.4, 17, 10), (r312a, "corridor32"))
    _door(b, "doorway304", f, lv, Rect(30, 9.4, 31, 10), ("room314", "corridor31"))
    _door(b, "doorway305", f, lv, Rect(40, 9.4, 41, 10), ("room315", "corridor39"), state="closed")
    _door(b, "doorway306", f, lv, Rect(52, 9.4, 53, 10), ("room316", "corridor35"))
    _door(b, "doorway307", f, lv, Rect(13.4, 16, 14, 20), ("room318", "corridor313"))
    _door(b, "doorway308", f, lv, Rect(22, 19.4, 23, 20), (r319a, "corridor34"), "steel")
    _door(b, "doorway309", f, lv, Rect(50, 19.4, 51, 20), (r320b, "corridor37"))


def _outdoor(b: SiteBuilder) -> None:
    o, lv = "outdoor1", 0
    sw = {  # a ring of sidewalks around building1, then sidewalks elsewhere
        "sidewalk1": Rect(40, -4, 60, 0), "sidewalk2": Rect(60, -4, 64, 8), "sidewalk3": Rect(60, 8, 64, 16),
        "sidewalk4": Rect(60, 16, 64, 28), "sidewalk7": Rect(30, 24, 60, 28), "sidewalk8": Rect(-4, 24, 30, 28),
        "sidewalk9": Rect(-4, 0, 0, 24), "sidewalk6": Rect(-4, -4, 20, 0), "sidewalk5": Rect(20, -4, 40, 0),
        "sidewalk10": Rect(78, 62, 112, 65), "sidewalk11": Rect(128, 38, 140, 54),
        "sidewalk12": Rect(110, -6, 140, -2), "sidewalk13": Rect(148, 12, 152, 30),
        "sidewalk14": Rect(140, 38, 148, 54), "sidewalk15": Rect(-24, -14, -4, 0),
    }
    for name, rect in sw.items():
        b.place(name, "Sidewalk", o, rect, lv)
    b.chain("sidewalk6", "sidewalk5", "sidewalk1", "sidewalk2", "sidewalk3", "sidewalk4", "sidewalk7",
            "sidewalk8", "sidewalk9", "sidewalk6")
    roads = {
        "road9": Rect(70, -14, 78, 14), "road1": Rect(70, 14, 78, 26), "road2": Rect(70, 26, 78, 38),
        "road3": Rect(70, 38, 78, 50), "road4": Rect(70, 50, 78, 62),
        "road5": Rect(82, 54, 92, 62), "road6": Rect(92, 54, 104, 62), "road7": Rect(104, 54, 112, 62),
        "road17": Rect(112, 54, 136, 62),
        "road8": Rect(78, 30, 94, 38), "road10": Rect(94, 30, 110, 38), "road11": Rect(110, 30, 140, 38),
        "road16": Rect(120, 38, 128, 54),
        "road12": Rect(78, -14, 110, -6), "road13": Rect(110, -14, 140, -6),
        "road14": Rect(140, -14, 148, 20), "road15": Rect(140, 20, 148, 38),
    }
    for name in sorted(roads, key=lambda n: int(n[4:])):
        b.place(name, "Road", o, roads[name], lv)
    b.chain("road9", "road1", "road2", "road3", "road4")  # crosswalk5 joins road4 and road5
    b.chain("road5", "road6", "road7", "road17")
    b.chain("road2", "road8", "road10", "road11", "road16", "road17")
    b.chain("road9", "road12", "road13", "road14", "road15", "road11")
    for name, rect in (("parkinglot1", Rect(-24, 0, -4, 24)), ("parkinglot2", Rect(78, -2, 108, 30)),
                       ("parkinglot3", Rect(112, 2, 138, 28))):
        b.place(name, "ParkingLot", o, rect, lv)
    for name, rect, ends in (
        ("crosswalk1", Rect(64, 19, 70, 25), ("sidewalk4", "road1")),
        ("crosswalk2", Rect(64, -4, 70, 2), ("sidewalk2", "road9")),
        ("crosswalk3", Rect(94, 38, 100, 54), ("road10", "road6")),
        ("crosswalk4", Rect(86, -6, 92, -2), ("road12", "parkinglot2")),
        ("crosswalk5", Rect(78, 54, 82, 62), ("road4", "road5")),
    ):
        b.place(name, "Crosswalk", o, rect, lv)
        b.chain(ends[0], name, ends[1])
    for a, c in (("parkinglot1", "sidewalk9"), ("parkinglot1", "sidewalk15"), ("sidewalk15", "sidewalk6"),
                 ("parkinglot2", "road9"), ("parkinglot2", "road8"), ("parkinglot3", "road11"), ("parkinglot3", "sidewalk12"),
                 ("sidewalk12", "road13"), ("sidewalk13", "road14"), ("sidewalk11", "road16"),
                 ("sidewalk11", "road17"), ("sidewalk14", "sidewalk11"), ("sidewalk14", "road15"),
                 ("sidewalk10", "road5"), ("sidewalk10", "road7")):
        b.connect(a, c)
    # the facilities' closed gates
    b.doorway("gateway2", o, Rect(120, 62, 128, 63), lv, ("road17", "building2"), 4.0)
    b.door("Gate", "gateway2", "steel", "closed", name="gate1")
    b.doorway("gateway3", o, Rect(148, 4, 149, 12), lv, ("road14", "building3"), 4.0)
    b.door("Gate", "gateway3", "steel", "closed", name="gate2")


# What stands in each leaf place (besides doors): class names, spread over the place.
_FURNISH: dict[str, tuple[str, ...]] = {
    "corridor11": ("FireExtinguisher", "TrashCan"), "corridor12": ("ElevatorButton",),
    "corridor13": ("PottedPlant",), "corridor14": ("Sign",), "corridor15": ("ElevatorButton",),
    "corridor16": ("FireExtinguisher",), "corridor17": ("Sofa", "Sign"),
    "room111": ("Desk", "Chair"), "room112": ("Desk", "Chair"), "room110": ("Table", "Chair"),
    "room116a": ("Table", "Shelf"), "room116b": ("Cabinet",), "room117": ("Desk",), "room118a": ("Table",),
    "room118b": ("Shelf",), "room119a": ("Desk",), "room119b": ("Chair",), "room123": ("TrashCan",),
    "room124": ("VendingMachine", "WaterPurifier"),
    "corridor21": ("ElevatorButton",), "corridor22": ("FireExtinguisher",), "corridor23": ("PottedPlant",),
    "corridor24": ("TrashCan",), "corridor25": ("ElevatorButton",), "corridor26": ("Sign",),
    "corridor27": ("Bench",), "room211a": ("Desk",), "room211b": ("Chair",), "room212": ("Desk", "Monitor"),
    "room213": ("Table",), "room214a": ("Table",), "room214b": ("Refrigerator",), "room215": ("TrashCan",),
    "room217": ("Desk",), "room218a": ("Shelf",), "room218b": ("Cabinet",),
    "corridor31": ("FireExtinguisher",), "corridor32": ("PottedPlant",), "corridor33": ("ElevatorButton",),
    "corridor34": ("Sign",), "corridor35": ("ElevatorButton",), "corridor36": ("TrashCan",),
    "corridor38": ("Sign",), "corridor39": ("CoffeeMachine",), "corridor313": ("Pillar",),
    "room311": ("Table", "Monitor"), "room312a": ("Desk",), "room312b": ("Chair",), "room314": ("Desk",),
    "room315": ("Table",), "room316": ("Desk",), "room318": ("Cabinet",), "room319a": ("Table",),
    "room319b": ("Shelf",), "room320a": ("Printer",), "room320b": ("Desk",),
    # outdoor1
    "road1": ("StreetLamp",), "road3": ("StreetLamp",), "road5": ("StreetLamp",), "road11": ("StreetLamp",),
    "road14": ("StreetLamp",), "sidewalk7": ("Tree",), "sidewalk8": ("Tree",), "parkinglot1": ("Tree",),
    "sidewalk11": ("Tree",), "sidewalk1": ("Bench",), "sidewalk10": ("Bench",), "crosswalk1": ("Bollard",),
    "sidewalk2": ("Bollard",), "sidewalk3": ("FireHydrant",), "sidewalk5": ("TrashCan",), "road9": ("Sign",),
    "road17": ("Sign",), "parkinglot2": ("Sign",),
}


def _furnish(b: SiteBuilder) -> None:
    for place, classes in _FURNISH.items():
        n = len(classes)
        for i, cls in enumerate(classes):
            b.obj(cls, place, (i + 1) / (n + 1), 0.3 if i % 2 == 0 else 0.7, 0.5)
    b.obj("Box", "corridor11", 0.4, 0.5, 0.3, name="stuff1", located_at="corridor11")


def _robots(b: SiteBuilder) -> None:
    specs = (
        ("nrlab04_1", "TricycleRobot", ("building1", "outdoor1"), 0.8, False, "corridor11"),
        ("kirobot1", "DifferentialRobot", ("building1",), 0.55, True, "corridor11"),
        ("nrlab02_1", "DifferentialRobot", ("building1",), 0.9, False, "room311"),
        ("smartcookie1", "OmnidirectionalRobot", ("outdoor1",), 1.2, False, "road1"),
    )
    for name, cls, where, fp, manip, loc in specs:
        b.robot(RobotSpec(name=name, cls=cls, working_at=where, footprint=fp, velocity=VELOCITY[name],
                          manipulator=manip, assigned_at=ASSIGNED_AT, located_at=loc))


def build() -> SiteModel:
    b = SiteBuilder("paper", "TOSM paper site (Joo et al. 2022)",
                    "A-box of the experiment site of sections 3 and 5: building1 with three floors and two "
                    "elevators, the facilities building2 and building3, and outdoor1. Generated by "
                    "services/knowledge/sitegen/paper.py (python -m services.knowledge.sitegen paper).")
    site = Rect(-24, -14, 152, 66)
    b.place("building1", "Building", (), Rect(0, 0, 60, 24), 1)
    for lv in (1, 2, 3):
        b.place(f"floor{lv}", "Floor", "building1", Rect(0, 0, 60, 24), lv, height=FLOOR_HEIGHT)
    b.place("elevator1", "PassengerElevator", "building1", Rect(0, 10, 6, 16), 1, can_open=False,
            height=3 * FLOOR_HEIGHT)
    b.place("elevator2", "FreightElevator", "building1", Rect(54, 16, 59.4, 24), 1, can_open=True,
            height=3 * FLOOR_HEIGHT)
    b.place("outdoor1", "Outdoor", (), site, 0)
    b.place("building2", "Building", (), Rect(100, 63, 140, 86), 1)
    b.place("building3", "Building", (), Rect(149, -10, 190, 30), 1)
    _floor1(b)
    _floor2(b)
    _floor3(b)
    _outdoor(b)
    _furnish(b)
    _robots(b)
    return b.build(rules=("paper_rules_6_7",))
