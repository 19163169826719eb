"""The campus run's pure parts: the reservation-overlap count, the task stream (each robot its own,
near its home), the site's copies and the memory read from /proc."""

from __future__ import annotations

import os

import pytest

from bench.campus_run import overlaps, reservation_breakdown
from bench.campus_site import campus_site
from bench.campus_tasks import Reach, local_stream, robot_reach, route_graph
from bench.procmem import tree_memory
from schemas import TaskKind
from schemas.fleet import ReservationEvent, ReserveStatus, SubmitRequest


def _ev(robot: str, at: float, res: str, released: bool = False,
        status: ReserveStatus = ReserveStatus.GRANTED) -> ReservationEvent:
    return ReservationEvent(robot=robot, ticket=1, status=status, at=at, resources=(res,), released=released)


def test_overlaps_counts_a_grant_while_another_robot_holds_the_place() -> None:
    ok = [_ev("a", 1, "lift"), _ev("a", 2, "lift", released=True), _ev("b", 3, "lift"),
          _ev("c", 3.5, "lift", status=ReserveStatus.WAITING), _ev("b", 4, "lift", released=True),
          _ev("c", 5, "lift"), _ev("d", 5, "door")]
    assert overlaps(ok) == 0
    bad = [_ev("a", 1, "lift"), _ev("b", 2, "lift"), _ev("a", 3, "lift", released=True)]
    assert overlaps(bad) == 1


def test_the_breakdown_says_where_robots_waited_and_how_long_places_were_held() -> None:
    waited = ReservationEvent(robot="b", ticket=2, status=ReserveStatus.GRANTED, at=40.0, resources=("lift",),
                              waited=30.0)
    events = [_ev("a", 0, "lift"), _ev("b", 10, "lift", status=ReserveStatus.WAITING),
              _ev("c", 12, "lift", status=ReserveStatus.TIMED_OUT), _ev("a", 40, "lift", released=True),
              waited, _ev("b", 100, "lift", released=True), _ev("d", 50, "door"), _ev("d", 52, "door", released=True)]
    out = reservation_breakdown(events)
    assert out["timeouts_by_place"] == {"lift": 1}
    assert out["grant_wait_s"] == {"p50": 0.0, "p90": 0.0, "max": 30.0, "n": 3}
    assert out["hold_s"] == {"p50": 40.0, "p90": 40.0, "max": 60.0, "n": 3}  # 2 (door), 40 (a), 60 (b)
    assert out["held_longest"] == {"lift": 100.0, "door": 2.0}
    assert reservation_breakdown([]) == {"timeouts_by_place": {}, "grant_wait_s": {}, "hold_s": {}, "held_longest": {}}


def _reach(n: int, places: int = 5, stuff: bool = True) -> dict[str, Reach]:
    return {f"r{i}": Reach(home=f"home{i}", costs={f"p{i}_{k}": 10.0 * (k + 1) for k in range(places)}, stuff=stuff)
            for i in range(n)}


def _places(task: SubmitRequest) -> set[str]:
    return {p for p in (task.goal, task.pickup, *task.places) if p is not None}


def test_each_robot_gets_its_own_stream_at_the_rate_near_its_home() -> None:
    near = _reach(20)
    a = local_stream(near, sim_s=36000, interval=600, seed=3)
    per = {r: [x for x in a if x.robot == r] for r in near}
    assert all(45 <= len(v) <= 80 for v in per.values())  # 60 each on average (Poisson: sd ~ 8)
    assert 1080 <= len(a) <= 1320  # 20 robots x 60
    assert [(x.at, x.robot) for x in a] == sorted((x.at, x.robot) for x in a) and all(0 < x.at < 36000 for x in a)
    assert len({x.task.id for x in a}) == len(a)
    for x in a:  # only places its robot reaches within the bound; never the robot named (the dispatcher chooses)
        assert _places(x.task) and _places(x.task) <= set(near[x.robot].costs), x
        assert x.task.robot == ""
    assert {x.task.task for x in a} == set(TaskKind)
    assert all(x.task.return_home for x in a if x.task.task is TaskKind.PATROL)
    assert all(x.task.pickup and x.task.pickup != x.task.goal and x.task.stuff for x in a if x.task.task is TaskKind.DELIVERY)


