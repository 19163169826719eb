"""The main flows, run over a loopback Zenoh pair and recorded to MCAP (the golden recordings).

Re-record after an intended change of behaviour: `python -m tests.replay.flows` (writes
tests/replay/golden/*.mcap), then review `tosmnav replay --check` on the old file to see the diff.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import zenoh

from schemas import (
    ChangeKind,
    DoorState,
    Keys,
    MapChange,
    MapUpdate,
    OnDemandRequest,
    PlanRequest,
    TaskKind,
    encode,
)
from services.common.lifecycle import open_session
from services.common.recorder import McapRecorder
from services.common.zconfig import ZenohSettings, free_port
from services.knowledge.adapter import knowledge_setup
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from services.planner.adapter import planner_setup
from tests.conftest import wait_queryable

GOLDEN = Path(__file__).parent / "golden"
P = "PREFIX tosm: <https://w3id.org/tosmnav/tosm#>\n"


def _get(session: Any, key: str, payload: bytes, encoding: str = "application/msgpack") -> None:
    replies = list(session.get(key, payload=payload, encoding=zenoh.Encoding(encoding), timeout=30))
    assert len(replies) == 1, f"{key}: {len(replies)} replies"


def run_flows(session: Any, keys: Keys) -> None:
    sparql = lambda q: _get(session, keys.sparql, (P + q).encode(), "application/sparql-query")  # noqa: E731
    sparql("SELECT ?r ?p WHERE { ?r a tosm:Robot ; tosm:isLocatedAt ?p } ORDER BY ?r")
    sparql("ASK { tosm:corridor31 tosm:isInsideOf tosm:building1 }")
    sparql("SELECT ?r (COUNT(?p) AS ?n) WHERE { ?r tosm:canWorkingAt ?p } GROUP BY ?r ORDER BY ?r")
    sparql("CONSTRUCT { ?a tosm:isConnectedTo ?b } WHERE { tosm:road3 tosm:isConnectedTo ?b . BIND(tosm:road3 AS ?a) }")
    sparql("SELEKT nonsense")
    _get(session, keys.ondemand("kirobot1"), b"")
    _get(session, keys.ondemand("r2d2"), b"")
    plans = [
        PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor11", start="corridor32"),
        PlanRequest(robot="nrlab04_1", task=TaskKind.DELIVERY, stuff="stuff1", goal="corridor32", start="corridor11",
                    pickup="corridor11"),
        PlanRequest(robot="nrlab02_1", task=TaskKind.SURVEILLANCE, places=("corridor38", "corridor39"),
                    return_home=True),
        PlanRequest(robot="smartcookie1", task=TaskKind.PATROL, region="outdoor1", start="road1", return_home=True),
        PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="road17"),  # refused: outside its area
    ]
    for req in plans:
        _get(session, keys.plan, encode(req))
    _get(session, keys.plan, b"\x93garbage")
    blocked = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),), source="perception")
    _get(session, keys.update, encode(blocked))
    _get(session, keys.plan, encode(PlanRequest(robot="nrlab04_1", task=TaskKind.DELIVERY, stuff="stuff1",
                                                goal="road17", start="road2")))
    _get(session, keys.update, encode(MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE,
                                                                   subject="nodoor", state=DoorState.OPEN),))))
    _get(session, keys.ondemand("nrlab04_1"), encode(OnDemandRequest(robot="nrlab04_1", assigned_at=23.0)))
    _get(session, keys.plan, encode(PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal="corridor32",
                                                start="corridor11", assigned_at=23.0)))
    _get(session, keys.sparql_update, (P + "INSERT DATA { tosm:nrlab04_1 tosm:canGoThrough tosm:doorway115 }").encode(),
         "application/sparql-update")


def record_flows(path: Path, site: str = "paper") -> int:
    keys = Keys("tosm")
    ep = f"tcp/127.0.0.1:{free_port()}"
    core = KnowledgeCore(resolve_site(site).turtle, site_name=site)
    with open_session(ZenohSettings(listen=(ep,))) as svc, open_session(ZenohSettings(connect=(ep,))) as cli:
        handles = knowledge_setup(core, keys)(svc, "k1") + planner_setup(keys)(svc, "p1")
        for key in (keys.sparql, keys.plan, keys.update, keys.info("knowledge", "k1")):
            wait_queryable(cli, key)
        rec = McapRecorder(path, keys, clock=_counter_clock()).attach(cli)
        try:
            for _r in cli.get(keys.info("*", "*"), timeout=5.0):
                pass
            run_flows(cli, keys)
        finally:
            rec.stop()
        for h in handles:
            h.undeclare()
    return rec.count


def _counter_clock() -> Any:
    import itertools

    counter = itertools.count(1_700_000_000_000_000_000, 1_000_000)
    return lambda: next(counter)


if __name__ == "__main__":
    GOLDEN.mkdir(exist_ok=True)
    n = record_flows(GOLDEN / "paper_flows.mcap")
    sys.stdout.write(f"recorded {n} messages to {GOLDEN / 'paper_flows.mcap'}\n")
