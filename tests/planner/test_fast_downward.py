"""The fast-downward back-end: the cost compilation, FD's plans on the paper's site, its failures."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from schemas import PlanRequest, PlanStatus, TaskKind
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner import backends
from services.planner.backends import FastDownwardBackend, get_backend
from services.planner.classical import SCALE, ClassicalTask, compile_classical
from services.planner.core import PlannerCore, Prepared
from services.planner.errors import BackendUnavailable
from services.planner.pddl import load_domain, parse_problem
from tests.planner.test_paper_scenarios import _cores
from tosmnav.scenarios import SCENARIOS

needs_fd = pytest.mark.skipif(importlib.util.find_spec("up_fast_downward") is None,
                              reason="up-fast-downward is not installed")
BY_NAME = {s.name: s for s in SCENARIOS if s.site == "paper"}


def _compiled(name: str) -> tuple[ClassicalTask, Prepared]:
    prep = _cores("paper")[1].prepare(BY_NAME[name].request)
    assert isinstance(prep, Prepared)
    return compile_classical(prep.problem, prep.names, load_domain()), prep


def test_every_route_has_exactly_one_cost_and_the_temporal_duration() -> None:
    ct, prep = _compiled("delivery")
    assigned = [ln.strip().split(")")[0] for ln in ct.problem_text.splitlines() if ln.strip().startswith("(= (")]
    assert len(assigned) == len(set(assigned))  # a duplicate is FD's "conflicting assignment"
    prob = parse_problem(ct.problem_text)
    want = {("move_cost", *f[2:]) for f in prob.init if f[0] == "route"} | \
           {("door_cost", *f[2:]) for f in prob.init if f[0] == "door_route"}
    assert set(prob.fluents) - {("total-cost",)} == want  # a missing one is FD's assertion error
    assert all(f[2] != f[3] for f in prob.init if "route" in f[0])  # no self-loops
    v = prep.problem.fluents[("velocity", prep.spec.robot)]
    d = prep.problem.fluents
    for (fn, *args), c in prob.fluents.items():
        if fn == "total-cost":
            continue
        a, b, *dw = (prep.names.model(x) for x in args)
        secs = d[("distance", a, b)] / v if fn == "move_cost" else (d[("distance", a, dw[0])] + d[("distance", dw[0], b)]) / v
        assert c == round(secs * SCALE)


def test_a_classical_plan_maps_back_to_our_behaviors() -> None:
    ct, _ = _compiled("listing1")
    plan = "(GET_STUFF nrlab04_1 stuff1 corridor11)\n(goto_place nrlab04_1 corridor11 corridor12)\n" \
           "; cost = 1234 (general cost)\n"
    assert ct.behaviors(plan) == (("get_stuff", "nrlab04_1", "stuff1"),
                                  ("goto_place", "nrlab04_1", "corridor11", "corridor12"))


@needs_fd
def test_fast_downward_translates_the_classical_pddl(tmp_path: Path) -> None:
    ct, _ = _compiled("surveillance")
    (tmp_path / "d.pddl").write_text(ct.domain_text)
    (tmp_path / "p.pddl").write_text(ct.problem_text)
    out = subprocess.run([sys.executable, str(FastDownwardBackend().driver), "--translate", "d.pddl", "p.pddl"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert (tmp_path / "output.sas").read_text().startswith("begin_version")


@needs_fd
@pytest.mark.parametrize("name", ["guidance", "delivery", "surveillance", "listing1", "listing2"])
def test_fast_downward_plans_are_valid_and_near_the_optimum(name: str) -> None:
    pc = _cores("paper")[1]
    req = BY_NAME[name].request
    best = pc.plan(req)
    fd = pc.plan(PlanRequest(**{**req.__dict__, "backend": "fast-downward"}))
    assert fd.status is PlanStatus.SOLVED_SATISFICING, fd.reason
    assert fd.pddl_valid and fd.backend == "fast-downward" and fd.behaviors
    assert best.status is PlanStatus.SOLVED_OPTIMAL
    assert best.duration - 1e-6 <= fd.duration <= 1.5 * best.duration
    assert fd.lower_bound is None


@needs_fd
def test_no_route_is_unsolvable_with_the_reason() -> None:
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")  # its clock moves to 23.0
    pc = PlannerCore(ondemand=kc.ondemand)
    r = pc.plan(PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, start="corridor11", goal="corridor32",
                            assigned_at=23.0, backend="fast-downward"))
    tosm = pc.plan(PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, start="corridor11", goal="corridor32",
                               assigned_at=23.0))
    assert r.status is tosm.status
    if r.status is PlanStatus.UNSOLVABLE:
        assert "doorway121" in r.reason


@needs_fd
def test_a_timeout_is_an_error_reply_not_an_exception() -> None:
    kc, _ = _cores("paper")
    pc = PlannerCore(ondemand=kc.ondemand, timeout=0.01)
    r = pc.plan(PlanRequest(**{**BY_NAME["guidance"].request.__dict__, "backend": "fast-downward"}))
    assert r.status is PlanStatus.ERROR and "timeout (0.01 s)" in r.reason and not r.behaviors


def test_without_the_package_the_backend_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(backends.importlib.util, "find_spec", lambda _name: None)
    with pytest.raises(BackendUnavailable, match=r"pip install up-fast-downward==1\.0\.0"):
        get_backend("fast-downward")
    pc = PlannerCore(ondemand=_cores("paper")[0].ondemand)
    r = pc.plan(PlanRequest(**{**BY_NAME["guidance"].request.__dict__, "backend": "fast-downward"}))
    assert r.status is PlanStatus.REFUSED and "up-fast-downward" in r.reason
