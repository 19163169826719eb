"""Task-planning back-ends behind one small Protocol, and a registry of lazy factories.

- "tosm": our engine (`engine.solve`) on the problem's behavior graph; optimal except large
  patrols (then SOLVED_SATISFICING with a lower bound).
- "kairos": `kairos-planner` called natively on our PDDL text (`search="lama"`, first plan,
  one thread, fixed seed); its plan is mapped back through the name map. SOLVED_SATISFICING,
  no lower bound (Kairos proves nothing about the first plan).
- "fast-downward": Fast Downward's lama-first on the cost compilation of our problem
  (`classical.compile_classical`: durations as integer action costs), its plan mapped back through
  the name map. SATISFICING, no lower bound; the core validates and schedules the plan. Fast
  Downward (GPL-3.0, optional `up-fast-downward`) is a separately installed external planner, run
  as a subprocess on temporary files: tosmnav neither imports nor links it.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import random
import signal
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from schemas.messages import PlanStatus

from . import engine
from .classical import compile_classical
from .errors import BackendUnavailable, PlannerError
from .names import NameMap
from .pddl import Domain, PddlProblem
from .tasks import TaskSpec

__all__ = ["PlanningTask", "BackendResult", "Backend", "get_backend", "available", "REGISTRY"]


@dataclass(frozen=True)
class PlanningTask:
    spec: TaskSpec
    problem: PddlProblem
    names_of: Callable[[], NameMap]  # made on demand: only external planners need PDDL names
    domain: Domain
    domain_text: str
    problem_text: Callable[[], str]  # rendered on demand: only external planners need the text
    seed: int = 0
    timeout: float = 10.0
    exact_limit: int = 13
    graph: Any = None  # a cached BehaviorGraph of this problem's static facts, if the core has one

    @property
    def names(self) -> NameMap:
        return self.names_of()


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


# https://www.fast-downward.org/ExitCodes: no plan exists (translator, complete search)
_FD_UNSOLVABLE = {10: "the translator", 11: "the search"}
_FD_EXIT = {12: "the search ended without a plan", 21: "translate out of time", 23: "search out of time",
            20: "translate out of memory", 22: "search out of memory", 30: "translator critical error",
            31: "translator input error", 32: "search critical error", 33: "search input error",
            34: "search unsupported", 35: "driver critical error", 36: "driver input error"}


class FastDownwardBackend:
    name = "fast-downward"
    alias = "lama-first"

    def __init__(self) -> None:
        spec = importlib.util.find_spec("up_fast_downward")  # found, not imported: it would pull in UP
        driver = None
        if spec is not None and spec.submodule_search_locations:
            driver = Path(next(iter(spec.submodule_search_locations))) / "downward" / "fast-downward.py"
        if driver is None or not driver.is_file():
            raise BackendUnavailable(
                "the fast-downward back-end needs the optional package up-fast-downward (GPL-3.0), "
                "which is not installed: pip install up-fast-downward==1.0.0")
        self.driver = driver

    def solve(self, task: PlanningTask) -> BackendResult:
        try:
            ct = compile_classical(task.problem, task.names, task.domain)
        except PlannerError as e:
            return BackendResult(status=PlanStatus.ERROR, reason=f"no cost compilation: {e.message}")
        with tempfile.TemporaryDirectory(prefix="tosmnav-fd-") as tmp:
            d = Path(tmp)
            (d / "domain.pddl").write_text(ct.domain_text, encoding="utf-8")
            (d / "problem.pddl").write_text(ct.problem_text, encoding="utf-8")
            cmd = [sys.executable, str(self.driver), "--plan-file", "sas_plan", "--log-level", "warning",
                   "--overall-time-limit", f"{max(1, int(task.timeout + 0.999))}s",
                   "--alias", self.alias, "domain.pddl", "problem.pddl"]
            try:
                proc = subprocess.Popen(cmd, cwd=d, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True, start_new_session=True)
            except OSError as e:
                return BackendResult(status=PlanStatus.ERROR, reason=f"fast downward did not start: {e}")
            try:
                log, _ = proc.communicate(timeout=task.timeout)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):  # the driver's translator and search are its group
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.communicate()
                return BackendResult(status=PlanStatus.ERROR,
                                     reason=f"fast downward found no plan within the timeout ({task.timeout} s)")
            plan = d / "sas_plan"
            if proc.returncode in _FD_UNSOLVABLE:
                return BackendResult(status=PlanStatus.UNSOLVABLE,
                                     reason=f"fast downward: {_FD_UNSOLVABLE[proc.returncode]} proved there is no plan")
            if proc.returncode != 0 or not plan.is_file():
                what = _FD_EXIT.get(proc.returncode, f"exit code {proc.returncode}")
                tail = " ".join(log.strip().splitlines()[-3:])[-300:]
                return BackendResult(status=PlanStatus.ERROR, reason=f"fast downward failed ({what}): {tail}")
            text = plan.read_text(encoding="utf-8")
        try:
            behaviors = ct.behaviors(text)
            cost = sum(ct.duration(b) for b in behaviors)
        except (PlannerError, KeyError) as e:
            return BackendResult(status=PlanStatus.ERROR, reason=f"fast downward's plan does not map back: {e}")
        return BackendResult(status=PlanStatus.SOLVED_SATISFICING, behaviors=behaviors, cost=round(cost, 9))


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
