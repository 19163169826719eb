"""Which map changes make the dispatcher ask the site's places and the robots' geometries again:
a robot reporting where it is, a door opening or closing and objects coming, moving and going do
not change them (checked on the real knowledge core), every other change, or one without its list
of changes, may."""

from __future__ import annotations

from schemas.messages import ChangeKind, DoorState, MapChange, MapChanged, MapUpdate
from services.dispatcher.bounds import Geometry, geometry_of
from services.dispatcher.site import PLACES_QUERY, changes_places, place_kinds
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site


def _apply(kc: KnowledgeCore, *changes: MapChange) -> MapChanged:
    _ack, event = kc.apply_once(MapUpdate(changes=changes, source="test", request_id=f"r{kc.revision}"))
    assert event is not None
    return event


def test_robots_moving_leave_places_and_geometries_as_they_were() -> None:
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    robots = kc.robots()
    before = (place_kinds(kc.query(PLACES_QUERY).body), {r: geometry_of(kc.ondemand(r)) for r in robots})
    event = _apply(kc, MapChange(kind=ChangeKind.ROBOT_LOCATED, subject=robots[0], place="corridor12"),
                   MapChange(kind=ChangeKind.ROBOT_LOCATED, subject=robots[1], place="corridor11"))
    assert not changes_places(event)
    after = (place_kinds(kc.query(PLACES_QUERY).body), {r: geometry_of(kc.ondemand(r)) for r in robots})
    assert after == before


def _whole(geo: Geometry) -> tuple[object, ...]:
    return (geo, dict(geo.graph), dict(geo.barred), dict(geo.barred_links), geo.graph_key)


def test_doors_opening_and_closing_leave_places_and_geometries_as_they_were() -> None:
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    robots = kc.robots()
    before = (place_kinds(kc.query(PLACES_QUERY).body), {r: _whole(geometry_of(kc.ondemand(r))) for r in robots})
    for state in (DoorState.CLOSED, DoorState.OPEN, DoorState.CLOSED):
        event = _apply(kc, MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor114", state=state,
                                     confidence=1.0))
        assert not changes_places(event)
        after = (place_kinds(kc.query(PLACES_QUERY).body), {r: _whole(geometry_of(kc.ondemand(r))) for r in robots})
        assert after == before


def test_objects_coming_moving_and_going_leave_places_and_geometries_as_they_were() -> None:
    """Perception's stream (a box, and a door taken away and its record's neighbours with it)."""
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    robots = kc.robots()
    before = (place_kinds(kc.query(PLACES_QUERY).body), {r: _whole(geometry_of(kc.ondemand(r))) for r in robots})
    for ch in (MapChange(kind=ChangeKind.OBJECT_ADDED, subject="crate1", object_class="Box", place="corridor11",
                         x=1.0, y=1.0),
               MapChange(kind=ChangeKind.OBJECT_MOVED, subject="crate1", place="corridor12", x=2.0, y=1.0),
               MapChange(kind=ChangeKind.OBJECT_REIDENTIFIED, subject="crate1", new_name="crate2"),
               MapChange(kind=ChangeKind.OBJECT_REMOVED, subject="crate2"),
               MapChange(kind=ChangeKind.OBJECT_REMOVED, subject="automaticdoor121")):
        event = _apply(kc, ch)
        assert not changes_places(event), ch.kind
        after = (place_kinds(kc.query(PLACES_QUERY).body), {r: _whole(geometry_of(kc.ondemand(r))) for r in robots})
        assert after == before, ch.kind


def test_any_other_change_or_an_unlisted_one_makes_them_stale() -> None:
    kc = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    robot = kc.robots()[0]
    blocked = _apply(kc, MapChange(kind=ChangeKind.ROBOT_LOCATED, subject=robot, place="corridor12"),
                     MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor11"))
    assert changes_places(blocked)
    door_and_block = _apply(kc, MapChange(kind=ChangeKind.DOOR_STATE, subject="automaticdoor114",
                                          state=DoorState.CLOSED, confidence=1.0),
                            MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="corridor12"))
    assert changes_places(door_and_block)
    assert changes_places(MapChanged(revision=3, changes=()))  # a SPARQL update: anything may have changed