def test_the_stream_is_seeded_and_a_robot_keeps_its_stream_when_others_join() -> None:
    near = _reach(6)
    a = local_stream(near, sim_s=3600, interval=300, seed=3)
    assert a == local_stream(near, sim_s=3600, interval=300, seed=3)
    assert a != local_stream(near, sim_s=3600, interval=300, seed=4)
    more = local_stream(_reach(9), sim_s=3600, interval=300, seed=3)
    assert [x for x in more if x.robot == "r2"] == [x for x in a if x.robot == "r2"]


def test_robots_that_cannot_carry_the_stuff_get_no_delivery_and_one_place_means_no_tour() -> None:
    a = local_stream(_reach(5, stuff=False), sim_s=36000, interval=300)
    assert a and TaskKind.DELIVERY not in {x.task.task for x in a}
    one = local_stream(_reach(3, places=1), sim_s=36000, interval=300)
    assert {x.task.task for x in one} == {TaskKind.GUIDANCE, TaskKind.DELIVERY}
    assert all(x.task.goal == "home" + x.robot[1:] for x in one if x.task.task is TaskKind.DELIVERY)


def test_the_stream_refuses_bad_input_with_what_to_change() -> None:
    with pytest.raises(ValueError, match="interval"):
        local_stream(_reach(2), sim_s=3600, interval=0)
    with pytest.raises(ValueError, match="sim_s"):
        local_stream(_reach(2), sim_s=-1, interval=300)
    with pytest.raises(ValueError, match="at least one robot"):
        local_stream({}, sim_s=3600, interval=300)
    near = {**_reach(2), "stuck": Reach(home="cell", costs={})}
    with pytest.raises(ValueError, match=r"1 robot\(s\) reach no task place.*stuck.*raise the bound"):
        local_stream(near, sim_s=3600, interval=300)


def test_reach_is_the_planners_route_cost_within_the_bound() -> None:
    _turtle, fleet, kc = campus_site("paper", 8, seed=1)
    near = robot_reach(kc, fleet.robots, fleet.starts, fleet.copy_of, bound_s=120.0)
    assert set(near) == set(fleet.robots)
    for r, n in near.items():
        src = fleet.copy_of.get(r, r)
        g, prep = route_graph(kc, src, fleet.starts[r])
        dist, _ = g.dijkstra(fleet.starts[r])
        assert n.home == fleet.starts[r] and n.home not in n.costs and n.costs
        for p, c in n.costs.items():
            assert c <= 120.0 and abs(dist[p] - c) < 0.1 and p in prep.model.working
            assert not prep.model.places[p].single_robot and prep.model.is_node(p)
        # what it leaves out is beyond the bound, not a place to stop at, or not reached at all
        assert all(c > 120.0 or p == n.home or p not in prep.model.working or not prep.model.is_node(p)
                   or prep.model.places[p].single_robot or "Doorway" in prep.model.places[p].classes
                   for p, c in dist.items() if p not in n.costs)
    wider = robot_reach(kc, fleet.robots, fleet.starts, fleet.copy_of, bound_s=600.0)
    assert all(set(near[r].costs) <= set(wider[r].costs) for r in near)
    assert any(len(wider[r].costs) > len(near[r].costs) for r in near)
    with pytest.raises(ValueError, match="bound"):
        robot_reach(kc, fleet.robots, fleet.starts, fleet.copy_of, bound_s=0)


def test_copies_are_of_every_kind_and_start_apart() -> None:
    turtle, fleet, kc = campus_site("paper", 12, seed=1)
    assert len(fleet.robots) == 12 and len(set(fleet.robots)) == 12
    assert len(set(fleet.kinds.values())) >= 3  # mixed kinds
    copies = [r for r in fleet.robots if "_c" in r]
    assert len({fleet.starts[r] for r in copies}) == len(copies)  # none twice (the paper site has room)
    for r in copies:
        assert f"tosm#{r}> <https://w3id.org/tosmnav/tosm#isLocatedAt> <https://w3id.org/tosmnav/tosm#{fleet.starts[r]}>" \
            in turtle
    assert fleet.copy_of == {r: r.rsplit("_c", 1)[0] for r in copies}
    for r in copies:  # each copy can leave its start: the planner's graph has a move out of it
        assert route_graph(kc, fleet.copy_of[r], fleet.starts[r])[0].adj.get(fleet.starts[r])


def test_memory_of_this_process() -> None:
    m = tree_memory(os.getpid())
    assert m["peak_mb"] >= m["rss_mb"] > 0
    assert tree_memory(2**22 + 12345) == {"peak_mb": 0.0, "rss_mb": 0.0}  # no such process
