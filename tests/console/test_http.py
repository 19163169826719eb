"""The console's HTTP endpoints against a real site: SPARQLWrapper and the W3C result formats
(parsed by rdflib's own parsers), tasks from submission to `succeeded` over the event stream,
plans, robots, places, the bus's error codes as HTTP statuses, roles, and bad requests of every
kind answered with a 4xx and a reason while the map stays as it was."""

from __future__ import annotations

import io
import json
from typing import Any

import httpx
import pytest
import rdflib
from rdflib.query import Result
from SPARQLWrapper import CSV, JSON, TSV, TURTLE, XML, SPARQLWrapper

from tests.console.conftest import Site

ROBOTS_Q = ("PREFIX tosm: <https://w3id.org/tosmnav/tosm#> SELECT ?robot ?place WHERE { ?robot tosm:isLocatedAt ?place . "
            "?robot a tosm:Robot } ORDER BY ?robot")
ROBOTS = {"kirobot1", "nrlab02_1", "nrlab04_1", "smartcookie1"}


def _local(term: Any) -> str:
    return str(term).rsplit("#", 1)[-1]


def test_sparqlwrapper_json_xml_csv_tsv_conform_to_the_w3c_formats(site: Site) -> None:
    sw = SPARQLWrapper(site.url + "/sparql")
    sw.setQuery(ROBOTS_Q)
    sw.setReturnFormat(JSON)
    doc = sw.queryAndConvert()
    assert isinstance(doc, dict)
    assert {_local(b["robot"]["value"]) for b in doc["results"]["bindings"]} == ROBOTS
    for fmt, parser in ((JSON, "json"), (XML, "xml"), (CSV, "csv"), (TSV, "tsv")):
        sw.setReturnFormat(fmt)
        raw = sw.query().response.read()
        rows = Result.parse(io.BytesIO(raw), format=parser)
        assert rows.vars is not None and [str(v) for v in rows.vars] == ["robot", "place"], (fmt, raw[:200])
        assert {_local(r[0]) for r in rows} == ROBOTS, (fmt, raw[:300])  # type: ignore[index]


