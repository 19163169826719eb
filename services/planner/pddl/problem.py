"""The problem of a task: a `PddlProblem` value in model names, the model's statics plus the
task's own facts and goal.

The problem holds only the places the robot may use, `isConnectedTo` in both directions between
them (which keeps an external planner's grounding small), `distance` for every listed connection,
`canWorkingAt` and `canGoThrough` for every usable place, and the goal of the task.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from schemas.messages import TaskKind

from ..model import PlanningModel
from ..tasks import TaskSpec
from .statics import Atom, statics_of

__all__ = ["PddlProblem", "build_problem"]


@dataclass(frozen=True)
class PddlProblem:
    name: str
    objects: Mapping[str, str]  # object -> type
    init: frozenset[Atom]
    fluents: Mapping[Atom, float]  # ("distance", a, b) -> metres
    goal: tuple[Atom, ...]  # a conjunction of atoms
    # isConnectedTo of init as sorted neighbour lists, when the writer has them at hand (else None)
    adjacency: Mapping[str, tuple[str, ...]] | None = field(default=None, compare=False, repr=False)

    def objects_of(self, kind: str) -> list[str]:
        return sorted(o for o, t in self.objects.items() if t == kind)


def _goal(spec: TaskSpec, r: str, init: set[Atom]) -> list[Atom]:
    goal: list[Atom]
    if spec.kind is TaskKind.GUIDANCE:
        goal = [("isLocatedAt", r, str(spec.goal))]
    elif spec.kind is TaskKind.DELIVERY:
        goal = [("deliver_complete", r, str(spec.stuff), str(spec.goal))]
    elif spec.kind is TaskKind.SURVEILLANCE:
        goal = [("inspected", r, p) for p in spec.places]
        init |= {("inspect_after", a, b) for a, b in zip(spec.places, spec.places[1:], strict=False)}
    else:
        goal = [("checked", r, p) for p in spec.places]
    if spec.return_home and spec.kind in (TaskKind.SURVEILLANCE, TaskKind.PATROL):
        goal.append(("isLocatedAt", r, spec.home_place))
    return goal


def build_problem(model: PlanningModel, spec: TaskSpec) -> PddlProblem:
    r = model.robot
    st = statics_of(model)
    objects = st.objects
    if spec.stuff:
        objects = {**objects, spec.stuff: "stuff"}
    init: set[Atom] = {("isLocatedAt", r, spec.start)}
    if spec.stuff and spec.pickup:
        init.add(("isLocatedAt", spec.stuff, spec.pickup))
    elif spec.stuff:
        init.add(("holding", r, spec.stuff))  # carried already
    goal = _goal(spec, r, init)
    return PddlProblem(name=f"{r}-{spec.kind.value}", objects=objects, init=st.init | init,
                       fluents=st.fluents, goal=tuple(goal), adjacency=model.neighbours)
