"""The simulated fleet: one `SimRobot` per robot of the map, sharing one changing `World`.

    fleet = build_sim_fleet(databases=[kc.ondemand(r) for r in kc.robots()], seed=7)

Each robot's kinematics come from its map class (TricycleRobot, DifferentialRobot,
OmnidirectionalRobot), `velocity` and `footPrintSize`; it starts at its `isLocatedAt` place (or
`placements[robot]`). Each robot has its own RNG, seeded from (seed, robot), and its own
simulated clock, so one robot's run does not depend on how the others' threads interleave.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from schemas.messages import OnDemandDatabase
from schemas.robot import WorldAck, WorldEvent, WorldEventKind

from ..errors import DriverError, ScenarioError
from .kinematics import Kinematics
from .robot import SimConfig, SimRobot
from .world import Exclusive, SiteMap, World

__all__ = ["SimFleet", "build_sim_fleet", "robot_rng"]


def robot_rng(seed: int, robot: str) -> random.Random:
    return random.Random(f"{seed}:{robot}")


@dataclass
class SimFleet:
    drivers: dict[str, SimRobot]
    world: World

    def world_event(self, event: WorldEvent) -> WorldAck:
        if event.kind is WorldEventKind.ROBOT_PLACED:
            why = self.place_robot(event.subject, event.place)
            return WorldAck(applied=not why, reason=why, events=self.world.count())
        return self.world.apply(event)

    def place_robot(self, robot: str, place: str) -> str:
        d = self.drivers.get(robot)
        if d is None:
            return f"no simulated robot {robot} (robots: {', '.join(sorted(self.drivers))})"
        return d.place_robot(place)


def build_sim_fleet(*, databases: Iterable[OnDemandDatabase], seed: int = 0, start_hour: float | None = None,
                    config: SimConfig | None = None, placements: Mapping[str, str] | None = None,
                    events: Iterable[WorldEvent] = (), robots: Iterable[str] | None = None,
                    exclusive: Exclusive | str = Exclusive.REFUSE) -> SimFleet:
    dbs = list(databases)
    if not dbs:
        raise ScenarioError("a simulated fleet needs the on-demand database of at least one robot")
    hour = start_hour if start_hour is not None else next((d.assigned_at for d in dbs if d.assigned_at is not None),
                                                          10.0)
    world = World(SiteMap.from_databases(dbs), start_hour=float(hour), exclusive=Exclusive(exclusive))
    wanted = set(robots) if robots is not None else None
    drivers: dict[str, SimRobot] = {}
    for db in dbs:
        if wanted is not None and db.robot not in wanted:
            continue
        place = (placements or {}).get(db.robot) or db.located_at
        if place is None or place not in world.site.places:
            raise ScenarioError(f"{db.robot} has no start place on the simulated map (isLocatedAt {db.located_at!r});"
                                " give one in the scenario's robots section")
        kin = Kinematics.from_classes(db.robot_classes, float(db.velocity), db.footprint)
        try:
            drivers[db.robot] = SimRobot(db.robot, kin, world, place=place, rng=robot_rng(seed, db.robot),
                                        config=config or SimConfig())
        except DriverError as exc:
            raise ScenarioError(f"{db.robot} cannot start at {place}: {exc.message}") from None
    for ev in events:
        ack = SimFleet(drivers, world).world_event(ev)
        if not ack.applied:
            raise ScenarioError(f"scenario event {ev.kind.value} {ev.subject}: {ack.reason}")
    return SimFleet(drivers=drivers, world=world)
