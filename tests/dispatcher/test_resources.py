"""Shared resources of the paper site and the chains plans pass, reserved through the table."""

from __future__ import annotations

from schemas import PlanRequest, TaskKind
from services.dispatcher.reservations import ReservationTable
from services.dispatcher.resources import chains, shared_resources
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.core import PlannerCore


def test_two_robots_crossing_floors_share_the_freight_elevator() -> None:
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    dbs = [kc.ondemand(r) for r in kc.robots()]
    res = shared_resources(dbs)
    assert "elevator1" in res and "elevator2" in res and "car" in res["elevator2"]
    # the widest two footprints are 1.2 m and 0.9 m: a 1.0 m doorway is shared, a 2.5 m one would not be
    assert "narrower than two robots (2.1 m)" in res["doorway302"]
    narrow = {p.name for db in dbs for p in db.places if "Doorway" in p.classes and (p.entrance_size or 9) < 2.1}
    assert narrow and narrow <= set(res)
    assert not {p.name for db in dbs for p in db.places if (p.entrance_size or 0) >= 2.1} & set(res)
    planner = PlannerCore(ondemand=kc.ondemand)
    up = planner.plan(PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="room311", start="corridor11"))
    down = planner.plan(PlanRequest(robot="nrlab02_1", task=TaskKind.GUIDANCE, goal="corridor11", start="room311"))
    c_up, c_down = chains(up, res), chains(down, res)
    lift = [c for _i, c in c_up if "elevator2" in c]
    assert lift and all(len(c) == 3 for c in lift)  # the car and its doorways on both floors, as one chain
    assert any("elevator2" in c for _i, c in c_down)
    assert all(up.behaviors[i][0] in ("goto_place_through_doorway", "move_floor_using_elevator") for i, _ in c_up)
    # reserved in time: the second robot waits for the car, and is told by whom and for how long
    t = [0.0]
    table = ReservationTable(clock=lambda: t[0])
    first = table.request("kirobot1", lift[0], expected=60.0, timeout=300.0)
    other = next(c for _i, c in c_down if "elevator2" in c)
    wait, why = table.expected_wait(other)
    second = table.request("nrlab02_1", other, expected=60.0, timeout=300.0)
    assert first.granted_at == 0.0 and second.granted_at is None
    assert wait == 60.0 and "elevator2 held by kirobot1" in why and "elevator2 held by kirobot1" in second.reason
    t[0] = 55.0
    assert [g.robot for g in table.release("kirobot1")] == ["nrlab02_1"]
