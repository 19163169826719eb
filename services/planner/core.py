"""The planner's pure core: PlanRequest -> PlanReply. No I/O but `emit_pddl`, which writes files.

    core = PlannerCore(ondemand=lambda robot, assigned_at: db, clock=time.perf_counter)
    reply = core.plan(request)

`plan` never raises for a bad request: it answers with a status and a reason. A `TosmError`
raised by `ondemand` becomes REFUSED when the code says the robot or a name is unknown
(UNKNOWN_ROBOT, UNKNOWN_INDIVIDUAL, NOT_FOUND) and ERROR otherwise, with the error's message.
Every plan is checked by `validate.validate_plan` against the generated problem before it
leaves (`pddl_valid`); a plan that fails is answered with ERROR and the validator's reason.
Replies depend only on the request and the database (the RNG is seeded), except `timings_ms`
= {"query", "problem", "planning", "validation"} in milliseconds from the injected clock.
`request.waits` (expected waits at shared places, `waits.py`) weigh the tosm engine's graph, so its
plan is optimal for duration + waits; the reply's `duration` is the validated plan's own and
`wait` the waits it incurs. Other back-ends plan on durations alone (their reason says so).
"""

from __future__ import annotations

import dataclasses
import functools
import random
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from schemas.errors import ErrorCode, TosmError
from schemas.keys import MAX_CHUNK, valid_chunk
from schemas.messages import (
    ObstacleKind,
    OnDemandDatabase,
    PlanObstacle,
    PlanReply,
    PlanRequest,
    PlanStatus,
    TaskKind,
)

from . import engine
from .backends import Backend, BackendResult, PlanningTask, get_backend
from .behaviors import plan_behaviors
from .cache import CachedModel, ModelCache
from .errors import BackendUnavailable, BadRequest, PlannerError
from .explain import no_route
from .graph import BehaviorGraph
from .model import PlanningModel
from .names import NameMap
from .pddl import (
    PddlProblem,
    build_problem,
    domain_text,
    load_domain,
    name_map,
    problem_text,
    write_problem,
)
from .tasks import Lookup, Refusal, TaskSpec, resolve_task
from .validate import validate_plan
from .waits import check_waits, plan_wait, relevant

__all__ = ["PlannerCore", "Prepared"]

# Where databases come from: (robot, assigned_at) -> the robot's database at a revision no older
# than any update acknowledged before the call (the adapter's KnowledgeClient asks every time).
OnDemand = Callable[[str, float | None], OnDemandDatabase]
_UNKNOWN = (ErrorCode.UNKNOWN_ROBOT, ErrorCode.UNKNOWN_INDIVIDUAL, ErrorCode.NOT_FOUND)


def refusal(e: TosmError) -> Refusal:
    """The one mapping of an error to a reply's status: REFUSED when the request names something
    that is not there (an unknown robot or name, a back-end that is not installed), ERROR otherwise
    (the knowledge service failed, a back-end broke); the reason is the error's message, and an
    unknown robot or name is also said as an obstacle."""
    if isinstance(e, BackendUnavailable):
        return Refusal(PlanStatus.REFUSED, e.message)
    if e.code not in _UNKNOWN:
        return Refusal(PlanStatus.ERROR, e.message)
    kind = ObstacleKind.ROBOT if e.code is ErrorCode.UNKNOWN_ROBOT else ObstacleKind.UNKNOWN_PLACE
    return Refusal(PlanStatus.REFUSED, e.message, (PlanObstacle(kind=kind),))


@dataclass(frozen=True)
class Prepared:
    db: OnDemandDatabase
    model: PlanningModel
    spec: TaskSpec
    problem: PddlProblem
    cached: CachedModel | None = field(default=None, compare=False, repr=False)  # where the graph is kept

    @functools.cached_property
    def names(self) -> NameMap:
        """The PDDL names of the problem's objects: made only when asked (an external planner, the
        PDDL text), since the built-in search needs none and a campus map has tens of thousands."""
        return name_map(self.problem)


