"""The reservation service: grants, explained waits in ticket order, polls, timeouts, lost robots,
and the single-robot places of the map."""

from __future__ import annotations

import pytest

from schemas.fleet import ReleaseRequest, ReserveRequest, ReserveStatus
from services.dispatcher.sharing import BadReservation, ResourceService
from services.domain.shared import segments, shared_places
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site

T = "https://w3id.org/tosmnav/tosm#"
SINGLE = f'<{T}crosswalk5> <{T}singleRobot> "true"^^<http://www.w3.org/2001/XMLSchema#boolean> .\n'


def _svc() -> tuple[ResourceService, list[float]]:
    t = [0.0]
    return ResourceService({"elevator1": "a car", "doorway101": "narrow", "doorway201": "narrow"},
                           clock=lambda: t[0]), t


def test_a_single_robot_place_is_read_from_the_map_and_shared() -> None:
    kc = KnowledgeCore(resolve_site("paper").turtle + SINGLE, site_name="paper+single")
    db = kc.ondemand("smartcookie1")
    assert [p.name for p in db.places if p.single_robot] == ["crosswalk5"]
    shared = shared_places([kc.ondemand(r) for r in kc.robots()])
    assert "single-robot" in shared["crosswalk5"]
    plain = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    assert "crosswalk5" not in shared_places([plain.ondemand(r) for r in plain.robots()])


def test_a_wrong_literal_for_single_robot_is_refused_by_the_shapes() -> None:
    from services.knowledge.validate import validate_site

    bad = resolve_site("paper").turtle + f'<{T}crosswalk5> <{T}singleRobot> "yes" .\n'
    findings = validate_site(bad)
    assert any("singleRobot" in str(f) for f in findings), findings


def test_a_stretch_ending_in_a_single_robot_place_goes_on_until_the_robot_leaves_it() -> None:
    plan = [("goto_place", "r", "road4", "crosswalk5"), ("check", "r", "crosswalk5"),
            ("goto_place", "r", "crosswalk5", "road5"), ("goto_place_through_doorway", "r", "road5", "x", "dw1"),
            ("goto_place", "r", "x", "y")]
    segs = segments(plan, {"crosswalk5", "dw1"})
    assert [(s.first, s.last, sorted(s.resources)) for s in segs] == [(0, 2, ["crosswalk5"]), (3, 3, ["dw1"])]
    assert segments(plan, set()) == []


def test_waits_are_explained_served_in_ticket_order_and_granted_on_release() -> None:
    svc, t = _svc()
    a, ev_a = svc.reserve(ReserveRequest(robot="a", resources=("elevator1", "doorway101", "corridor11"), expected=60))
    assert a.status is ReserveStatus.GRANTED and a.resources == ("doorway101", "elevator1")  # corridor11 not shared
    assert [e.status for e in ev_a] == [ReserveStatus.GRANTED]
    t[0] = 10.0
    b, ev_b = svc.reserve(ReserveRequest(robot="b", resources=("elevator1", "doorway201"), expected=60))
    c, _ = svc.reserve(ReserveRequest(robot="c", resources=("doorway201",), expected=5))
    assert b.status is ReserveStatus.WAITING and "elevator1 held by a since 0 s" in b.reason
    assert b.holders[0].robot == "a" and b.expected_wait == pytest.approx(50.0)
    assert ev_b[0].status is ReserveStatus.WAITING and ev_b[0].reason == b.reason
    # c wants a free doorway, but b asked first for it: c does not overtake b (fairness)
    assert c.status is ReserveStatus.WAITING and c.ahead == 1 and "1 request(s) ahead" in c.reason
    poll, _ = svc.reserve(ReserveRequest(robot="b", resources=("elevator1", "doorway201"), ticket=b.ticket))
    assert poll.status is ReserveStatus.WAITING and poll.ticket == b.ticket  # a poll, not a second ticket
    t[0] = 40.0
    rel, evs = svc.release(ReleaseRequest(robot="a"))
    assert rel.released == ("doorway101", "elevator1") and rel.granted == ("b",)
    granted = [e for e in evs if e.status is ReserveStatus.GRANTED and not e.released]
    assert [(e.robot, e.waited) for e in granted] == [("b", 30.0)]
    again, _ = svc.reserve(ReserveRequest(robot="b", resources=("elevator1", "doorway201"), ticket=b.ticket))
    assert again.status is ReserveStatus.GRANTED
    assert svc.stats.waited["elevator1"] == [0.0, 30.0] and svc.stats.unexplained == 0


def test_a_wait_past_its_timeout_is_withdrawn_with_why_and_a_lost_robot_gives_everything_back() -> None:
    svc, t = _svc()
    svc.reserve(ReserveRequest(robot="a", resources=("elevator1",), expected=60))
    b, _ = svc.reserve(ReserveRequest(robot="b", resources=("elevator1",), expected=60, timeout=30))
    t[0] = 31.0
    out = svc.expire()
    assert [(e.robot, e.status) for e in out] == [("b", ReserveStatus.TIMED_OUT)]
    assert "past its timeout" in out[0].reason and "elevator1 held by a" in out[0].reason
    poll, _ = svc.reserve(ReserveRequest(robot="b", resources=("elevator1",), ticket=b.ticket))
    assert poll.status is ReserveStatus.TIMED_OUT  # the poll learns how it ended
    c, _ = svc.reserve(ReserveRequest(robot="c", resources=("elevator1",), expected=60))
    evs = svc.robot_lost("a", "a left the bus")
    assert [(e.robot, e.status, e.released) for e in evs] == [("a", ReserveStatus.GRANTED, True),
                                                             ("c", ReserveStatus.GRANTED, False)]
    assert {r.name: r.holder for r in svc.resources().resources}["elevator1"] == "c"


def test_bad_requests_get_a_clear_error() -> None:
    svc, _ = _svc()
    with pytest.raises(BadReservation, match="finite"):
        svc.reserve(ReserveRequest(robot="a", resources=("elevator1",), expected=float("nan")))
    svc.reserve(ReserveRequest(robot="a", resources=("elevator1",)))
    with pytest.raises(BadReservation, match="still holds elevator1"):
        svc.reserve(ReserveRequest(robot="a", resources=("doorway101",)))
    nothing, _ = svc.reserve(ReserveRequest(robot="z", resources=("corridor11",)))
    assert nothing.status is ReserveStatus.GRANTED and not nothing.resources
