"""A robot passing through places with known objects leaves the map with the right objects, IDs
and positions (through the real KnowledgeCore)."""

from __future__ import annotations

import math

import numpy as np

from bench.perception_scenes import PLACES, corridor_scene, drive_poses, run_drive, updates_of
from schemas import ChangeKind
from services.domain.objects import CLASSES
from services.knowledge import vocab as v
from services.knowledge.core import KnowledgeCore
from services.perception.core import PerceptionCore, naive_config

# the benchmark (bench/bench_perception.py) reports p90 of one-frame errors near 0.1 m for "ours";
# tracked map positions must be at least that good
TOLERANCE = 0.2
CLASS_NAMES = {c.name for c in CLASSES}


def _objects_in(kc: KnowledgeCore) -> dict[str, tuple[str, float, float]]:
    """Objects of the whole map (not one robot's scope) standing in PLACES, by their boundaries."""
    db = kc.ondemand("kirobot1")
    bounds = {p.name: p.boundary for p in db.places if p.name in PLACES}
    from services.domain.geometry import contains

    out = {}
    for o in kc.facts.instances(v.OBJECT):
        x, y = kc.facts.value(o, v.POSITION_X), kc.facts.value(o, v.POSITION_Y)
        cls = sorted(v.local(c) for c in kc.facts.types(o) if v.local(c) in CLASS_NAMES)
        if isinstance(x, float) and isinstance(y, float) and cls and any(contains(b, x, y) for b in bounds.values()):
            out[v.local(o)] = (cls[0], x, y)
    return out


def _same_place_move_keeps_inside(kc_turtle: str) -> bool:
    """Probe the knowledge service: does OBJECT_MOVED within one place keep isInsideOf?"""
    from schemas import MapChange, MapUpdate

    kc = KnowledgeCore(kc_turtle, site_name="paper")
    kc.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_MOVED, subject="trashcan1", place="corridor11",
                                          x=23.0, y=12.8, z=0.5),)))
    return any(o.name == "trashcan1" and o.inside == "corridor11" for o in kc.ondemand("kirobot1").objects)


def test_pass_keeps_ids_moves_and_adds(kcore: KnowledgeCore) -> None:
    db = kcore.ondemand("kirobot1")
    scene = corridor_scene(db)
    before = _objects_in(kcore)
    core = PerceptionCore("kirobot1", db)
    results = run_drive(core, scene.world, drive_poses(), np.random.default_rng(7))
    for upd in updates_of(results):
        kcore.apply(upd)
    after = _objects_in(kcore)
    # every known object keeps its ID; exactly one new object (the chair)
    assert set(before) <= set(after)
    new = set(after) - set(before)
    assert len(new) == 1, f"expected one new object, got {sorted(new)}"
    (name,) = new
    assert after[name][0] == "Chair" and name.startswith("chair_corridor11_")
    # positions: every object within the tolerance of the truth
    truth = dict(scene.truth)
    truth[name] = truth.pop("new:chair")
    for n, (cls, x, y) in truth.items():
        got = after[n]
        assert got[0] == cls
        err = math.hypot(got[1] - x, got[2] - y)
        assert err < TOLERANCE, f"{n} at ({got[1]:.2f}, {got[2]:.2f}), truth ({x}, {y}): {err:.2f} m off"
    # the chair is inside corridor11 by its boundary
    new_obj = next(o for o in kcore.ondemand("kirobot1").objects if o.name == name)
    assert new_obj.inside == "corridor11"


def test_moved_object_stays_inside_its_place(kcore: KnowledgeCore, paper_turtle: str) -> None:
    assert _same_place_move_keeps_inside(paper_turtle)
    db = kcore.ondemand("kirobot1")
    scene = corridor_scene(db)
    core = PerceptionCore("kirobot1", db)
    for upd in updates_of(run_drive(core, scene.world, drive_poses(), np.random.default_rng(7))):
        kcore.apply(upd)
    (moved,) = scene.moved
    obj = next(o for o in kcore.ondemand("kirobot1").objects if o.name == moved)
    assert obj.inside == "corridor11"
    assert math.hypot(obj.x - scene.moved[moved][0], obj.y - scene.moved[moved][1]) < TOLERANCE  # type: ignore[operator]


def test_second_pass_changes_nothing(kcore: KnowledgeCore, paper_turtle: str) -> None:
    db = kcore.ondemand("kirobot1")
    scene = corridor_scene(db)
    for seed in (1, 2):
        core = PerceptionCore("kirobot1", kcore.ondemand("kirobot1"))
        results = run_drive(core, scene.world, drive_poses(), np.random.default_rng(seed))
        ups = updates_of(results)
        if seed == 2:
            kinds = [c.kind for u in ups for c in u.changes]
            added = [c.subject for u in ups for c in u.changes if c.kind is ChangeKind.OBJECT_ADDED]
            assert ChangeKind.OBJECT_ADDED not in kinds, f"a second pass added {added} again"
        for upd in ups:
            kcore.apply(upd)


def test_naive_pipeline_duplicates_objects(kcore: KnowledgeCore) -> None:
    """The paper's pipeline (eqs. 1-3, plain gating) adds known objects again; ours does not."""
    db = kcore.ondemand("kirobot1")
    scene = corridor_scene(db)
    naive = PerceptionCore("kirobot1", db, config=naive_config())
    ups = updates_of(run_drive(naive, scene.world, drive_poses(), np.random.default_rng(7)))
    added = [c for u in ups for c in u.changes if c.kind is ChangeKind.OBJECT_ADDED]
    assert len(added) >= 3, f"the naive pipeline added only {len(added)} objects"
