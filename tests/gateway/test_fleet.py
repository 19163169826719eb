"""Four robots at once; kinematics; the world's changes; scenario files; the driver registry."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from schemas import PlanRequest, TaskKind
from schemas.robot import TaskOutcome, WorldEvent, WorldEventKind
from schemas.sensors import Pose
from services.robot_gateway.driver import Driver, DriverUnavailable, load_fleet
from services.robot_gateway.errors import ScenarioError
from services.robot_gateway.sim.kinematics import (
    DriveKind,
    Kinematics,
    plan_motion,
    plan_spin,
    pose_at,
)
from services.robot_gateway.sim.scenario import load_scenario, parse_scenario
from tests.gateway.fixtures import paper_site

FOUR = (
    PlanRequest(robot="nrlab04_1", task=TaskKind.DELIVERY, stuff="stuff1", goal="corridor32", pickup="corridor11"),
    PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor32"),
    PlanRequest(robot="nrlab02_1", task=TaskKind.SURVEILLANCE, places=("corridor38", "corridor39"), return_home=True),
    PlanRequest(robot="smartcookie1", task=TaskKind.PATROL, places=("road3", "road8", "road10"), return_home=True),
)


def test_four_robots_at_once_each_finish_as_their_own_plan_predicts() -> None:
    site = paper_site()
    predicted = {r.robot: site.plan(r) for r in FOUR}
    alone = {}
    for r in FOUR:  # each robot alone, on a fresh site: the reference run
        alone[r.robot] = paper_site().executive(r.robot).run(r, "solo")
    runner = site.runner()
    replies = [runner.start(r) for r in FOUR]
    assert all(rep.accepted for rep in replies), replies
    results = {r.robot: runner.wait(r.robot, 120) for r in FOUR}
    for r in FOUR:
        res, plan = results[r.robot], predicted[r.robot]
        assert res is not None and res.outcome is TaskOutcome.SUCCEEDED, res
        assert res.behaviors_done == plan.behaviors  # exactly the plan, in order
        assert res.replans == 0 and not res.failures
        last_move = [b for b in plan.behaviors if b[0].startswith(("goto", "move_floor"))][-1]
        assert res.place == last_move[3]
        assert res.planned_duration == pytest.approx(plan.duration)
        assert plan.duration * 0.95 <= res.sim_duration <= plan.duration * 2.0, (r.robot, res.sim_duration)
        solo = alone[r.robot]
        assert (res.sim_duration, res.place, res.behaviors_done) == (solo.sim_duration, solo.place,
                                                                     solo.behaviors_done)  # no interference
    own = {e.task_id.rsplit("-", 1)[0] for e in site.events}
    assert own == {r.robot for r in FOUR}
    for r in FOUR:  # each robot's events are its own, in order
        seqs = [e.seq for e in site.events if e.robot == r.robot]
        assert seqs == sorted(seqs) and seqs[0] == 1


def test_differential_rotates_in_place_then_drives() -> None:
    k = Kinematics(kind=DriveKind.DIFFERENTIAL, velocity=0.5, turn_rate=0.5)
    segs = plan_motion(k, Pose(x=0, y=0, yaw=0), 0, 10)
    assert [s.kind for s in segs] == ["rotate", "line"]
    assert sum(s.duration for s in segs) == pytest.approx(math.pi / 2 / 0.5 + 10 / 0.5)
    assert pose_at(segs, 1e9) == Pose(x=0, y=10, yaw=math.pi / 2)
    assert plan_motion(k, Pose(x=0, y=0, yaw=0), 10, 0, speed=0.25)[-1].duration == pytest.approx(40)  # nav max_speed


def test_tricycle_cannot_turn_in_place() -> None:
    k = Kinematics(kind=DriveKind.TRICYCLE, velocity=0.5, footprint=1.0)
    segs = plan_motion(k, Pose(x=0, y=0, yaw=0), 0, 10)
    assert [s.kind for s in segs] == ["arc", "line"] and "rotate" not in [s.kind for s in plan_spin(k, Pose(x=0, y=0))]
    arc = segs[0]
    assert arc.sweep == pytest.approx(math.pi / 2, abs=0.15)  # a left turn of about 90 degrees
    r = math.hypot(arc.start.x - arc.center[0], arc.start.y - arc.center[1])
    assert r == pytest.approx(k.min_radius)
    end = pose_at(segs, 1e9)
    assert (end.x, end.y) == pytest.approx((0, 10))
    straight = 10 / 0.5
    assert sum(s.duration for s in segs) > straight  # turning costs distance
    # a point behind it: it swings round on arcs, never in place
    back = plan_motion(k, Pose(x=0, y=0, yaw=0), -0.5, 0.2)
    assert all(s.kind in ("arc", "line") for s in back) and pose_at(back, 1e9).x == pytest.approx(-0.5)
    assert plan_spin(k, Pose(x=0, y=0))[0].duration == pytest.approx(2 * math.pi * 1.0 / 0.5, rel=1e-6)


def test_omnidirectional_strafes() -> None:
    k = Kinematics(kind=DriveKind.OMNIDIRECTIONAL, velocity=1.0)
    segs = plan_motion(k, Pose(x=0, y=0, yaw=0.3), 0, -5)
    assert [s.kind for s in segs] == ["line"] and pose_at(segs, 99).yaw == 0.3
    assert Kinematics.from_classes(("OmnidirectionalRobot",), 1.2, 1.2).kind is DriveKind.OMNIDIRECTIONAL
    assert Kinematics.from_classes(("TricycleRobot",), 0.27, 0.8).kind is DriveKind.TRICYCLE


def test_world_doors_hours_and_live_events() -> None:
    site = paper_site(start_hour=21.5)
    w = site.fleet.world
    assert w.door_state("automaticdoor121", 0.0) == "open"  # 21:30, inside 7-22
    assert w.door_state("automaticdoor121", 3600.0) == "closed"  # 22:30
    assert w.door_state("hingeddoor110", 0.0) == "closed" and w.door_state("hingeddoor111", 0.0) == "open"
    assert w.apply(WorldEvent(kind=WorldEventKind.DOOR_OPENED, subject="hingeddoor110", at=100.0)).applied
    assert (w.door_state("hingeddoor110", 99.0), w.door_state("hingeddoor110", 100.0)) == ("closed", "open")
    w.apply(WorldEvent(kind=WorldEventKind.PLACE_BLOCKED, subject="road3"))  # live: at once, for everyone
    assert w.blocked("road3", 0.0) and w.blocked("road3", 1e6)
    w.apply(WorldEvent(kind=WorldEventKind.PLACE_CLEARED, subject="road3"))
    assert not w.blocked("road3", 0.0)
    bad = w.apply(WorldEvent(kind=WorldEventKind.PLACE_BLOCKED, subject="nowhere"))
    assert not bad.applied and "nowhere is not a leaf place" in bad.reason
    assert not w.apply(WorldEvent(kind=WorldEventKind.ELEVATOR_COMM_LOST, subject="road3")).applied
    placed = site.fleet.world_event(WorldEvent(kind=WorldEventKind.ROBOT_PLACED, subject="kirobot1", place="room124"))
    assert placed.applied and site.fleet.drivers["kirobot1"].state().place == "room124"
    assert isinstance(site.fleet.drivers["kirobot1"], Driver)


def test_scenario_files(tmp_path: Path) -> None:
    sc = load_scenario("road3")
    assert sc.placements == {"nrlab04_1": "corridor32"} and sc.events[0].subject == "road3"
    assert sc.events[0].at == 200.0 and sc.events[0].kind is WorldEventKind.PLACE_BLOCKED
    for bad, msg in (({"sed": 1}, "unknown scenario key"), ({"events": [{"kind": "melt", "subject": "x"}]}, "melt"),
                     ({"events": [{"kind": "place_blocked"}]}, "needs a subject"),
                     ({"elevator_loss": 2}, "probability"), ({"events": [{"kind": "place_blocked", "subject": "a",
                                                                          "at": -1}]}, ">= 0")):
        with pytest.raises(ScenarioError, match=msg):
            parse_scenario(bad)
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"seed": 5, "events": [{"kind": "door_closed", "subject": "hingeddoor111", "at": 3}]}))
    assert load_scenario(f).seed == 5
    with pytest.raises(ScenarioError, match="no scenario file"):
        load_scenario(tmp_path / "missing.json")


def test_driver_registry() -> None:
    with pytest.raises(DriverUnavailable, match="unknown driver 'hoverboard'"):
        load_fleet("hoverboard")
    site = paper_site()
    fleet = load_fleet("sim", databases=[site.kc.ondemand("kirobot1")], seed=0)
    assert list(fleet.drivers) == ["kirobot1"]
