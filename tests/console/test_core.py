"""The console's pure parts: access and roles, request parsing, error statuses, content
negotiation and TSV (checked with rdflib's parser), the live state (which intent is a robot's
plan, where the map has a robot), the fan-out, and the form's lists from real databases."""

from __future__ import annotations

import io
import json

import pytest
from rdflib.query import Result

from schemas import (
    BehaviorSequence,
    ChangeKind,
    ErrorCode,
    MapChange,
    MapChanged,
    PlanStatus,
    TaskKind,
    TosmError,
)
from schemas.fleet import FleetEvent, FleetTaskState
from schemas.robot import EventStatus, RobotState, TaskEvent, TaskEventKind
from services.console.core import (
    HTTP_STATUS,
    Access,
    NoToken,
    Role,
    parse_auth,
    plan_from_json,
    submit_from_json,
)
from services.console.live import MAX_TASKS, Hub, LiveState
from services.console.sitemap import options
from services.console.sparql import json_to_tsv, negotiate

TOKEN = "t0ken-of-sixteen-chars"


def test_every_error_code_has_a_4xx_or_5xx() -> None:
    assert set(HTTP_STATUS) == set(ErrorCode)
    assert all(400 <= s < 600 for s in HTTP_STATUS.values())
    assert HTTP_STATUS[ErrorCode.UNKNOWN_ROBOT] == 404 and HTTP_STATUS[ErrorCode.UNAVAILABLE] == 503


def test_roles_from_tokens() -> None:
    tokens = parse_auth([TOKEN, f"reader:{TOKEN}-r", f"operator:{TOKEN}-o"])
    assert tokens == {TOKEN: Role.ADMIN, f"{TOKEN}-r": Role.READER, f"{TOKEN}-o": Role.OPERATOR}
    a = Access(tokens)
    assert a.role(f"Bearer {TOKEN}-r") is Role.READER and a.role(f"bearer {TOKEN}") is Role.ADMIN
    assert a.role(None) is None and a.role(f"Basic {TOKEN}") is None and a.role("Bearer wrong") is None
    assert a.check(f"Bearer {TOKEN}-r", Role.READER) is None
    assert isinstance(a.check(None, Role.READER), NoToken) and isinstance(a.check("Bearer nope", Role.READER), NoToken)
    denied = a.check(f"Bearer {TOKEN}-r", Role.OPERATOR)
    assert denied is not None and denied.code is ErrorCode.FORBIDDEN and "operator" in denied.message
    assert Access().role(None) is Role.ADMIN  # no tokens: open, as a bus without ACL
    with pytest.raises(TosmError, match="role must be"):
        parse_auth([f"boss:{TOKEN}"])
    with pytest.raises(TosmError, match="16 characters"):
        parse_auth(["reader:short"])


def test_task_bodies_become_messages_or_clear_errors() -> None:
    t = submit_from_json({"task": "surveillance", "places": "room110,room111", "robot": ""})
    assert t.task is TaskKind.SURVEILLANCE and t.places == ("room110", "room111") and t.robot == ""
    assert submit_from_json({"task": "guidance", "goal": "corridor11", "pickup": None}).pickup is None
    for bad, words in (({"task": "guidance", "goal": 3}, "goal"), ({"task": "walk"}, "walk"),
                       ({"task": "guidance", "goal": "a b"}, "goal"), ({"goal": "corridor11"}, "task"),
                       ({"task": "guidance", "places": ["ok", "no\u0000"]}, r"places\[1\]"),
                       ({"task": "guidance", "backend": "x"}, "backend")):
        with pytest.raises(TosmError, match=words):
            submit_from_json(bad)
    with pytest.raises(TosmError, match="robot"):
        plan_from_json({"task": "guidance", "goal": "corridor11"})
    with pytest.raises(TosmError, match="backend"):
        plan_from_json({"task": "guidance", "robot": "kirobot1", "backend": "../x"})
    assert plan_from_json({"task": "guidance", "robot": "kirobot1", "goal": "corridor11"}).robot == "kirobot1"


