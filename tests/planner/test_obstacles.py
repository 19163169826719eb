"""The planner's refusals carry their obstacles as values (`PlanReply.obstacles`): the kind and the
places and objects named, in the order the reason names them, on the paper site, checked against
what the map says (not against the reason's words)."""

from __future__ import annotations

from functools import cache

from schemas import ObstacleKind, PlanObstacle, PlanReply, PlanRequest, PlanStatus, TaskKind
from services.domain.replan import Failure, FailureKind, apply_failure
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.core import PlannerCore
from services.planner.tasks import region_nodes

K = ObstacleKind


@cache
def _kc() -> KnowledgeCore:
    return KnowledgeCore(resolve_site("paper").turtle, site_name="paper")


def _plan(lookup: bool = True, **kw: object) -> PlanReply:
    kc = _kc()
    return PlannerCore(ondemand=kc.ondemand, lookup=kc.describe if lookup else None).plan(PlanRequest(**kw))  # type: ignore[arg-type]


def _first(rep: PlanReply) -> PlanObstacle:
    assert rep.obstacles, (rep.status, rep.reason)
    return rep.obstacles[0]


def test_a_place_outside_the_area_or_not_in_the_map() -> None:
    rep = _plan(robot="smartcookie1", task=TaskKind.GUIDANCE, goal="room311")
    assert rep.status is PlanStatus.REFUSED and _first(rep) == PlanObstacle(kind=K.AREA, places=("room311",))
    rep = _plan(robot="smartcookie1", task=TaskKind.GUIDANCE, goal="room999")
    assert _first(rep) == PlanObstacle(kind=K.UNKNOWN_PLACE, places=("room999",))
    # without the whole map's names, the planner cannot tell: unknown to the robot (the dispatcher refines it)
    rep = _plan(lookup=False, robot="smartcookie1", task=TaskKind.GUIDANCE, goal="room311")
    assert _first(rep) == PlanObstacle(kind=K.UNKNOWN_PLACE, places=("room311",))


def test_stuff_out_of_reach_a_malformed_task_and_a_robot() -> None:
    rep = _plan(robot="smartcookie1", task=TaskKind.DELIVERY, goal="road8", stuff="stuff1")
    assert _first(rep) == PlanObstacle(kind=K.STUFF, objects=("stuff1",))
    rep = _plan(robot="nrlab04_1", task=TaskKind.SURVEILLANCE, places=("room311", "room311"))
    assert _first(rep) == PlanObstacle(kind=K.TASK, places=("room311",))
    rep = _plan(robot="nobody", task=TaskKind.GUIDANCE, goal="room311")
    assert rep.status is PlanStatus.REFUSED and _first(rep).kind is K.ROBOT


def test_restrictions_on_the_way_name_their_places_and_doors() -> None:
    kc = _kc()
    rep = _plan(robot="nrlab02_1", task=TaskKind.GUIDANCE, goal="room215")
    o = _first(rep)
    db = kc.ondemand("nrlab02_1")
    places = {p.name: p for p in db.places}
    assert o.kind is K.WIDTH and db.footprint is not None
    (p,) = o.places
    size = places[p].entrance_size
    assert size is not None and size < db.footprint
    rep = _plan(robot="kirobot1", task=TaskKind.GUIDANCE, goal="room123")
    doors = [x for x in rep.obstacles if x.kind is K.DOOR]
    assert doors, rep.reason
    objects = {o.name: o for o in kc.ondemand("kirobot1").objects}
    for d in doors:
        (doorway,) = d.places
        assert d.objects and all(objects[n].inside == doorway and objects[n].state == "closed" for n in d.objects)
    # at night the way out of building1 is closed by hours too: every kind the reason lists is there
    rep = _plan(robot="nrlab04_1", task=TaskKind.GUIDANCE, start="corridor17", goal="sidewalk1", assigned_at=23.5)
    assert rep.status is PlanStatus.UNSOLVABLE
    assert {K.HOURS, K.DOOR, K.ELEVATOR} <= {o.kind for o in rep.obstacles}, rep.reason
    for o in rep.obstacles:
        assert all(n in rep.reason for n in (*o.places, *o.objects)), (o, rep.reason)


def test_what_a_robot_met_on_a_re_plan_keeps_its_kind() -> None:
    kc = _kc()
    req = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, start="corridor32", goal="corridor11")
    planner = PlannerCore(ondemand=kc.ondemand, lookup=kc.describe)

    def replan(f: Failure, at: str) -> PlanReply:
        return planner.plan(apply_failure(kc.ondemand("kirobot1"), req, at, f, region_nodes=region_nodes))

    rep = replan(Failure(kind=FailureKind.ELEVATOR_UNAVAILABLE, subject="elevator2"), "corridor35")
    assert PlanObstacle(kind=K.ELEVATOR, places=("elevator2",)) in rep.obstacles, rep.reason
    rep = replan(Failure(kind=FailureKind.BLOCKED, subject="corridor35"), "corridor31")
    assert PlanObstacle(kind=K.BLOCKED, places=("corridor35",)) in rep.obstacles, rep.reason
    rep = replan(Failure(kind=FailureKind.BLOCKED, subject="corridor35"), "corridor39")
    assert PlanObstacle(kind=K.CUT, places=("corridor35", "corridor39")) in rep.obstacles, rep.reason


def test_a_plan_has_no_obstacles() -> None:
    rep = _plan(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal="corridor21")
    assert rep.status is PlanStatus.SOLVED_OPTIMAL and rep.obstacles == ()
