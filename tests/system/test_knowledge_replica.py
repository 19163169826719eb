"""A knowledge primary and a read replica as processes behind a router.

The replica starts after several updates (typed and a SPARQL update) and holds the primary's
facts; a read on the replica with the `min_revision` of an ack the primary gave sees that update;
a SPARQL update (which its MapChanged cannot carry) is caught up from a snapshot and the replica's
status says why; a revision nobody has reached is forwarded to the primary, which answers STALE;
writes to the replica are refused with the primary's key in the error.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from collections.abc import Iterator
from typing import Any

import pytest

from schemas import (
    ChangeKind,
    ErrorCode,
    ErrorReply,
    Keys,
    MapChange,
    MapChanged,
    MapUpdate,
    OnDemandDatabase,
    OnDemandRequest,
    UpdateAck,
    decode,
    encode,
)
from schemas.replica import REPLICA_SERVICE, ReplicaStatus, replica_key
from services.common.client import KnowledgeClient, service_infos
from services.common.lifecycle import open_session
from services.common.replica_reads import ReplicaReads
from services.common.zconfig import ZenohSettings, free_endpoint
from services.knowledge import vocab as v
from tests.system.procs import spawn, stop, wait_alive

NS = "t_kreplica"
KEYS = Keys(NS)
T = "https://w3id.org/tosmnav/tosm#"
_GRAPH = "CONSTRUCT { ?s ?p ?o } WHERE { GRAPH <%s> { ?s ?p ?o } }"
_COUNT = "SELECT (COUNT(*) AS ?n) WHERE { GRAPH ?g { ?s ?p ?o } }"


def _get(s: Any, key: str, payload: bytes) -> Any:
    replies = list(s.get(key, payload=payload, timeout=30))
    assert len(replies) == 1, key
    return replies[0]


def _ok(s: Any, key: str, payload: bytes) -> tuple[bytes, str]:
    r = _get(s, key, payload)
    assert r.ok is not None, decode(r.err.payload.to_bytes(), ErrorReply)
    return bytes(r.ok.payload.to_bytes()), str(r.ok.encoding)


def _err(s: Any, key: str, payload: bytes) -> ErrorReply:
    r = _get(s, key, payload)
    assert r.err is not None, f"{key} answered {r.ok.payload.to_bytes()[:200]!r}"
    return decode(r.err.payload.to_bytes(), ErrorReply)


def _box(name: str, x: float) -> bytes:
    return encode(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=name, object_class="Box",
                                               place="road1", x=x, y=0.0, z=0.0),), source="test"))


def _update(s: Any, payload: bytes) -> int:
    body, _enc = _ok(s, KEYS.update, payload)
    return decode(body, UpdateAck).revision


def _lines(body: bytes) -> list[str]:
    return sorted(ln for ln in body.decode().splitlines() if ln.strip() and "_:" not in ln)


class Site:
    def __init__(self, session: Any, replica: str, endpoint: str) -> None:
        self.s = session
        self.replica = replica
        self.endpoint = endpoint

    def rk(self, leaf: str) -> str:
        return replica_key(NS, self.replica, leaf)

    def status(self) -> ReplicaStatus:
        return decode(_ok(self.s, self.rk("status"), b"")[0], ReplicaStatus)


@pytest.fixture(scope="module")
def site() -> Iterator[Site]:
    ep = free_endpoint()
    zen = ("--namespace", NS, "--mode", "peer", "--connect", ep)
    procs: list[subprocess.Popen[bytes]] = [spawn("router", "--listen", ep, "--namespace", NS)]
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_alive(s, KEYS, "router", proc=procs[0])
            procs.append(spawn("knowledge", "--site", "paper", *zen))
            wait_alive(s, KEYS, "knowledge", proc=procs[1])
            for i in range(5):  # before the replica exists: it must get these from the snapshot
                _update(s, _box(f"early{i}", 0.1 * i))
            _ok(s, KEYS.sparql_update, f'INSERT DATA {{ <{T}corridor11> <{T}hasName> "c11" }}'.encode())
            procs.append(spawn("knowledge", "--replica", "--replica-wait", "20", "--replica-check", "30", *zen))
            wait_alive(s, KEYS, REPLICA_SERVICE, proc=procs[2])
            (info,) = service_infos(s, KEYS, REPLICA_SERVICE)
            yield Site(s, info.instance, ep)
    finally:
        for p in reversed(procs):
            code, out = stop(p)
            assert code == 0, out[-3000:]


def test_a_replica_started_after_updates_has_the_primary_facts(site: Site) -> None:
    s = site.s
    (primary,) = service_infos(s, KEYS, "knowledge")
    st = site.status()
    assert st.revision == primary.revision == 6 and st.catch_ups == 0
    for graph in (v.G_ASSERTED, v.G_INFERRED):
        q = (_GRAPH % graph).encode()
        mine, enc = _ok(s, site.rk("sparql"), q)
        assert enc.endswith(";revision=6")
        theirs = _ok(s, KEYS.sparql, q)[0]
        assert _lines(mine) == _lines(theirs) and len(_lines(mine)) > 100
    assert _ok(s, site.rk("sparql"), _COUNT.encode())[0] == _ok(s, KEYS.sparql, _COUNT.encode())[0]
    assert f"<{T}early4>".encode() in _ok(s, site.rk("sparql"), (_GRAPH % v.G_ASSERTED).encode())[0]


def test_a_read_at_the_acked_revision_sees_the_update(site: Site) -> None:
    s = site.s
    for i in range(5):
        rev = _update(s, _box(f"late{i}", 0.2 + 0.1 * i))
        ask = f"ASK {{ GRAPH ?g {{ <{T}late{i}> a ?c }} }}".encode()
        r = list(s.get(f"{site.rk('sparql')}?min_revision={rev}", payload=ask, timeout=30))
        assert len(r) == 1 and r[0].ok is not None
        enc = str(r[0].ok.encoding)
        assert "forwarded" not in enc and int(enc.rsplit("=", 1)[1]) >= rev
        assert b"true" in bytes(r[0].ok.payload.to_bytes())
        req = OnDemandRequest(robot="kirobot1", min_revision=rev)
        db = decode(_ok(s, site.rk("ondemand/kirobot1"), encode(req))[0], OnDemandDatabase)
        assert db.revision >= rev
    st = site.status()
    assert st.applied >= 5 and st.forwarded == 0
    for i in range(5):  # no wait: served here if the delta is in, else by the primary; never without the update
        rev = _update(s, _box(f"nowait{i}", 0.3 + 0.1 * i))
        ask = f"ASK {{ GRAPH ?g {{ <{T}nowait{i}> a ?c }} }}".encode()
        mine, enc = _ok(s, f"{site.rk('sparql')}?min_revision={rev};wait=0", ask)
        assert b"true" in mine and (enc.endswith(";forwarded") or int(enc.rsplit("=", 1)[1]) >= rev), enc
        req = OnDemandRequest(robot="kirobot1", min_revision=rev)
        db = decode(_ok(s, site.rk("ondemand/kirobot1") + "?wait=0", encode(req))[0], OnDemandDatabase)
        assert db.revision >= rev


def test_the_client_reads_from_replicas_at_its_own_writes(site: Site) -> None:
    """`KnowledgeClient(replicas=...)`: each robot's reads go to a live replica, never older than
    what the client wrote or held; with the replica passed over, the primary answers."""
    s = site.s
    reads = ReplicaReads(s, KEYS)
    try:
        assert reads.wait(1, 30) and reads.live() == (site.replica,)
        client = KnowledgeClient(s, KEYS, timeout=30, replicas=reads)
        for i in range(3):
            ack = client.update(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=f"viaclient{i}",
                                                             object_class="Box", place="road1", x=0.4 + 0.1 * i,
                                                             y=0.0),), source="test"))
            got = client.read("kirobot1")
            assert got.key == site.rk("ondemand/kirobot1") and got.db.revision >= ack.revision
        held = got.db.revision
        assert client.read("kirobot1").db.revision >= held  # the delta since the held one: never older
        reads.timed_out(site.replica)
        assert reads.choose("kirobot1") is None
        got = client.read("kirobot1")
        assert got.key == KEYS.ondemand("kirobot1") and got.db.revision >= held
    finally:
        reads.undeclare()


def test_a_sparql_update_is_caught_up_and_the_status_says_so(site: Site) -> None:
    s = site.s
    before = site.status().catch_ups
    body, _ = _ok(s, KEYS.sparql_update, f'INSERT DATA {{ <{T}corridor12> <{T}hasName> "c12" }}'.encode())
    rev = decode(body, UpdateAck).revision
    ask = f'ASK {{ GRAPH ?g {{ <{T}corridor12> <{T}hasName> "c12" }} }}'.encode()
    mine, enc = _ok(s, f"{site.rk('sparql')}?min_revision={rev}", ask)
    assert b"true" in mine and enc.endswith(f";revision={rev}")
    st = site.status()
    assert st.catch_ups == before + 1 and "SPARQL update" in st.last_catch_up and st.revision == rev


def test_a_revision_nobody_has_is_forwarded_and_refused_stale(site: Site) -> None:
    s = site.s
    far = 10**9
    req = OnDemandRequest(robot="kirobot1", min_revision=far)
    before = site.status().forwarded
    err = _err(s, site.rk("ondemand/kirobot1") + "?wait=0.2", encode(req))  # less than the replica's 20 s
    assert err.code is ErrorCode.STALE and "not acknowledged" in err.message
    err = _err(s, f"{site.rk('sparql')}?min_revision={far};wait=0.2", b"ASK { ?s ?p ?o }")
    assert err.code is ErrorCode.STALE and "not acknowledged" in err.message
    assert site.status().forwarded == before + 2


@pytest.mark.parametrize("leaf", ["update", "sparql-update"])
def test_writes_to_the_replica_are_refused_naming_the_primary(site: Site, leaf: str) -> None:
    s = site.s
    rev = site.status().revision
    payload = _box("nope", 0.5) if leaf == "update" else f"INSERT DATA {{ <{T}x> <{T}y> <{T}z> }}".encode()
    err = _err(s, site.rk(leaf), payload)
    assert err.code is ErrorCode.FORBIDDEN and KEYS.update in err.message and "read replica" in err.message
    assert site.status().revision == rev
    assert b"nope" not in _ok(s, KEYS.sparql, (_GRAPH % v.G_ASSERTED).encode())[0]


def test_bad_reads_get_clear_errors(site: Site) -> None:
    s = site.s
    assert _err(s, f"{site.rk('sparql')}?min_revision=soon", b"ASK {}").code is ErrorCode.BAD_REQUEST
    assert _err(s, f"{site.rk('sparql')}?min_revision=1;wait=-1", b"ASK {}").code is ErrorCode.BAD_REQUEST
    assert _err(s, site.rk("sparql"), b"").code is ErrorCode.DECODE_ERROR
    wrong = encode(OnDemandRequest(robot="other"))
    assert _err(s, site.rk("ondemand/kirobot1"), wrong).code is ErrorCode.BAD_REQUEST


def test_a_gap_in_the_log_is_caught_up_from_a_snapshot(site: Site) -> None:
    """A delta the replica never got (here: the next one it sees is far ahead) makes it load a
    snapshot; the deltas after that apply on it as before."""
    s = site.s
    st = site.status()
    caught: list[ReplicaStatus] = []
    cond = threading.Condition()

    def on_status(sample: Any) -> None:
        with cond:
            caught.append(decode(bytes(sample.payload.to_bytes()), ReplicaStatus))
            cond.notify_all()

    sub = s.declare_subscriber(site.rk("events"), on_status)
    try:
        s.put(KEYS.events, encode(MapChanged(revision=st.revision + 5, changes=(), source="test")))
        with cond:
            assert cond.wait_for(lambda: caught, 30)
        assert caught[0].catch_ups == st.catch_ups + 1 and caught[0].last_catch_up.startswith("missed delta")
        assert caught[0].revision == st.revision  # the primary's snapshot: the forged revision never was
    finally:
        sub.undeclare()
    rev = _update(s, _box("aftergap", 0.9))
    ask = f"ASK {{ GRAPH ?g {{ <{T}aftergap> a ?c }} }}".encode()
    mine, enc = _ok(s, f"{site.rk('sparql')}?min_revision={rev}", ask)
    assert b"true" in mine and enc.endswith(f";revision={rev}")
    assert site.status().catch_ups == st.catch_ups + 1


def test_a_catch_up_succeeds_while_the_map_changes_all_the_time(site: Site) -> None:
    """The snapshot comes from one snapshot of the primary's store (`<ns>/knowledge/snapshot`), so a
    replica catches up while updates are acked back to back; copied by SPARQL pages it needed a
    moment with no change, which a busy site never gives."""
    s = site.s
    st = site.status()
    caught: list[ReplicaStatus] = []
    cond = threading.Condition()
    stop = threading.Event()
    acked: list[int] = []

    def on_status(sample: Any) -> None:
        with cond:
            caught.append(decode(bytes(sample.payload.to_bytes()), ReplicaStatus))
            cond.notify_all()

    def busy() -> None:
        while not stop.is_set():
            acked.append(_update(s, _box(f"busy{len(acked)}", 0.01 * len(acked))))

    sub = s.declare_subscriber(site.rk("events"), on_status)
    writer = threading.Thread(target=busy)
    writer.start()
    try:
        for _ in range(400):  # until the map is changing (at most 20 s)
            if len(acked) >= 20 or not writer.is_alive():
                break
            threading.Event().wait(0.05)
        assert len(acked) >= 20, acked
        s.put(KEYS.events, encode(MapChanged(revision=acked[-1] + 50, changes=(), source="test")))
        with cond:
            assert cond.wait_for(lambda: caught, 20), "no catch-up while the map changed"
        moving = len(acked)
    finally:
        stop.set()
        writer.join(30)
        sub.undeclare()
    assert caught[0].catch_ups == st.catch_ups + 1 and caught[0].last_catch_up.startswith("missed delta")
    assert len(acked) > moving  # updates went on after the catch-up too
    ask = f"ASK {{ GRAPH ?g {{ <{T}busy{len(acked) - 1}> a ?c }} }}".encode()
    mine, enc = _ok(s, f"{site.rk('sparql')}?min_revision={acked[-1]}", ask)
    assert b"true" in mine and enc.endswith(f";revision={acked[-1]}"), enc  # at the last ack, by its deltas


def test_an_overrun_query_is_stopped_and_deltas_go_on(site: Site) -> None:
    """SPARQL on the replica runs in its reader processes, with the time limit: a query over it is
    answered `timeout` and holds up neither the deltas nor the next read."""
    s = site.s
    cartesian = b"SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }"
    slow = list(s.get(site.rk("sparql") + "?timeout=0.5", payload=cartesian, timeout=30))
    assert len(slow) == 1 and slow[0].err is not None
    assert decode(slow[0].err.payload.to_bytes(), ErrorReply).code is ErrorCode.TIMEOUT
    rev = _update(s, _box("afterslow", 1.1))
    mine, enc = _ok(s, f"{site.rk('sparql')}?min_revision={rev}", f"ASK {{ GRAPH ?g {{ <{T}afterslow> a ?c }} }}".encode())
    assert b"true" in mine and enc.endswith(f";revision={rev}")


def test_the_sparql_command_asks_a_replica_at_a_revision(site: Site) -> None:
    rev = _update(site.s, _box("fromcli", 1.3))
    ask = f"ASK {{ GRAPH ?g {{ <{T}fromcli> a ?c }} }}"
    out = subprocess.run([sys.executable, "-m", "tosmnav", "sparql", ask, "--replica", site.replica,
                          "--min-revision", str(rev), "--namespace", NS, "--connect", site.endpoint],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["boolean"] is True
    assert f"revision={rev}" in out.stderr or "forwarded" in out.stderr
    bad = subprocess.run([sys.executable, "-m", "tosmnav", "sparql", ask, "--replica", "no/such",
                          "--namespace", NS, "--connect", site.endpoint], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "not an instance name" in bad.stderr


def test_sparql_through_replicas_sees_the_clients_own_writes(site: Site) -> None:
    """`KnowledgeClient.sparql` with replicas: asked of the live replica at the client's own acks
    (a query right after an update sees it), and of the primary when the replica is passed over."""
    s = site.s
    reads = ReplicaReads(s, KEYS)
    try:
        assert reads.wait(1, 30)
        client = KnowledgeClient(s, KEYS, timeout=30, replicas=reads)
        for i in range(3):
            client.update(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=f"sparqlbox{i}",
                                                       object_class="Box", place="road1", x=0.1 * i, y=0.0),),
                                    source="test"))
            body, enc, key = client.sparql(f"ASK {{ GRAPH ?g {{ <{T}sparqlbox{i}> a ?c }} }}")
            assert key == site.rk("sparql") and json.loads(body)["boolean"] is True, (key, enc, body)
        csv, enc, _key = client.sparql(f"SELECT ?c WHERE {{ GRAPH ?g {{ <{T}sparqlbox0> a ?c }} }}", accept="text/csv")
        assert enc.startswith("text/csv") and csv.decode().splitlines()[0].strip() == "c", (enc, csv)
        reads.timed_out(site.replica)
        body, _enc, key = client.sparql(f"ASK {{ GRAPH ?g {{ <{T}sparqlbox2> a ?c }} }}")
        assert key == KEYS.sparql and json.loads(body)["boolean"] is True
    finally:
        reads.undeclare()


def test_the_console_reads_through_replicas_after_its_own_update(site: Site) -> None:
    from services.console.adapter import ZenohConsoleBus, media_type

    reads = ReplicaReads(site.s, KEYS)
    try:
        assert reads.wait(1, 30)
        bus = ZenohConsoleBus(site.s, KEYS, 30.0, replicas=reads)
        ack = bus.sparql_update(f'INSERT DATA {{ <{T}corridor13> <{T}hasName> "fromconsole" }}')
        body, media = bus.sparql(f'ASK {{ GRAPH ?g {{ <{T}corridor13> <{T}hasName> "fromconsole" }} }}', "")
        assert json.loads(body)["boolean"] is True and "revision=" not in media and media.startswith("application/"), media
        assert ack.revision >= 1
        dbs, revision = bus.databases()
        assert revision >= ack.revision and "kirobot1" in dbs
    finally:
        reads.undeclare()
    assert media_type("application/sparql-results+json;revision=12") == "application/sparql-results+json"
    assert media_type("text/csv;forwarded") == "text/csv"


def test_the_sparql_command_asks_any_live_replica(site: Site) -> None:
    rev = _update(site.s, _box("fromcliany", 1.4))
    ask = f"ASK {{ GRAPH ?g {{ <{T}fromcliany> a ?c }} }}"
    out = subprocess.run([sys.executable, "-m", "tosmnav", "sparql", ask, "--replica", "any", "--min-revision", str(rev),
                          "--namespace", NS, "--connect", site.endpoint], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["boolean"] is True
    assert f"answered by {site.rk('sparql')}" in out.stderr, out.stderr


def test_the_dispatcher_reads_its_bounds_through_the_replicas(site: Site) -> None:
    """`tosmnav dispatcher --read-replicas`: the robots' databases its lower bounds rest on come from
    the read replica (the replica's count of reads it answered grows by one per live robot), and the
    choice is the one the plans make."""
    from schemas import TaskKind
    from schemas.fleet import SubmitReply, SubmitRequest, SubmitStatus, fleet_key
    from services.common.client import request
    from services.dispatcher.adapter import dispatcher_setup
    from services.dispatcher.config import DispatcherConfig
    from services.planner.adapter import planner_setup
    from services.planner.tasks import region_nodes
    from services.robot_gateway.adapter import gateway_setup
    from services.robot_gateway.config import GatewayConfig

    robots = ("kirobot1", "nrlab04_1", "smartcookie1")
    handles: list[Any] = []
    try:
        handles += planner_setup(KEYS)(site.s, "p-bounds")
        handles += gateway_setup(KEYS, GatewayConfig(robots=robots, speedup=0.0), region_nodes=region_nodes)(
            site.s, "g-bounds")
        handles.append(site.s.liveliness().declare_token(KEYS.alive("gateway", "g-bounds")))
        before = site.status().served
        handles += dispatcher_setup(KEYS, DispatcherConfig(speedup=0.0, read_replicas=True))(site.s, "d-bounds")
        rep = None
        for i in range(50):  # until the dispatcher has the gateway's robots live
            rep = request(site.s, fleet_key(NS, "submit"), SubmitRequest(task=TaskKind.GUIDANCE, goal="room111",
                                                                         id=f"bounds-{i}"), SubmitReply, 60.0)
            if rep.status is SubmitStatus.ASSIGNED:
                break
        assert rep is not None and rep.status is SubmitStatus.ASSIGNED, rep
        assert site.status().served >= before + len(robots)  # each live robot's database, for its bound
        by = {c.robot: c for c in rep.candidates}
        assert not by["smartcookie1"].planned and "outside" in by["smartcookie1"].reason  # its area, from its database
    finally:
        for h in reversed(handles):
            h.undeclare()


def test_a_primary_restarted_without_its_store_is_caught_up_from() -> None:
    """The periodic check of the primary's revision: a primary that came back at an older revision
    (no --store) would make every delta look old; the replica loads its map again and says why."""
    ns = "t_kreplica_restart"
    keys = Keys(ns)
    ep = free_endpoint()
    zen = ("--namespace", ns, "--mode", "peer", "--connect", ep)
    procs: list[subprocess.Popen[bytes]] = [spawn("router", "--listen", ep, "--namespace", ns)]
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_alive(s, keys, "router", proc=procs[0])
            procs.append(spawn("knowledge", "--site", "paper", *zen))
            wait_alive(s, keys, "knowledge", proc=procs[1])
            for i in range(3):
                _ok(s, keys.update, _box(f"gone{i}", 0.1 * i))
            procs.append(spawn("knowledge", "--replica", "--replica-check", "1", *zen))
            wait_alive(s, keys, REPLICA_SERVICE, proc=procs[2])
            (info,) = service_infos(s, keys, REPLICA_SERVICE)
            caught: list[ReplicaStatus] = []
            cond = threading.Condition()

            def on_status(sample: Any) -> None:
                with cond:
                    caught.append(decode(bytes(sample.payload.to_bytes()), ReplicaStatus))
                    cond.notify_all()

            sub = s.declare_subscriber(replica_key(ns, info.instance, "events"), on_status)
            reads = ReplicaReads(s, keys)
            client = KnowledgeClient(s, keys, timeout=30, replicas=reads)
            assert reads.wait(1, 30) and client.read("kirobot1").db.revision == 3
            code, out = stop(procs[1])
            assert code == 0, out[-2000:]
            procs[1] = spawn("knowledge", "--site", "paper", *zen)  # a new map at revision 0
            wait_alive(s, keys, "knowledge", proc=procs[1])
            with cond:
                assert cond.wait_for(lambda: caught, 60)
            sub.undeclare()
            assert caught[0].revision == 0 and "older than the replica's 3" in caught[0].last_catch_up
            q = f"ASK {{ GRAPH ?g {{ <{T}gone0> ?p ?o }} }}".encode()
            assert b"false" in _ok(s, replica_key(ns, info.instance, "sparql"), q)[0]
            # the client's floor (3) is past the primary's map: it takes the primary's word, then reads on
            assert client.read("kirobot1").db.revision == 0
            got = client.read("kirobot1")
            assert got.db.revision == 0 and got.key == replica_key(ns, info.instance, "ondemand/kirobot1")
            reads.undeclare()
    finally:
        for p in reversed(procs):
            code, out = stop(p)
            assert code == 0, out[-3000:]
