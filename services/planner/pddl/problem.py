"""The problem of a task: a `PddlProblem` value in model names, the model's statics plus the
task's own facts and goal.

The problem holds only the places the robot may use, `isConnectedTo` in both directions between
them (which keeps an external planner's grounding small), `distance` for every listed connection,
`canWorkingAt` and `canGoThrough` for every usable place, and the goal of the task.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Set
from dataclasses import dataclass, field
from typing import Any

from schemas.messages import TaskKind

from ..model import PlanningModel
from ..tasks import TaskSpec
from .statics import PREDICATES, Atom, statics_of

__all__ = ["PddlProblem", "build_problem", "Layered"]


class Layered(Set[Atom]):
    """A set of atoms as a large shared frozenset and a few of the problem's own, not copied into
    one (a campus model's statics are tens of thousands of atoms, a task adds two or three)."""

    __slots__ = ("shared", "own", "shared_predicates")

    def __init__(self, shared: frozenset[Atom], own: Iterable[Atom],
                 shared_predicates: frozenset[str] | None = None) -> None:
        self.shared = shared
        self.own = frozenset(a for a in own if a not in shared)
        # the predicates `shared` may hold (None: any): a reader asking for another one need not
        # look through it (validation asks where the robot is, which no static fact says)
        self.shared_predicates = shared_predicates

    def __contains__(self, a: object) -> bool:
        return a in self.shared or a in self.own

    def __iter__(self) -> Iterator[Atom]:
        yield from self.shared
        yield from self.own

    def __len__(self) -> int:
        return len(self.shared) + len(self.own)

    @classmethod
    def _from_iterable(cls, it: Iterable[Any]) -> frozenset[Any]:  # what |, &, - give: a plain frozenset
        return frozenset(it)

    __hash__ = Set._hash


@dataclass(frozen=True)
class PddlProblem:
    name: str
    objects: Mapping[str, str]  # object -> type
    init: Set[Atom]  # a frozenset, or Layered (the model's statics and the task's facts)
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
    return PddlProblem(name=f"{r}-{spec.kind.value}", objects=objects, init=Layered(st.init, init, PREDICATES),
                       fluents=st.fluents, goal=tuple(goal), adjacency=model.neighbours)
