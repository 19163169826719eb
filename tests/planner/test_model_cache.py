"""The planner's model cache: one entry per database and restrictions, models and graphs derived
across revisions equal fresh builds, concurrent queries share one entry, and the one error mapping."""

from __future__ import annotations

import dataclasses
import threading

import pytest

from schemas.errors import ErrorCode, TosmError
from schemas.messages import PlanRequest, PlanStatus, TaskKind
from services.planner.cache import ModelCache
from services.planner.core import PlannerCore, Prepared, refusal
from services.planner.errors import BackendUnavailable, PddlSyntaxError
from services.planner.graph import BehaviorGraph
from services.planner.model import build_model
from services.planner.pddl import build_problem, load_domain, statics_of
from services.planner.tasks import TaskSpec, resolve_task
from tests.planner.planner_worlds import mini

REQ = PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="room14")


def test_the_same_database_and_restrictions_share_one_entry() -> None:
    cache, db = ModelCache(), mini()
    a = cache.model(db, REQ)
    assert cache.model(db, dataclasses.replace(REQ, goal="c13")) is a  # the goal is not a restriction
    assert cache.model(db, dataclasses.replace(REQ, blocked=("c12",))) is not a
    assert cache.model(dataclasses.replace(db), REQ) is not a  # an equal copy is another database


def test_a_new_revision_is_derived_and_equals_a_fresh_build() -> None:
    cache, db = ModelCache(), mini()
    first = cache.model(db, REQ)
    spec = resolve_task(first.model, db, REQ)
    assert isinstance(spec, TaskSpec)
    cache.graph(first, build_problem(first.model, spec))
    places = tuple(dataclasses.replace(p, blocked=True) if p.name == "c13" else p for p in db.places)
    new_db = dataclasses.replace(db, places=places, revision=db.revision + 1)
    second = cache.model(new_db, REQ)
    fresh = build_model(new_db, REQ)
    assert second.model == fresh and second.redo and second.derive_from is first.graph
    assert statics_of(second.model) == statics_of(dataclasses.replace(fresh))
    problem = build_problem(second.model, spec)
    graph = cache.graph(second, problem)
    assert graph.adj == BehaviorGraph.from_problem(build_problem(fresh, spec), load_domain()).adj
    assert second.derive_from is None and cache.graph(second, problem) is graph


def test_the_tables_keep_their_size() -> None:
    cache = ModelCache(recent=2, lines=2)
    dbs = [dataclasses.replace(mini(at=a), revision=i) for i, a in enumerate(("c11", "c12", "c13"))]
    entries = [cache.model(db, REQ) for db in dbs]
    assert cache.model(dbs[2], REQ) is entries[2] and cache.model(dbs[1], REQ) is entries[1]
    assert len(cache._recent) == 2 and len(cache._lines) == 1
    for place in ("c12", "c13", "r00"):
        cache.model(dbs[2], dataclasses.replace(REQ, blocked=(place,)))
    assert len(cache._recent) == 2 and len(cache._lines) == 2


def test_concurrent_queries_share_one_model_and_answer_alike() -> None:
    db = mini()
    core = PlannerCore(ondemand=lambda r, a: db, clock=lambda: 0.0)
    start = threading.Barrier(8)
    replies = []

    def ask() -> None:
        start.wait()
        replies.append(core.plan(REQ))

    threads = [threading.Thread(target=ask) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(replies) == 8 and all(r == replies[0] for r in replies)
    assert replies[0].status is PlanStatus.SOLVED_OPTIMAL
    prep = core.prepare(REQ)
    assert isinstance(prep, Prepared) and prep.cached is core._models.model(db, REQ)


@pytest.mark.parametrize(("error", "status"), [
    (TosmError("no robot r9", ErrorCode.UNKNOWN_ROBOT), PlanStatus.REFUSED),
    (TosmError("no place p", ErrorCode.UNKNOWN_INDIVIDUAL), PlanStatus.REFUSED),
    (TosmError("not found", ErrorCode.NOT_FOUND), PlanStatus.REFUSED),
    (BackendUnavailable("the x back-end is not installed"), PlanStatus.REFUSED),
    (TosmError("knowledge timed out", ErrorCode.TIMEOUT), PlanStatus.ERROR),
    (PddlSyntaxError("bad PDDL"), PlanStatus.ERROR),
])
def test_one_mapping_of_errors_to_statuses(error: TosmError, status: PlanStatus) -> None:
    got = refusal(error)
    assert (got.status, got.reason) == (status, error.message)


def test_retain_keeps_only_the_named_robots_models() -> None:
    cache, db = ModelCache(), mini()
    other = dataclasses.replace(db, robot="bot2")
    a = cache.model(db, REQ)
    cache.model(other, dataclasses.replace(REQ, robot="bot2"))
    cache.model(other, dataclasses.replace(REQ, robot="bot2", blocked=("c12",)))
    assert cache.robots() == {"bot1", "bot2"}
    assert cache.retain(frozenset({"bot1"})) == 4  # bot2's two lines, each in both tables
    assert cache.robots() == {"bot1"}
    assert cache.model(db, REQ) is a  # the kept robot still hits
    assert cache.retain(frozenset()) == 2 and cache.robots() == frozenset()


def test_the_core_retains_its_robots_models() -> None:
    db = mini()
    core = PlannerCore(ondemand=lambda robot, _at: dataclasses.replace(db, robot=robot))
    core.plan(REQ)
    core.plan(dataclasses.replace(REQ, robot="bot2"))
    assert core.cached_robots() == {"bot1", "bot2"}
    core.retain_models(frozenset({"bot2"}))
    assert core.cached_robots() == {"bot2"}