@dataclass
class PlannerCore:
    ondemand: OnDemand
    clock: Callable[[], float] = time.perf_counter  # only for timings_ms (volatile)
    seed: int = 0
    timeout: float = 10.0  # external back-ends, seconds
    exact_limit: int = 13  # patrols up to this many places are solved exactly
    # what a name is in the whole map (for refusals that tell "outside the robot's area" from "not in
    # the map"); None: only the robot's database is known
    lookup: Lookup | None = None
    # models (and behavior graphs) kept: at least one per robot of the fleet, or a dispatcher that
    # asks every robot in turn rebuilds each one every time
    model_cache: int = 128
    _backends: dict[str, Backend] = field(default_factory=dict, repr=False)
    # planning models and behavior graphs of recent (database, restrictions), derived from the
    # previous revision's when only some places changed
    _models: ModelCache = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._models = ModelCache(recent=self.model_cache, lines=2 * self.model_cache)

    def retain_models(self, robots: frozenset[str]) -> int:
        """Keep only `robots`' planning models (a replica's own robots); how many entries went."""
        return self._models.retain(robots)

    def cached_robots(self) -> frozenset[str]:
        """The robots whose planning models are held."""
        return self._models.robots()

    def prepare(self, request: PlanRequest, db: OnDemandDatabase | None = None) -> Prepared | Refusal:
        """The database, model, task and problem of a request, or why there is none."""
        if db is None:
            try:
                db = self.ondemand(request.robot, request.assigned_at)
            except TosmError as e:
                return refusal(e)
        if db.robot != request.robot:
            return Refusal(PlanStatus.ERROR, f"the on-demand database is for {db.robot}, not {request.robot}")
        if not db.velocity or db.velocity <= 0:
            return Refusal(PlanStatus.REFUSED, f"{db.robot} has no positive velocity in the map",
                           (PlanObstacle(kind=ObstacleKind.ROBOT),))
        cached = self._models.model(db, request)
        spec = resolve_task(cached.model, db, request, self.lookup)
        if isinstance(spec, Refusal):
            return spec
        problem = build_problem(cached.model, spec)
        return Prepared(db=db, model=cached.model, spec=spec, problem=problem, cached=cached)

    def _backend(self, name: str) -> Backend:
        if name not in self._backends:
            self._backends[name] = get_backend(name)
        return self._backends[name]

    def plan(self, request: PlanRequest) -> PlanReply:
        t0 = self.clock()
        try:
            if not valid_chunk(request.robot):  # it names a key of the knowledge service: refuse before asking
                raise TosmError(f"robot {request.robot[:80]!r} is not a robot name: letters, digits, '_', '.', '-', "
                                f"at most {MAX_CHUNK} characters", ErrorCode.UNKNOWN_ROBOT)
            bad = check_waits(request.waits)
            if bad is not None:
                return PlanReply(status=PlanStatus.REFUSED, robot=request.robot, task=request.task,
                                 backend=request.backend, request_id=request.request_id, reason=bad,
                                 obstacles=(PlanObstacle(kind=ObstacleKind.TASK),))
            got = self.ondemand(request.robot, request.assigned_at)
            db: OnDemandDatabase | None = got
            refused = None
            if request.min_revision is not None and got.revision < request.min_revision:
                refused = Refusal(PlanStatus.ERROR, f"stale: the knowledge service answered at revision {got.revision}, "
                                  f"older than min_revision {request.min_revision}; an update with that revision "
                                  "was never acknowledged by it")
        except TosmError as e:
            db, refused = None, refusal(e)
        t1 = self.clock()
        times = {"query": (t1 - t0) * 1e3, "problem": 0.0, "planning": 0.0, "validation": 0.0}
        base: dict[str, Any] = {"robot": request.robot, "task": request.task, "backend": request.backend,
                "request_id": request.request_id, "timings_ms": times}
        prep = refused or self.prepare(request, db)
        if isinstance(prep, Refusal):
            times["problem"] = (self.clock() - t1) * 1e3
            return PlanReply(status=prep.status, reason=prep.reason, revision=db.revision if db else 0,
                             obstacles=prep.obstacles, **base)
        base["revision"] = prep.db.revision
        try:
            backend = self._backend(request.backend)
        except BackendUnavailable as e:
            no = refusal(e)
            return PlanReply(status=no.status, reason=no.reason, **base)
        task = self._task(prep, request)
        t2 = self.clock()
        times["problem"] = (t2 - t1) * 1e3
        skipped: list[tuple[str, str]] = []
        first: tuple[PlanObstacle, ...] = ()  # why the first skipped place (or the task) has no route
        while True:
            try:
                result = backend.solve(task)
            except PlannerError as e:
                no = refusal(e)
                result = BackendResult(status=no.status, reason=no.reason)
            if result.status is not PlanStatus.UNSOLVABLE:
                break
            leg = result.unreachable or engine.solve(prep.spec, prep.problem, task.domain,
                                                     random.Random(self.seed), 0).unreachable
            reason, lost = no_route(prep.model, *leg) if leg else (result.reason, ())
            partial = self._without(prep, leg[1]) if leg else None
            if partial is None:
                times["planning"] = (self.clock() - t2) * 1e3
                return PlanReply(status=PlanStatus.UNSOLVABLE, reason=reason, skipped=tuple(skipped),
                                 obstacles=lost, **base)
            first = first or lost
            skipped.append((leg[1], reason))  # type: ignore[index]
            prep = partial
            task = self._task(prep, request)
        t3 = self.clock()
        times["planning"] = (t3 - t2) * 1e3
        if result.status not in (PlanStatus.SOLVED_OPTIMAL, PlanStatus.SOLVED_SATISFICING):
            return PlanReply(status=result.status, reason=result.reason, **base)
        report = validate_plan(prep.problem, result.behaviors, times=result.times, durations=result.durations,
                               domain=task.domain, tolerance=1e-6 if result.durations is None else 2e-3)
        times["validation"] = (self.clock() - t3) * 1e3
        if not report.valid:
            step = f"step {report.failed_step + 1}: " if report.failed_step is not None else ""
            return PlanReply(status=PlanStatus.ERROR, behaviors=result.behaviors,
                             reason=f"the {backend.name} plan fails validation: {step}{report.reason}", **base)
        plan = plan_behaviors(prep.model, result.behaviors, report.durations, result.times)
        lb = result.lower_bound
        status: PlanStatus = result.status
        why = result.reason
        waits = dict(relevant(request.waits, prep.problem.objects))
        wait = plan_wait(result.behaviors, waits)
        if waits and backend.name != "tosm":
            why = "; ".join(x for x in (why, f"the {backend.name} back-end plans on durations alone: the expected "
                                             f"waits ({wait:g} s on this plan) did not choose the route") if x)
        if skipped:
            status = PlanStatus.SOLVED_PARTIAL
            why = "; ".join(x for x in (f"partial: {len(skipped)} of the places cannot be reached and were "
                                        "skipped: " + ", ".join(p for p, _ in skipped), why) if x)
        return PlanReply(status=status, behaviors=result.behaviors, duration=round(report.duration, 6),
                         lower_bound=round(lb, 6) if lb is not None else None, reason=why,
                         plan=plan, pddl_valid=True, skipped=tuple(skipped), obstacles=first if skipped else (),
                         wait=round(wait, 6), **base)

    def _task(self, prep: Prepared, request: PlanRequest) -> PlanningTask:
        graph: BehaviorGraph | None = None
        if request.backend == "tosm":
            waits = relevant(request.waits, prep.problem.objects)
            graph = (self._models.graph(prep.cached, prep.problem, waits) if prep.cached is not None
                     else BehaviorGraph.from_problem(prep.problem, load_domain(), dict(waits)) if waits else None)
        return PlanningTask(spec=prep.spec, problem=prep.problem, names_of=lambda: prep.names, domain=load_domain(),
                            domain_text=domain_text(), problem_text=lambda: problem_text(prep.problem, prep.names),
                            seed=self.seed, timeout=self.timeout, exact_limit=self.exact_limit, graph=graph)

    def _without(self, prep: Prepared, place: str) -> Prepared | None:
        """A surveillance or patrol without one place it cannot reach (None when the place is not one
        of the task's places, or none would be left: then the task is unsolvable as a whole)."""
        spec = prep.spec
        if spec.kind not in (TaskKind.SURVEILLANCE, TaskKind.PATROL) or place not in spec.places \
                or place in (spec.start, spec.home_place) or len(spec.places) <= 1:
            return None
        fewer = dataclasses.replace(spec, places=tuple(p for p in spec.places if p != place))
        problem = build_problem(prep.model, fewer)
        return dataclasses.replace(prep, spec=fewer, problem=problem)

    def emit_pddl(self, request: PlanRequest, directory: str | Path) -> tuple[Path, Path]:
        """Write domain.pddl and <robot>-<task>.pddl into `directory`; BadRequest if refused."""
        prep = self.prepare(request)
        if isinstance(prep, Refusal):
            raise BadRequest(prep.reason)
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        dom = out / "domain.pddl"
        prob = out / f"{NameMap.build([prep.problem.name]).pddl(prep.problem.name)}.pddl"
        dom.write_text(domain_text(), encoding="utf-8")
        with prob.open("w", encoding="utf-8") as f:
            write_problem(prep.problem, prep.names, f)
        return dom, prob