def test_construct_as_turtle_and_ntriples_and_ask(site: Site) -> None:
    sw = SPARQLWrapper(site.url + "/sparql")
    sw.setQuery("PREFIX tosm: <https://w3id.org/tosmnav/tosm#> CONSTRUCT { ?r tosm:isLocatedAt ?p } "
                "WHERE { ?r tosm:isLocatedAt ?p . ?r a tosm:Robot }")
    sw.setReturnFormat(TURTLE)
    res = sw.query()
    assert res.response.headers["Content-Type"].startswith("text/turtle")
    g = rdflib.Graph().parse(data=res.response.read().decode(), format="turtle")
    assert {_local(s) for s in g.subjects()} == ROBOTS
    r = httpx.get(site.url + "/sparql", params={"query": "ASK { ?s ?p ?o }"},
                  headers={"Accept": "application/sparql-results+xml"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/sparql-results+xml")
    assert Result.parse(io.BytesIO(r.content), format="xml").askAnswer is True
    nt = httpx.post(site.url + "/sparql", content=b"CONSTRUCT { ?s ?p ?o } WHERE { ?s ?p ?o } LIMIT 5",
                    headers={"Content-Type": "application/sparql-query", "Accept": "application/n-triples"})
    assert nt.status_code == 200 and len(rdflib.Graph().parse(data=nt.text, format="nt")) == 5


def test_curl_style_form_post_and_bad_sparql(site: Site) -> None:
    r = httpx.post(site.url + "/sparql", data={"query": ROBOTS_Q}, headers={"Accept": "text/csv"})
    assert r.status_code == 200 and r.text.splitlines()[0] == "robot,place"
    bad = httpx.get(site.url + "/sparql", params={"query": "SELEC nothing"})
    assert bad.status_code == 400 and bad.json()["code"] == "invalid_sparql"
    sneaky = httpx.get(site.url + "/sparql", params={"query": "DROP ALL"})
    assert sneaky.status_code == 400 and "sparql-update" in sneaky.json()["message"]
    by_get = httpx.get(site.url + "/sparql", params={"update": "DROP ALL"})
    assert by_get.status_code == 400 and "POST" in by_get.json()["message"]
    odd = httpx.get(site.url + "/sparql", params={"query": ROBOTS_Q}, headers={"Accept": "image/png"})
    assert odd.status_code == 400 and "media types" in odd.json()["message"]


def _auth(tok: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {tok}"}


def test_roles_as_on_the_bus(site: Site) -> None:
    u, t = site.auth_url, site.tokens
    none = httpx.get(u + "/api/robots")
    assert none.status_code == 401 and none.json()["code"] == "forbidden"
    assert httpx.get(u + "/api/robots", headers=_auth("x" * 24)).status_code == 401
    assert httpx.get(u + "/", headers={}).status_code == 200  # the page itself holds no data
    assert httpx.get(u + "/api/robots", headers=_auth(t["reader"])).status_code == 200
    task = {"task": "guidance", "robot": "kirobot1", "goal": "corridor11"}
    denied = httpx.post(u + "/api/tasks", json=task, headers=_auth(t["reader"]))
    assert denied.status_code == 403 and "operator" in denied.json()["message"]
    plan = httpx.post(u + "/api/plan", json={**task, "goal": "corridor32"}, headers=_auth(t["reader"]), timeout=60)
    assert plan.status_code == 200 and plan.json()["status"] == "solved_optimal"
    insert = "INSERT DATA { <urn:test:console> <urn:test:says> \"hello\" }"
    for role in ("reader", "operator"):
        r = httpx.post(u + "/sparql", data={"update": insert}, headers=_auth(t[role]))
        assert r.status_code == 403 and "admin" in r.json()["message"], role
    ok = httpx.post(u + "/sparql", content=insert.encode(), headers={**_auth(t["admin"]),
                                                                      "Content-Type": "application/sparql-update"})
    assert ok.status_code == 200 and ok.json()["applied"] >= 1, ok.text
    ask = httpx.get(u + "/sparql", params={"query": "ASK { <urn:test:console> <urn:test:says> \"hello\" }"},
                    headers=_auth(t["reader"]))
    assert ask.json()["boolean"] is True
    gone = httpx.post(u + "/sparql", data={"update": insert.replace("INSERT", "DELETE")}, headers=_auth(t["admin"]))
    assert gone.status_code == 200, gone.text


def test_other_hosts_and_origins_are_refused(site: Site) -> None:
    rebinding = httpx.get(site.url + "/api/robots", headers={"Host": "evil.example:80"})
    assert rebinding.status_code == 403 and "loopback" in rebinding.json()["message"]
    cross = httpx.post(site.url + "/api/tasks", json={"task": "guidance", "goal": "corridor11"},
                       headers={"Origin": "http://evil.example"})
    assert cross.status_code == 403 and "evil.example" in cross.json()["message"]


def _revision(site: Site) -> int:
    return int(httpx.get(site.url + "/api/map", timeout=60).json()["revision"])


@pytest.mark.parametrize("body, status, code, words", [
    (b"{not json", 400, "decode_error", "not JSON"),
    (b"[1, 2]", 400, "bad_request", "JSON object"),
    (json.dumps({"task": 5}).encode(), 400, None, "task"),
    (json.dumps({"task": "fly", "goal": "corridor11"}).encode(), 400, None, "fly"),
    (json.dumps({"task": "guidance", "goal": ["corridor11"]}).encode(), 400, None, "goal"),
    (json.dumps({"task": "guidance", "goal": "corridor11", "colour": "red"}).encode(), 400, "bad_request", "colour"),
    (json.dumps({"task": "guidance", "goal": "corridor11> } ; DROP ALL ; #"}).encode(), 400, "bad_request", "goal"),
    (json.dumps({"task": "guidance", "robot": "kirobot1/../x", "goal": "corridor11"}).encode(), 400, "bad_request", "robot"),
    (json.dumps({"task": "surveillance", "places": ["room1\nX"]}).encode(), 400, "bad_request", "places[0]"),
    (json.dumps({"task": "guidance", "goal": "corridor11", "priority": "high"}).encode(), 400, None, "priority"),
    (json.dumps({"task": "guidance", "goal": "corridor11", "id": "a b"}).encode(), 400, "bad_request", "id"),
    (b"x" * (2 << 20), 413, "too_large", "bytes"),
    (b"[" * 200_000 + b"]" * 200_000, 400, "decode_error", "nests"),
    (json.dumps({"task": "guidance", "goal": "corridor11", "deadline": "tomorrow"}).encode(), 400, None, "deadline"),
])
def test_bad_task_bodies_get_a_4xx_with_a_reason(site: Site, body: bytes, status: int, code: str | None,
                                                 words: str) -> None:
    before = _revision(site)
    r = httpx.post(site.url + "/api/tasks", content=body, headers={"Content-Type": "application/json"}, timeout=60)
    assert r.status_code == status, r.text
    err = r.json()
    assert set(err) == {"code", "message"} and words in err["message"], err
    if code is not None:
        assert err["code"] == code
    assert _revision(site) == before


def test_bad_queries_of_the_other_endpoints(site: Site) -> None:
    u = site.url
    before = _revision(site)
    unknown = httpx.get(u + "/api/places", params={"robot": "nobody"})
    assert unknown.status_code == 404 and unknown.json()["code"] == "unknown_robot"
    assert httpx.get(u + "/api/places", params={"robot": "a'}"}).status_code == 400
    assert httpx.get(u + "/api/tasks", params={"state": "dreaming"}).status_code == 400
    assert httpx.get(u + "/api/tasks/no-such-task").status_code == 404
    assert httpx.delete(u + "/api/tasks/no-such-task").status_code == 404
    assert httpx.get(u + "/api/tasks/" + "x%20y").status_code == 400
    plan = httpx.post(u + "/api/plan", json={"task": "guidance", "goal": "corridor11"})
    assert plan.status_code == 400 and "robot" in plan.json()["message"]
    ghost = httpx.post(u + "/api/plan", json={"task": "guidance", "robot": "ghost1", "goal": "corridor11"}, timeout=60)
    assert ghost.status_code == 404 and ghost.json()["code"] == "unknown_robot", ghost.text
    assert httpx.get(u + "/api/nothing").json()["code"] == "not_found"
    assert httpx.put(u + "/api/tasks").status_code == 405
    huge = httpx.post(u + "/sparql", content=b"#" * (9 << 20), headers={"Content-Type": "application/sparql-query"})
    assert huge.status_code == 413
    notutf8 = httpx.post(u + "/sparql", content=b"\xff\xfe", headers={"Content-Type": "application/sparql-query"})
    assert notutf8.status_code == 400 and notutf8.json()["code"] == "decode_error"
    assert _revision(site) == before


def test_robots_places_plan_and_map(site: Site) -> None:
    robots = httpx.get(site.url + "/api/robots", timeout=60).json()["robots"]
    by = {r["name"]: r for r in robots}
    assert set(by) == ROBOTS and by["kirobot1"]["kind"] == ["DifferentialRobot"]
    assert by["kirobot1"]["state"]["place"] and by["kirobot1"]["queue"] is not None
    lists = httpx.get(site.url + "/api/places", params={"robot": "kirobot1"}).json()
    assert "corridor32" in lists["goals"] and "sidewalk1" not in lists["goals"]
    assert not any(g.startswith(("doorway", "elevator")) for g in lists["goals"])
    assert "stuff1" in lists["stuff"] and "building1" in lists["regions"] and "outdoor1" not in lists["regions"]
    outdoor = httpx.get(site.url + "/api/places", params={"robot": "smartcookie1"}).json()
    assert "sidewalk1" in outdoor["goals"] and "corridor32" not in outdoor["goals"]
    anyone = httpx.get(site.url + "/api/places").json()
    assert {"sidewalk1", "corridor32"} <= set(anyone["goals"])
    plan = httpx.post(site.url + "/api/plan", json={"task": "guidance", "robot": "kirobot1", "goal": "corridor32",
                                                    "start": "corridor11"}, timeout=60).json()
    assert plan["status"] == "solved_optimal" and len(plan["behaviors"]) == 7
    m = httpx.get(site.url + "/api/map", timeout=60).json()
    names = [v["name"] for v in m["views"]]
    assert names[0] == "outdoor1" and "building1-floor3" in names
    floor1 = next(v for v in m["views"] if v["name"] == "building1-floor1")
    assert any(p["elevator"] for p in floor1["places"]) and all(p["boundary"] for p in floor1["places"])
    doors = [o for o in floor1["objects"] if o["door"]]
    assert doors and {o["state"] for o in doors} <= {"open", "closed", "ajar", None}


def test_openapi_lists_every_route(site: Site) -> None:
    from services.console.web import OPENAPI

    doc = httpx.get(site.url + "/openapi.json").json()
    assert doc == json.loads(OPENAPI.read_text())
    assert doc["openapi"].startswith("3.")
    for path in ("/sparql", "/api/tasks", "/api/tasks/{task_id}", "/api/tasks/{task_id}/cancel", "/api/plan",
                 "/api/robots", "/api/places", "/api/events", "/api/map"):
        assert path in doc["paths"], path


def test_a_task_from_submission_to_succeeded_on_the_event_stream(site: Site) -> None:
    with httpx.Client(base_url=site.url, timeout=httpx.Timeout(120.0)) as c, \
            c.stream("GET", "/api/events", params={"types": "fleet_event"}) as events:
        lines = events.iter_lines()
        assert next(lines).startswith(": ")  # subscribed: nothing from now on is missed
        rep = c.post("/api/tasks", json={"task": "guidance", "goal": "corridor13", "id": "http-guidance-1"}).json()
        assert rep["status"] == "assigned", rep
        again = c.post("/api/tasks", json={"task": "guidance", "goal": "corridor13", "id": "http-guidance-1"}).json()
        assert again["task_id"] == rep["task_id"] and again["duplicate"] is True
        states = []
        event = ""
        for line in lines:
            if line.startswith("event: "):
                event = line[7:]
            elif line.startswith("data: ") and event == "fleet_event":
                e = json.loads(line[6:])
                if e["task_id"] == rep["task_id"]:
                    states.append(e["state"])
                    if e["final"]:
                        break
        assert states[-1] == "succeeded", states
        task = c.get(f"/api/tasks/{rep['task_id']}").json()
        assert task["state"] == "succeeded" and task["robot"] == rep["robot"]
        late = c.post(f"/api/tasks/{rep['task_id']}/cancel")
        assert late.status_code == 409 and late.json()["cancelled"] is False


def test_the_consoles_say_who_they_are_on_the_bus(site: Site) -> None:
    from services.common.client import service_infos

    infos = service_infos(site.session, site.keys, "console", timeout=10.0)
    assert len(infos) == 2 and {i.service for i in infos} == {"console"}
