"""Task-planning back-ends behind one small Protocol, and a registry of lazy factories.

- "tosm": our engine (`engine.solve`) on the problem's behavior graph; optimal except large
  patrols (then SOLVED_SATISFICING with a lower bound).
- "kairos": `kairos-planner` called natively on our PDDL text (`search="lama"`, first plan,
  one thread, fixed seed); its plan is mapped back through the name map. SOLVED_SATISFICING,
  no lower bound (Kairos proves nothing about the first plan).
- "fast-downward": only if `up-fast-downward` is installed; it plans classical domains only, and
  tosmnav does not write the cost compilation, so the back-end reports that clearly.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from schemas.messages import PlanStatus

from . import engine
from .errors import BackendUnavailable
from .names import NameMap
from .pddl import Domain, PddlProblem
from .tasks import TaskSpec

__all__ = ["PlanningTask", "BackendResult", "Backend", "get_backend", "available", "REGISTRY"]


@dataclass(frozen=True)
class PlanningTask:
    spec: TaskSpec
    problem: PddlProblem
    names: NameMap
    domain: Domain
    domain_text: str
    problem_text: Callable[[], str]  # rendered on demand: only external planners need the text
    seed: int = 0
    timeout: float = 10.0
    exact_limit: int = 13
    graph: Any = None  # a cached BehaviorGraph of this problem's static facts, if the core has one


@dataclass(frozen=True)
class BackendResult:
    status: PlanStatus
    behaviors: tuple[tuple[str, ...], ...] = ()
    times: tuple[float, ...] | None = None  # start times when the planner scheduled them
    durations: tuple[float, ...] | None = None
    cost: float = 0.0
    lower_bound: float | None = None
    unreachable: tuple[str, str] | None = None
    reason: str = ""


class Backend(Protocol):
    name: str

    def solve(self, task: PlanningTask) -> BackendResult: ...


class TosmBackend:
    name = "tosm"

    def solve(self, task: PlanningTask) -> BackendResult:
        res = engine.solve(task.spec, task.problem, task.domain, random.Random(task.seed), task.exact_limit,
                           graph=task.graph)
        return BackendResult(status=res.status, behaviors=res.behaviors, cost=res.cost,
                             lower_bound=res.lower_bound, unreachable=res.unreachable, reason=res.note)


class KairosBackend:
    name = "kairos"

    def __init__(self) -> None:
        try:
            import kairos
        except ImportError as e:  # pragma: no cover - kairos is a dependency
            raise BackendUnavailable(f"the kairos back-end needs kairos-planner==1.0.6: {e}") from None
        self._kairos = kairos

    def solve(self, task: PlanningTask) -> BackendResult:
        k = self._kairos
        try:
            res = k.solve(task.domain_text, task.problem_text(), search="lama", anytime=False,
                          timeout=task.timeout, seed=task.seed, threads=1)
        except k.PddlError as e:
            return BackendResult(status=PlanStatus.ERROR, reason=f"kairos rejected the PDDL: {e}")
        if res.status == k.Status.UNSOLVABLE:
            return BackendResult(status=PlanStatus.UNSOLVABLE, reason="kairos proved the problem unsolvable")
        if res.status != k.Status.SOLVED or res.plan is None:
            return BackendResult(status=PlanStatus.ERROR,
                                 reason=f"kairos found no plan ({res.status.name.lower()}, {res.stop_reason.name.lower()}, "
                                        f"timeout {task.timeout} s)")
        steps = sorted(res.plan.steps, key=lambda s: (s.time, s.line))
        behaviors = tuple((s.name, *(task.names.model(a) for a in s.args)) for s in steps)
        return BackendResult(status=PlanStatus.SOLVED_SATISFICING, behaviors=behaviors,
                             times=tuple(float(s.time) for s in steps),
                             durations=tuple(float(s.duration) for s in steps), cost=float(res.plan.makespan()))


class FastDownwardBackend:
    name = "fast-downward"

    def __init__(self) -> None:
        try:
            import up_fast_downward  # noqa: F401
        except ImportError:
            raise BackendUnavailable(
                "the fast-downward back-end needs the optional package up-fast-downward (GPL-3.0), "
                "which is not installed: pip install up-fast-downward==1.0.0") from None
        raise BackendUnavailable("fast-downward plans classical domains only; tosmnav does not write the "
                                 "action-cost compilation of its temporal domain yet: use tosm or kairos")

    def solve(self, task: PlanningTask) -> BackendResult:  # pragma: no cover - never constructed
        raise NotImplementedError


REGISTRY: dict[str, Callable[[], Backend]] = {
    "tosm": TosmBackend,
    "kairos": KairosBackend,
    "fast-downward": FastDownwardBackend,
}


def available() -> tuple[str, ...]:
    return tuple(sorted(REGISTRY))


def get_backend(name: str) -> Backend:
    """A new back-end of that name (callers keep it); BackendUnavailable says why there is none."""
    if name not in REGISTRY:
        raise BackendUnavailable(f"unknown planner back-end {name!r}; available: {', '.join(available())}")
    return REGISTRY[name]()
