"""A new revision's planning model, PDDL statics and behavior graph, derived from the previous
revision's, equal what a fresh build gives, change after random change (and plans agree)."""

from __future__ import annotations

import dataclasses
import random
from functools import cache

import pytest

from schemas import DoorState, ObjectInfo, OnDemandDatabase, PlanRequest, TaskKind
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner import pddl
from services.planner.core import PlannerCore
from services.planner.graph import BehaviorGraph
from services.planner.model import build_model, derive_model
from services.planner.tasks import TaskSpec, resolve_task


@cache
def _db(robot: str) -> OnDemandDatabase:
    return KnowledgeCore(resolve_site("paper").turtle, site_name="paper").ondemand(robot)


def _mutate(db: OnDemandDatabase, rng: random.Random) -> OnDemandDatabase:
    """One map change of the kinds perception and operators make."""
    places = list(db.places)
    leaves = [i for i, p in enumerate(places) if p.is_leaf]
    pick = rng.random()
    if pick < 0.08:  # the robot moved (the gateway's update after every behavior)
        return dataclasses.replace(db, located_at=places[rng.choice(leaves)].name, revision=db.revision + 1)
    if pick < 0.3:
        i = rng.choice(leaves)
        places[i] = dataclasses.replace(places[i], blocked=not places[i].blocked)
    elif pick < 0.45:
        i = rng.choice(leaves)
        p = places[i]
        places[i] = dataclasses.replace(p, x=(p.x or 0.0) + rng.uniform(-2, 2), y=(p.y or 0.0) + rng.uniform(-2, 2))
    elif pick < 0.55:
        i = rng.choice(leaves)
        places[i] = dataclasses.replace(places[i], available_start=rng.choice((None, 8.0)),
                                        available_end=rng.choice((None, 18.0)))
    elif pick < 0.68:  # perception: a box put down in a leaf place, or an object (a door too) taken away
        objects = list(db.objects)
        if rng.random() < 0.5 or not objects:
            p = places[rng.choice(leaves)]
            objects.append(ObjectInfo(name=f"box{db.revision}_{rng.randrange(1000)}", classes=("Box",), inside=p.name,
                                      x=p.x, y=p.y))
            objects.sort(key=lambda o: o.name)
        else:
            doors = [i for i, o in enumerate(objects) if o.state is not None]
            objects.pop(rng.choice(doors) if doors and rng.random() < 0.5 else rng.randrange(len(objects)))
        return dataclasses.replace(db, objects=tuple(objects), revision=db.revision + 1)
    elif pick < 0.8 and db.objects:
        objects = list(db.objects)
        doors = [i for i, o in enumerate(objects) if o.state is not None] or list(range(len(objects)))
        i = rng.choice(doors)
        objects[i] = dataclasses.replace(objects[i], state=rng.choice((DoorState.OPEN, DoorState.CLOSED, DoorState.AJAR)))
        return dataclasses.replace(db, objects=tuple(objects), revision=db.revision + 1)
    else:
        conns = list(db.connections)
        if rng.random() < 0.6 and conns:
            conns.pop(rng.randrange(len(conns)))
        else:
            a, b = sorted(rng.sample([places[i].name for i in leaves], 2))
            conns.append((a, b))
        return dataclasses.replace(db, connections=tuple(sorted(set(conns))), revision=db.revision + 1)
    return dataclasses.replace(db, places=tuple(places), revision=db.revision + 1)


@pytest.mark.parametrize("robot", ["nrlab04_1", "kirobot1", "smartcookie1"])
@pytest.mark.parametrize("seed", range(4))
def test_derived_model_statics_and_graph_equal_fresh_builds(robot: str, seed: int) -> None:
    rng = random.Random(seed)
    domain = pddl.load_domain()
    request = PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal="x")
    db = _db(robot)
    model = build_model(db, request)
    start = db.located_at or next(iter(model.kind))
    resolved = resolve_task(model, db, PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal=start))
    assert isinstance(resolved, TaskSpec), resolved
    spec = dataclasses.replace(resolved, start=start)
    graph = BehaviorGraph.from_problem(pddl.build_problem(model, spec), domain)
    derived_some = 0
    for _ in range(25):
        new_db = _mutate(db, rng)
        fresh = build_model(new_db, request)
        out = derive_model(model, db, new_db, request)
        assert out is not None  # these changes never reach the working area or the robot
        derived, redo = out
        derived_some += 1
        assert derived == fresh
        assert list(derived.kind) == list(fresh.kind) and list(derived.neighbours) == list(fresh.neighbours)
        pddl.derive_static(model, derived, redo)
        st_d, st_f = pddl._static(derived), pddl._static(build_model(new_db, request))
        assert (st_d.objects, st_d.init, st_d.fluents) == (st_f.objects, st_f.init, st_f.fluents)
        assert list(st_d.objects) == list(st_f.objects)
        problem = pddl.build_problem(derived, spec)
        graph = graph.derive(problem, domain, redo)
        fresh_problem = pddl.build_problem(fresh, spec)
        assert graph.adj == BehaviorGraph.from_problem(fresh_problem, domain).adj
        # the adjacency a problem carries is its isConnectedTo facts
        assert graph.adj == BehaviorGraph.from_problem(dataclasses.replace(fresh_problem, adjacency=None), domain).adj
        db, model = new_db, derived
    assert derived_some == 25


def test_a_robot_change_builds_anew() -> None:
    db = _db("kirobot1")
    request = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="x")
    model = build_model(db, request)
    assert derive_model(model, db, dataclasses.replace(db, velocity=db.velocity * 2, revision=1), request) is None
    moved = dataclasses.replace(db, located_at="corridor35", revision=1)  # the robot's own move: derived
    out = derive_model(model, db, moved, request)
    assert out is not None and out[0] == build_model(moved, request) and not out[1]
    p = next(p for p in db.places if p.inside)
    other = dataclasses.replace(db, places=tuple(dataclasses.replace(q, inside=()) if q is p else q
                                                 for q in db.places), revision=1)
    assert derive_model(model, db, other, request) is None  # the working area may change


def test_plans_after_changes_equal_a_fresh_core() -> None:
    """The planner core across revisions (derived models and graphs) answers like a new one."""
    rng = random.Random(11)
    holder = {"db": _db("nrlab04_1")}
    core = PlannerCore(ondemand=lambda _r, _a: holder["db"])
    req = PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal="corridor21")
    core.plan(req)
    for _ in range(15):
        holder["db"] = _mutate(holder["db"], rng)
        got = core.plan(req)
        want = PlannerCore(ondemand=lambda _r, _a: holder["db"]).plan(req)
        assert (got.status, got.behaviors, got.duration, got.reason) == (want.status, want.behaviors, want.duration,
                                                                         want.reason)