def test_content_negotiation() -> None:
    assert negotiate(None).solutions == "json" and negotiate("*/*").graph == "ntriples"
    n = negotiate("text/csv;q=0.5, application/sparql-results+xml;q=0.9, text/turtle")
    assert (n.solutions, n.graph, n.selector) == ("xml", "turtle", "xml-turtle")
    assert negotiate("text/tab-separated-values").selector == ""  # TSV is made here, from JSON
    assert negotiate("text/html", "csv").solutions == "csv"
    assert negotiate(None, "text/tab-separated-values").solutions == "tsv"
    assert negotiate("text/csv", "whatever").solutions == "csv"  # an unknown format: Accept decides
    assert negotiate("text/csv;q=0, application/json").solutions == "json"
    with pytest.raises(TosmError, match="media types"):
        negotiate("image/png")


def test_tsv_parses_back_with_rdflib() -> None:
    doc = {"head": {"vars": ["s", "o", "n"]}, "results": {"bindings": [
        {"s": {"type": "uri", "value": "https://w3id.org/tosmnav/tosm#corridor11"},
         "o": {"type": "literal", "value": 'tab\there "quoted"\nline', "xml:lang": "en"}},
        {"s": {"type": "bnode", "value": "b0"}, "o": {"type": "literal", "value": "2.5",
                                                      "datatype": "http://www.w3.org/2001/XMLSchema#decimal"},
         "n": {"type": "literal", "value": "plain"}}]}}
    tsv = json_to_tsv(json.dumps(doc).encode())
    assert tsv is not None and tsv.splitlines()[0] == b"?s\t?o\t?n"
    rows = list(Result.parse(io.BytesIO(tsv), format="tsv"))
    assert str(rows[0][0]).endswith("#corridor11") and str(rows[0][1]) == 'tab\there "quoted"\nline'  # type: ignore[index]
    assert rows[0][1].language == "en" and rows[0][2] is None  # type: ignore[index,union-attr]
    assert float(rows[1][1]) == 2.5 and str(rows[1][2]) == "plain"  # type: ignore[index,arg-type]
    assert json_to_tsv(b'{"head": {}, "boolean": true}') is None


def _state(robot: str, place: str) -> RobotState:
    return RobotState(robot=robot, x=1.0, y=2.0, z=0.0, yaw=0.5, place=place)


def _intent(robot: str, goal: str) -> BehaviorSequence:
    return BehaviorSequence(robot=robot, revision=1, status=PlanStatus.SOLVED_OPTIMAL,
                            behaviors=(("goto_place", robot, "corridor11", goal),))


def _ev(robot: str, kind: TaskEventKind, **kw: object) -> TaskEvent:
    return TaskEvent(robot=robot, task_id="t-1", seq=0, kind=kind, **kw)  # type: ignore[arg-type]


def test_the_plan_is_the_intent_of_the_robots_task_not_of_a_cost_estimate() -> None:
    live = LiveState()
    assert live.apply(_intent("r1", "corridor99")) == []  # a dry run (the dispatcher's estimate): not shown
    live.apply(_intent("r1", "corridor13"))
    out = live.apply(_ev("r1", TaskEventKind.PLANNED, status=EventStatus.SOLVED_OPTIMAL))
    assert [e["type"] for e in out] == ["task_event", "plan"]
    assert live.robot("r1")["plan"]["places"] == ["corridor11", "corridor13"]
    live.apply(_intent("r1", "corridor77"))  # an estimate while it executes: the plan stays
    assert live.robot("r1")["plan"]["places"][-1] == "corridor13"
    live.apply(_ev("r1", TaskEventKind.BEHAVIOR_STARTED, behavior_index=0, behavior=("goto_place", "r1")))
    assert live.robot("r1")["behavior"]["index"] == 0
    assert live.progress("r1", "t-1") == {"behavior": 1, "of": 1} and live.progress("r1", "t-9") is None
    done = live.apply(_ev("r1", TaskEventKind.FINISHED, final=True, status=EventStatus.SUCCEEDED))
    assert done[-1] == {"type": "plan", "data": {"robot": "r1", "plan": None}}
    assert live.robot("r1")["plan"] is None and live.robot("r1")["behavior"] is None
    # the intent came late: the first one after the planned event is the plan
    live.apply(_ev("r2", TaskEventKind.PLANNED, status=EventStatus.SOLVED_OPTIMAL))
    assert live.apply(_intent("r2", "room110"))[0]["type"] == "plan"
    assert live.robot("r2")["plan"]["places"][-1] == "room110"


