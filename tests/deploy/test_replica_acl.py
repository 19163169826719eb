"""Knowledge read replicas under the secure site's ACL: a replica with its own identity
(`knowledge-replica`) loads the primary's map, follows its deltas and serves a reader, but the
router drops what that identity must never do: write the map (typed or SPARQL Update), announce a
revision on `knowledge/events`, or answer on the primary's keys. A reader's client reads through it."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import pytest

from schemas import ChangeKind, DoorState, MapChange, MapChanged, MapUpdate, UpdateAck, decode, encode
from schemas.replica import REPLICA_SERVICE, replica_key
from services.common.client import KnowledgeClient, service_infos
from services.common.replica_reads import ReplicaReads
from tests.deploy.secure_site import KEYS, SecureSite
from tests.system.procs import spawn, stop, wait_alive
from tosmnav.deploy.certs import SiteCerts
from tosmnav.deploy.security import Auth, acl

DOOR_Q = ("PREFIX t: <https://w3id.org/tosmnav/tosm#> "
          "SELECT ?s WHERE { GRAPH <urn:tosmnav:graph:asserted> { t:hingeddoor102 t:doorState ?s } }")
FORGED = 10**6


def _door_update(state: DoorState) -> bytes:
    return encode(MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor102", state=state),),
                            source="test"))


def _door(s: Any, key: str, query: str = DOOR_Q) -> tuple[list[str], str]:
    (r,) = list(s.get(key, payload=query.encode(), timeout=30.0))
    assert r.ok is not None, r.err.payload.to_bytes()
    rows = json.loads(r.ok.payload.to_bytes())["results"]["bindings"]
    return [b["s"]["value"] for b in rows], str(r.ok.encoding)


def test_replica_rules_read_but_never_write() -> None:
    rules = {r["id"]: r for r in acl("tosm", Auth.MTLS)["rules"]}
    pol = {p["id"]: p for p in acl("tosm", Auth.MTLS)["policies"]}
    mine = [rules[i] for i in pol["knowledge-replica_policy"]["rules"]]
    doing = {k for r in mine if r["flows"] == ["ingress"] and set(r["messages"]) & {"put", "query", "declare_queryable"}
             for k in r["key_exprs"]}  # what it may send or serve (it follows knowledge/events: a subscriber)
    assert not doing & {"tosm/knowledge/update", "tosm/knowledge/sparql-update", "tosm/knowledge/events",
                        "tosm/knowledge/**", "tosm/knowledge/ondemand/**"}
    asks = {k for r in mine if r["messages"] == ["query"] and r["flows"] == ["ingress"] for k in r["key_exprs"]}
    assert asks == {"tosm/knowledge/sparql", "tosm/knowledge/snapshot", "tosm/knowledge/ondemand/*",
                    "tosm/info/knowledge/**"}
    serves = {k for r in mine if "declare_queryable" in r["messages"] for k in r["key_exprs"]}
    assert all(k.startswith(("tosm/knowledge/replica/*/", "tosm/info/knowledge-replica/")) for k in serves), serves
    read = {k for r in rules.values() if r["id"] == "reader_ask_in" for k in r["key_exprs"]}
    assert {"tosm/knowledge/replica/*/sparql", "tosm/knowledge/replica/*/ondemand/*"} <= read


@pytest.mark.parametrize("auth", [Auth.MTLS])
def test_a_replica_identity_serves_reads_and_cannot_write(tmp_path: Path, site_certs: SiteCerts, auth: Auth) -> None:
    site = SecureSite(tmp_path, auth, site_certs)
    with site.running(("knowledge",)), site.session("admin") as admin, site.session("reader") as reader:
        replica = spawn("knowledge", "--replica", "--config", str(site.confs / "knowledge-replica.json5"))
        try:
            wait_alive(admin, KEYS, REPLICA_SERVICE, proc=replica)
            (info,) = service_infos(admin, KEYS, REPLICA_SERVICE, timeout=10.0)
            rk = replica_key(KEYS.namespace, info.instance, "sparql")
            # a write by a writer reaches the replica (it follows the deltas), a reader reads it there
            (r,) = list(admin.get(KEYS.update, payload=_door_update(DoorState.AJAR), timeout=30.0))
            rev = decode(r.ok.payload.to_bytes(), UpdateAck).revision
            rows, enc = _door(reader, f"{rk}?min_revision={rev}")
            assert rows == ["ajar"] and (enc.endswith(f";revision={rev}") or enc.endswith(";forwarded")), enc

            events: list[MapChanged] = []
            cond = threading.Condition()

            def on_event(sample: Any) -> None:
                with cond:
                    events.append(decode(bytes(sample.payload.to_bytes()), MapChanged))
                    cond.notify_all()

            sub = admin.declare_subscriber(KEYS.events, on_event)
            with site.session("knowledge-replica") as rep:
                # writes from the replica's identity are dropped by the router: no reply, nothing changes
                assert list(rep.get(KEYS.update, payload=_door_update(DoorState.CLOSED), timeout=5.0)) == []
                upd = "PREFIX t: <https://w3id.org/tosmnav/tosm#> DELETE WHERE { t:hingeddoor102 ?p ?o }"
                assert list(rep.get(KEYS.sparql_update, payload=upd.encode(), timeout=5.0)) == []
                # nor may it announce a revision to the planners and the other replicas
                rep.put(KEYS.events, encode(MapChanged(revision=FORGED, changes=(), source="forged")))
                # nor answer on the primary's keys
                forged = rep.declare_queryable(KEYS.update, lambda q: q.reply(KEYS.update, b"forged"))
                # ... while it reads as the replica does
                assert _door(rep, KEYS.sparql)[0] == ["ajar"]
                (r,) = list(admin.get(KEYS.update, payload=_door_update(DoorState.OPEN), timeout=30.0))
                assert r.ok is not None and r.ok.payload.to_bytes() != b"forged"
                after = decode(r.ok.payload.to_bytes(), UpdateAck).revision
                with cond:
                    assert cond.wait_for(lambda: any(e.revision == after for e in events), 30), events
                forged.undeclare()
            sub.undeclare()
            assert after == rev + 1 and not [e for e in events if e.revision == FORGED], events
            (primary,) = service_infos(admin, KEYS, "knowledge", timeout=10.0)
            assert primary.revision == after
            assert _door(reader, KEYS.sparql)[0] == ["open"]
            rows, _enc = _door(reader, f"{rk}?min_revision={after}")
            assert rows == ["open"]
            # a reader's client routes its on-demand reads to the replica (tokens and keys it may use)
            reads = ReplicaReads(reader, KEYS)
            try:
                assert reads.wait(1, 30)
                got = KnowledgeClient(reader, KEYS, timeout=30, replicas=reads).read("kirobot1", min_revision=after)
                assert got.key == replica_key(KEYS.namespace, info.instance, "ondemand/kirobot1")
                assert got.db.revision >= after
            finally:
                reads.undeclare()
        finally:
            code, out = stop(replica)
            assert code == 0, out[-2000:]
