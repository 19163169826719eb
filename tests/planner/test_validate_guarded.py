"""Quantifiers guarded by an atom visit only that atom's facts: the same verdicts as trying every
object of the type, on our plans and on corrupted ones, and fewer objects visited."""

from __future__ import annotations

import random

import pytest

from services.planner.pddl import PddlProblem
from services.planner.sexpr import SExpr
from services.planner.validate import _World, validate_plan
from tests.planner.test_validate import REQUESTS, core, prepared


def _every_object(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_World, "guarded", lambda *_a, **_k: None)


def _plans() -> list[tuple[PddlProblem, list[tuple[str, ...]]]]:
    rng = random.Random(5)
    out = []
    for req in REQUESTS:
        problem = prepared(req).problem
        plan = [tuple(b) for b in core().plan(req).behaviors]
        out.append((problem, plan))
        for _ in range(6):  # a step dropped, two swapped, one repeated
            bad = list(plan)
            i, j = rng.randrange(len(bad)), rng.randrange(len(bad))
            kind = rng.choice(("drop", "swap", "repeat"))
            if kind == "drop":
                del bad[i]
            elif kind == "swap":
                bad[i], bad[j] = bad[j], bad[i]
            else:
                bad.insert(i, bad[j])
            out.append((problem, bad))
    return out


def test_same_verdicts_as_trying_every_object(monkeypatch: pytest.MonkeyPatch) -> None:
    cases = _plans()
    guarded = [validate_plan(pb, plan) for pb, plan in cases]
    _every_object(monkeypatch)
    full = [validate_plan(pb, plan) for pb, plan in cases]
    assert guarded == full
    assert any(r.valid for r in full) and any(not r.valid for r in full)


def test_a_delivery_visits_fewer_objects_than_the_map_has(monkeypatch: pytest.MonkeyPatch) -> None:
    problem = prepared(REQUESTS[1]).problem
    plan = core().plan(REQUESTS[1]).behaviors
    visits = {"n": 0}
    real = _World.holds

    def counting(self: _World, f: SExpr, b: dict[str, str], state: set[tuple[str, ...]]) -> bool:
        visits["n"] += 1
        return real(self, f, b, state)

    monkeypatch.setattr(_World, "holds", counting)
    assert validate_plan(problem, plan).valid
    guarded_visits = visits["n"]
    visits["n"] = 0
    _every_object(monkeypatch)
    assert validate_plan(problem, plan).valid
    assert guarded_visits < visits["n"]
