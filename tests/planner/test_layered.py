"""A problem's init as the model's statics plus the task's own facts (`Layered`) behaves as the one
frozenset it stands for, and what reads it (validation, the PDDL text) gives what a copy gives."""

from __future__ import annotations

import dataclasses

from hypothesis import given
from hypothesis import strategies as st

from schemas import PlanRequest, TaskKind
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.core import PlannerCore
from services.planner.model import _differing
from services.planner.pddl.problem import Layered
from services.planner.pddl.writer import problem_text
from services.planner.tasks import Refusal
from services.planner.validate import validate_plan

atoms = st.frozensets(st.tuples(st.sampled_from(["at", "isConnectedTo", "holding"]), st.sampled_from("abcde"),
                                st.sampled_from("xyz")), max_size=30)


@given(atoms, atoms)
def test_layered_is_the_union(shared: frozenset[tuple[str, ...]], own: frozenset[tuple[str, ...]]) -> None:
    lay, union = Layered(shared, own), shared | own
    assert lay == union and union == lay and hash(lay) == hash(union)
    assert len(lay) == len(union) and sorted(lay) == sorted(union)
    assert all(a in lay for a in union) and ("nope", "a", "x") not in lay
    assert (lay | {("extra", "a", "x")}) == union | {("extra", "a", "x")}
    assert isinstance(lay - shared, frozenset) and lay - shared == own - shared


def test_a_problem_validates_and_prints_the_same_as_with_one_frozenset() -> None:
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    core = PlannerCore(ondemand=kc.ondemand)
    req = PlanRequest(robot="nrlab04_1", task=TaskKind.DELIVERY, goal="corridor21", stuff="stuff1")
    reply = core.plan(req)
    assert reply.status.value.startswith("solved"), reply.reason
    prep = core.prepare(req)
    assert not isinstance(prep, Refusal), prep
    problem = prep.problem
    assert isinstance(problem.init, Layered)
    flat = dataclasses.replace(problem, init=frozenset(problem.init))
    steps = [tuple(b) for b in reply.behaviors]
    assert validate_plan(problem, steps) == validate_plan(flat, steps)
    assert validate_plan(problem, steps).valid
    broken = steps[1:]  # without its first step the plan no longer holds
    assert validate_plan(problem, broken) == validate_plan(flat, broken) and not validate_plan(problem, broken).valid
    assert problem_text(problem) == problem_text(flat)
    # the predicates the statics may hold, which validation trusts to skip them, are all they hold
    assert problem.init.shared_predicates is not None
    assert {a[0] for a in problem.init.shared} <= problem.init.shared_predicates


def test_differing_finds_the_positions_of_other_objects() -> None:
    a, b, c = object(), object(), object()
    assert _differing((a, b, c), (a, b, c)) == []
    assert _differing((a, b, c), (a, c, c)) == [1]
    same = (a, b)
    assert _differing(same, same) == []
    assert _differing(("x", "y"), (a, "y")) == [0]
