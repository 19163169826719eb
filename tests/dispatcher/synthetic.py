"""A planner over a random cost table, for testing the allocation search (not the planner).

Places p0..pK with random travel times; a robot may be barred from some places (its reply then
names the place as outside its working area, in words and as an obstacle, as the real planner does). Guidance ends at its
goal; a patrol of two places visits the nearer first, so where it ends depends on where it starts.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

from schemas import ObstacleKind, PlanObstacle, PlanReply, PlanRequest, PlanStatus, TaskKind
from schemas.fleet import SubmitRequest


@dataclass
class TablePlanner:
    robots: dict[str, str]  # robot -> its place
    travel: dict[tuple[str, str, str], float]  # (robot, from, to) -> seconds
    barred: dict[str, frozenset[str]] = field(default_factory=dict)
    calls: int = 0

    def __call__(self, req: PlanRequest) -> PlanReply:
        self.calls += 1
        r = req.robot
        start = req.start or self.robots[r]
        wanted = (req.goal,) if req.task is TaskKind.GUIDANCE else req.places
        for p in wanted:
            if p in self.barred.get(r, frozenset()):
                return PlanReply(status=PlanStatus.REFUSED, robot=r, task=req.task,
                                 reason=f"{r} cannot work at goal {p}: {p} is outside {r}'s working area",
                                 obstacles=(PlanObstacle(kind=ObstacleKind.AREA, places=(p,)),))
        if req.task is TaskKind.GUIDANCE:
            assert req.goal is not None
            d = self.travel[(r, start, req.goal)]
            return PlanReply(status=PlanStatus.SOLVED_OPTIMAL, robot=r, task=req.task, duration=d,
                             behaviors=(("goto_place", r, start, req.goal),))
        a, b = req.places
        ab = self.travel[(r, start, a)] + self.travel[(r, a, b)]
        ba = self.travel[(r, start, b)] + self.travel[(r, b, a)]
        first, last = (a, b) if ab <= ba else (b, a)
        return PlanReply(status=PlanStatus.SOLVED_SATISFICING, robot=r, task=req.task, duration=min(ab, ba),
                         behaviors=(("goto_place", r, start, first), ("goto_place", r, first, last)))


def instance(seed: int, n_tasks: int, n_robots: int, n_places: int = 6, *, priorities: bool = True,
             deadlines: bool = True, barred: bool = True) -> tuple[TablePlanner, list[SubmitRequest]]:
    rng = random.Random(seed)
    places = [f"p{i}" for i in range(n_places)]
    robots = {f"r{i}": rng.choice(places) for i in range(n_robots)}
    travel = {(r, a, b): 0.0 if a == b else round(rng.uniform(5, 100) * (1 + i * 0.3), 1)
              for i, r in enumerate(robots) for a in places for b in places}
    bar = {r: frozenset(rng.sample(places, rng.randint(0, 2))) for r in robots} if barred else {}
    tasks = []
    for j in range(n_tasks):
        prio = rng.choice((0, 0, 1, 2)) if priorities else 0
        dl = round(rng.uniform(50, 400), 1) if deadlines and rng.random() < 0.3 else None
        if rng.random() < 0.3:
            tasks.append(SubmitRequest(task=TaskKind.PATROL, places=tuple(rng.sample(places, 2)), priority=prio,
                                       deadline=dl, id=f"j{j}"))
        else:
            tasks.append(SubmitRequest(task=TaskKind.GUIDANCE, goal=rng.choice(places), priority=prio, deadline=dl,
                                       id=f"j{j}"))
    return TablePlanner(robots=robots, travel=travel, barred=bar), tasks
