"""The knowledge service as a process: plain clients, bad input, persistence across kill -9."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import msgpack
import pytest

from schemas import ChangeKind, ErrorCode, ErrorReply, Keys, MapChange, MapUpdate, UpdateAck, decode, encode
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tests.system.procs import spawn, stop, wait_alive

KEYS = Keys("tosm")


@pytest.fixture(scope="module")
def knowledge(tmp_path_factory: pytest.TempPathFactory) -> Any:
    ep = f"tcp/127.0.0.1:{free_port()}"
    proc = spawn("knowledge", "--listen", ep, "--site", "paper")
    with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
        wait_alive(s, KEYS, "knowledge", proc=proc)
        yield ep, s, proc
    code, out = stop(proc)
    assert code == 0, out[-2000:]


def test_plain_zenoh_client_reads_sparql_json(knowledge: Any) -> None:
    ep = knowledge[0]
    script = textwrap.dedent(f"""
        import json, zenoh
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps(["{ep}"]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        q = "PREFIX t: <https://w3id.org/tosmnav/tosm#> SELECT ?r WHERE {{ ?r a t:Robot }} ORDER BY ?r"
        with zenoh.open(conf) as s:
            (reply,) = list(s.get("tosm/knowledge/sparql", payload=q.encode(), timeout=10))
            print(str(reply.ok.encoding))
            print(json.dumps(json.loads(reply.ok.payload.to_bytes())))
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=True)
    enc, body = out.stdout.strip().splitlines()
    assert enc == "application/sparql-results+json"
    data = json.loads(body)
    names = [b["r"]["value"].rsplit("#", 1)[1] for b in data["results"]["bindings"]]
    assert names == ["kirobot1", "nrlab02_1", "nrlab04_1", "smartcookie1"]
    assert data["head"]["vars"] == ["r"]


def _get(s: Any, key: str, payload: bytes) -> Any:
    replies = list(s.get(key, payload=payload, timeout=10))
    assert len(replies) == 1, f"{key}: expected one reply, got {len(replies)}"
    return replies[0]


@pytest.mark.parametrize("key", [KEYS.sparql, KEYS.sparql_update, KEYS.update, KEYS.ondemand("kirobot1")])
def test_malformed_payloads_get_error_replies(knowledge: Any, key: str) -> None:
    _ep, s, proc = knowledge
    bad = [b"", b"\xff\xfe\x00garbage", msgpack.packb({"_type": "tosm.PlanRequest", "robot": "x", "task": "patrol"}),
           msgpack.packb({"_type": "tosm.MapUpdate", "_v": 7, "changes": []}), b"\x92" * 100, b"x" * (9 << 20)]
    for payload in bad:
        if key == KEYS.ondemand("kirobot1") and payload == b"":
            continue  # an empty on-demand request is valid: no options
        r = _get(s, key, payload)
        assert r.err is not None, f"{key}: {payload[:20]!r} got a success reply"
        err = decode(r.err.payload.to_bytes(), ErrorReply)
        assert err.code in set(ErrorCode) and err.message
    assert proc.poll() is None
    ok = _get(s, KEYS.sparql, b"ASK { ?s ?p ?o }")
    assert ok.ok is not None  # still serving


def test_unknown_robot_on_demand(knowledge: Any) -> None:
    r = _get(knowledge[1], KEYS.ondemand("r2d2"), b"")
    err = decode(r.err.payload.to_bytes(), ErrorReply)
    assert err.code is ErrorCode.UNKNOWN_ROBOT and "kirobot1" in err.message


def test_acknowledged_updates_survive_kill_9(tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    store = tmp_path / "store"
    names = [f"box{i}" for i in range(40)]
    proc = spawn("knowledge", "--listen", ep, "--site", "paper", "--store", str(store))
    acked: list[str] = []
    with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
        wait_alive(s, KEYS, "knowledge", proc=proc)
        for i, n in enumerate(names):
            upd = MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=n, object_class="Box",
                                               place="road1", x=0.0 + i * 0.01, y=0.0, z=0.0),))
            r = _get(s, KEYS.update, encode(upd))
            if r.ok is not None:
                decode(r.ok.payload.to_bytes(), UpdateAck)
                acked.append(n)
            if i == 25:
                proc.send_signal(signal.SIGKILL)
                proc.wait()
                break
    assert len(acked) == 26
    proc2 = spawn("knowledge", "--listen", ep, "--site", "paper", "--store", str(store))
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_alive(s, KEYS, "knowledge", proc=proc2)
            q = ("PREFIX t: <https://w3id.org/tosmnav/tosm#> SELECT ?b WHERE { ?b a t:Box ; t:isInsideOf t:road1 }")
            r = _get(s, KEYS.sparql, q.encode())
            got = {b["b"]["value"].rsplit("#", 1)[1] for b in json.loads(r.ok.payload.to_bytes())["results"]["bindings"]}
            assert set(acked) <= got
    finally:
        code, out = stop(proc2)
    assert code == 0, out[-2000:]


def test_a_clean_restart_starts_from_the_facts_file_and_answers_as_before(tmp_path: Path) -> None:
    from schemas import OnDemandDatabase, OnDemandRequest

    ep = f"tcp/127.0.0.1:{free_port()}"
    store = tmp_path / "store"
    ask = b"PREFIX t: <https://w3id.org/tosmnav/tosm#> SELECT ?p WHERE { t:nrlab04_1 t:canWorkingAt ?p } ORDER BY ?p"
    block = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="road3"),))

    def answers(s: Any) -> tuple[bytes, OnDemandDatabase]:
        body = _get(s, KEYS.sparql, ask).ok.payload.to_bytes()
        r = _get(s, KEYS.ondemand("nrlab04_1"), encode(OnDemandRequest(robot="nrlab04_1")))
        return body, decode(r.ok.payload.to_bytes(), OnDemandDatabase)

    proc = spawn("knowledge", "--listen", ep, "--site", "paper", "--store", str(store))
    with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
        wait_alive(s, KEYS, "knowledge", proc=proc)
        assert decode(_get(s, KEYS.update, encode(block)).ok.payload.to_bytes(), UpdateAck).revision == 1
        before = answers(s)
    code, out = stop(proc)
    assert code == 0, out[-2000:]
    proc = spawn("knowledge", "--listen", ep, "--site", "paper", "--store", str(store))
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_alive(s, KEYS, "knowledge", proc=proc)
            after = answers(s)
            assert after[0] == before[0]
            assert (after[1].revision, after[1].places, after[1].objects, after[1].can_not_go_through_why) == (
                before[1].revision, before[1].places, before[1].objects, before[1].can_not_go_through_why)
            unblock = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_CLEARED, subject="road3"),))
            assert decode(_get(s, KEYS.update, encode(unblock)).ok.payload.to_bytes(), UpdateAck).revision == 2
    finally:
        code, out = stop(proc)
    assert code == 0, out[-2000:]
    assert '"from_facts_file": true' in out, out[-2000:]
    assert '"readers_started_early": true' in out, out[-2000:]  # the SPARQL readers started while the map loaded
