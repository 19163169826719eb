"""A fresh paper site per test: the real knowledge and planner cores, the simulated fleet."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cache
from typing import Any

from schemas import MapUpdate, PlanReply, PlanRequest, UpdateAck
from schemas.robot import TaskEvent, WorldEvent, WorldEventKind
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.core import PlannerCore
from services.planner.tasks import region_nodes
from services.robot_gateway.executive import Executive
from services.robot_gateway.sim.fleet import SimFleet, build_sim_fleet
from services.robot_gateway.sim.robot import SimConfig
from services.robot_gateway.sim.world import Exclusive
from services.robot_gateway.tasks import TaskRunner


@cache
def paper_turtle() -> str:
    return resolve_site("paper").turtle


def block(place: str, at: float = 0.0) -> WorldEvent:
    return WorldEvent(kind=WorldEventKind.PLACE_BLOCKED, subject=place, at=at)


@dataclass
class Site:
    kc: KnowledgeCore
    planner: PlannerCore
    fleet: SimFleet
    events: list[TaskEvent] = field(default_factory=list)

    def update(self, u: MapUpdate) -> UpdateAck:
        return self.kc.apply(u)[0]

    def executive(self, robot: str, **kw: Any) -> Executive:
        return Executive(self.fleet.drivers[robot], plan=self.planner.plan, update=self.update,
                         ondemand=lambda r: self.kc.ondemand(r), region_nodes=region_nodes,
                         emit=self.events.append, **kw)

    def runner(self, **kw: Any) -> TaskRunner:
        return TaskRunner(self.fleet, plan=self.planner.plan, update=self.update,
                          ondemand=lambda r: self.kc.ondemand(r), region_nodes=region_nodes,
                          emit=self.events.append, **kw)

    def plan(self, req: PlanRequest) -> PlanReply:
        return self.planner.plan(req)


def paper_site(*, seed: int = 1, placements: Mapping[str, str] | None = None, events: Iterable[WorldEvent] = (),
               config: SimConfig | None = None, start_hour: float | None = None,
               exclusive: Exclusive = Exclusive.OFF, turtle: str | None = None) -> Site:
    """The paper site's fleet in-process. Unpaced robots each run on their own clock, so the order
    in which their threads happen to run is not their simulated order: one-robot-at-a-time places
    are not enforced (`Exclusive.OFF`) unless a test asks, as the paced bus runs do."""
    kc = KnowledgeCore(turtle or paper_turtle(), site_name="paper")
    fleet = build_sim_fleet(databases=[kc.ondemand(r) for r in kc.robots()], seed=seed, placements=placements,
                            events=events, config=config, start_hour=start_hour, exclusive=exclusive)
    return Site(kc=kc, planner=PlannerCore(ondemand=kc.ondemand, clock=lambda: 0.0), fleet=fleet)
