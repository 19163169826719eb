"""Two doorways in a row (a double-door entrance, an airlock) can be passed: plans go through them,
the validator, VAL's domain, Fast Downward's compilation and the behavior database agree."""

from __future__ import annotations

import dataclasses
import importlib.util

import pytest

from schemas.messages import (
    DoorState,
    ObjectInfo,
    OnDemandDatabase,
    PlaceInfo,
    PlanRequest,
    PlanStatus,
    TaskKind,
)
from services.planner.core import PlannerCore, Prepared
from services.planner.model import build_model
from tests.planner.planner_worlds import mini


def _airlock_db() -> OnDemandDatabase:
    """room14 gets a second way out: room14 - lock_a - lock_b - c13, two doorways in a row, each with
    a door (glass outside, wood inside); the old way (doorway14 to c12) is closed by its door."""
    db = mini()
    places = (*db.places,
              PlaceInfo(name="lock_a", classes=("Doorway",), is_leaf=True, inside=("floor1",), x=16.0, y=8.0,
                        floor=1, entrance_size=1.5),
              PlaceInfo(name="lock_b", classes=("Doorway",), is_leaf=True, inside=("floor1",), x=18.0, y=6.0,
                        floor=1, entrance_size=1.5))
    objects = (*db.objects,
               ObjectInfo(name="door_a", classes=("HingedDoor",), inside="lock_a", material="wood", state=DoorState.OPEN),
               ObjectInfo(name="door_b", classes=("AutomaticDoor",), inside="lock_b", material="glass", state=DoorState.OPEN),
               ObjectInfo(name="door14", classes=("HingedDoor",), inside="doorway14", material="wood", state=DoorState.CLOSED))
    connections = tuple(sorted({*db.connections, ("lock_a", "room14"), ("lock_a", "lock_b"), ("c13", "lock_b")}))
    return dataclasses.replace(db, places=places, objects=objects, connections=connections,
                               can_working_at=tuple(sorted({*db.can_working_at, "lock_a", "lock_b"})))


def test_a_plan_passes_two_doorways_in_a_row_and_validates() -> None:
    db = _airlock_db()
    req = PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, start="room14", goal="c13")
    reply = PlannerCore(ondemand=lambda _r, _a: db).plan(req)
    assert reply.status is PlanStatus.SOLVED_OPTIMAL and reply.pddl_valid
    assert reply.behaviors == (("goto_place_through_doorways", "bot1", "room14", "c13", "lock_a", "lock_b"),)
    d = lambda a, b: ((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5  # noqa: E731
    assert reply.duration == pytest.approx(d((10, 8), (16, 8)) + d((16, 8), (18, 6)) + d((18, 6), (20, 0)), abs=1e-3)
    (step,) = reply.plan
    names = [(a.name, a.args) for a in step.actions]
    assert names == [("move_to", ("lock_a",)), ("check_door", ("door_a",)), ("move_to", ("lock_b",)),
                     ("check_door", ("door_b",)), ("move_to", ("c13",))]
    sensors = {a.args[0]: a.sensor for a in step.actions if a.name == "check_door"}
    assert sensors == {"door_a": "depth", "door_b": "ultrasonic"}


@pytest.mark.skipif(importlib.util.find_spec("up_fast_downward") is None, reason="Fast Downward not installed")
def test_fast_downward_agrees_on_the_double_doorway_plan() -> None:
    db = _airlock_db()
    req = PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, start="room14", goal="c13")
    ours = PlannerCore(ondemand=lambda _r, _a: db).plan(req)
    fd = PlannerCore(ondemand=lambda _r, _a: db).plan(dataclasses.replace(req, backend="fast-downward"))
    assert fd.status.value.startswith("solved") and fd.pddl_valid, fd.reason
    assert fd.behaviors == ours.behaviors and fd.duration == pytest.approx(ours.duration)


def test_the_model_keeps_both_doorways_usable() -> None:
    model = build_model(_airlock_db(), PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, goal="c13"))
    assert model.kind["lock_a"] == model.kind["lock_b"] == "doorway"


def test_val_accepts_the_double_doorway_plan() -> None:
    from services.planner.pddl import domain_text, problem_text
    from tests.planner.test_validate import _val

    db = _airlock_db()
    req = PlanRequest(robot="bot1", task=TaskKind.GUIDANCE, start="room14", goal="c13")
    core = PlannerCore(ondemand=lambda _r, _a: db)
    prep = core.prepare(req)
    reply = core.plan(req)
    assert isinstance(prep, Prepared)
    (b,) = reply.plan
    line = f"0.000: ({b.behavior[0]} {' '.join(prep.names.pddl(a) for a in b.behavior[1:])}) [{b.duration:.4f}]\n"
    out = _val(domain_text(), problem_text(prep.problem, prep.names), line)
    assert "Plan valid" in out, out