def test_where_the_map_has_a_robot_wins_over_its_stale_state() -> None:
    live = LiveState()
    live.apply(_state("r1", "corridor11"))
    out = live.apply(MapChanged(revision=5, changes=(MapChange(kind=ChangeKind.ROBOT_LOCATED, subject="r1",
                                                               place="corridor14"),)))
    assert [e["type"] for e in out] == ["map_changed", "robot_state"]
    assert live.robot("r1")["state"]["place"] == "corridor14" and live.revision == 5
    assert live.apply(MapChanged(revision=6, changes=(MapChange(kind=ChangeKind.ROBOT_LOCATED, subject="r1",
                                                                place="corridor14"),)))[1:] == []


def test_replans_are_kept_with_their_reasons_and_bounded() -> None:
    live = LiveState()
    live.apply(_ev("r1", TaskEventKind.FAILURE, reason="road3 is blocked", subject="road3", round=0))
    live.apply(_ev("r1", TaskEventKind.PLANNED, round=1, status=EventStatus.SOLVED_OPTIMAL, reason=""))
    assert [r["kind"] for r in live.task_replans("t-1")] == ["failure", "planned"]
    assert live.task_replans("t-1")[0]["reason"] == "road3 is blocked"
    for i in range(MAX_TASKS + 10):
        live.apply(TaskEvent(robot="r1", task_id=f"x{i}", seq=0, kind=TaskEventKind.REPLANNING))
    assert len(live.replans) == MAX_TASKS and live.task_replans("t-1") == []


def test_hub_fans_out_and_ends_streams() -> None:
    hub = Hub()
    a: list[object] = []
    b: list[object] = []
    sa, _sb = hub.subscribe(a.append), hub.subscribe(b.append)
    ev = {"type": "fleet_event", "data": {}}
    hub.publish(ev)
    hub.unsubscribe(sa)
    hub.publish(ev)
    assert a == [ev] and b == [ev, ev] and hub.subscribers == 1
    hub.close()
    assert b[-1] is None and hub.subscribers == 0
    assert FleetEvent(task_id="t", seq=0, state=FleetTaskState.QUEUED, at=0.0)  # the type the hub carries


def test_the_form_lists_follow_each_robots_database() -> None:
    from services.knowledge.core import KnowledgeCore
    from services.knowledge.sites import resolve_site

    core = KnowledgeCore(resolve_site("paper").turtle, site_name="paper")
    dbs = {r: core.ondemand(r) for r in core.robots()}
    indoor, outdoor, anyone = options(dbs, "kirobot1"), options(dbs, "smartcookie1"), options(dbs)
    assert "corridor32" in indoor["goals"] and "corridor32" not in outdoor["goals"]
    assert "sidewalk1" in outdoor["goals"] and "outdoor1" in outdoor["regions"] and "outdoor1" not in indoor["regions"]
    assert set(indoor["goals"]) | set(outdoor["goals"]) <= set(anyone["goals"])
    assert "stuff1" in indoor["stuff"] and "stuff1" not in outdoor["stuff"]
    assert not any(g.startswith(("doorway", "elevator")) for g in anyone["goals"])
