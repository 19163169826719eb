"""The secure site refuses who it must and lets the writers write (certificates made by the test).

A client without a certificate (mTLS) or with a wrong password (user/password) cannot open a
session; a read-only identity's map update is dropped by the router's ACL and changes nothing;
perception, gateway and admin can write; only admin may send SPARQL Update.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import zenoh

from schemas import ChangeKind, DoorState, MapChange, MapUpdate, UpdateAck, decode, encode
from tests.deploy.secure_site import KEYS, SecureSite
from tosmnav.deploy.certs import SiteCerts
from tosmnav.deploy.security import Auth

DOOR_Q = ("PREFIX t: <https://w3id.org/tosmnav/tosm#> "
          "SELECT ?s WHERE { GRAPH <urn:tosmnav:graph:asserted> { t:hingeddoor102 t:doorState ?s } }")


def _replies(s: Any, key: str, payload: bytes) -> list[Any]:
    return list(s.get(key, payload=payload, timeout=5.0))


def _door(s: Any) -> list[str]:
    (r,) = _replies(s, KEYS.sparql, DOOR_Q.encode())
    assert r.ok is not None
    return [b["s"]["value"] for b in json.loads(r.ok.payload.to_bytes())["results"]["bindings"]]


def _door_update(state: DoorState) -> bytes:
    return encode(MapUpdate(changes=(MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor102", state=state),),
                            source="test"))


def _refused(site: SecureSite, identity: str, **kw: Any) -> str:
    with pytest.raises(zenoh.ZError) as exc:
        with site.session(identity, **kw):
            pass
    return str(exc.value)


@pytest.mark.parametrize("auth", [Auth.MTLS, Auth.USRPWD])
def test_access_rules(tmp_path: Path, site_certs: SiteCerts, auth: Auth) -> None:
    site = SecureSite(tmp_path, auth, site_certs)
    with site.running():
        # nothing else gets in
        assert "Unable to connect" in _refused(site, "reader", with_cert=False)
        if auth is Auth.USRPWD:
            assert "Unable to connect" in _refused(site, "gateway", password="not-the-password")
        with site.session("reader") as reader:
            before = _door(reader)
            assert before  # the map has a door state to change
            # a read-only identity's writes are dropped by the router: no reply, nothing changes
            assert _replies(reader, KEYS.update, _door_update(DoorState.AJAR)) == []
            upd = "PREFIX t: <https://w3id.org/tosmnav/tosm#> DELETE WHERE { t:hingeddoor102 ?p ?o }"
            assert _replies(reader, KEYS.sparql_update, upd.encode()) == []
            assert _door(reader) == before
            # SPARQL Update text never passes the read key
            (r,) = _replies(reader, KEYS.sparql, upd.encode())
            assert r.err is not None and _door(reader) == before
        state = DoorState.AJAR if before != ["ajar"] else DoorState.CLOSED
        for writer in ("perception", "gateway"):
            with site.session(writer) as w:
                (r,) = _replies(w, KEYS.update, _door_update(state))
                assert r.ok is not None, r.err.payload.to_bytes()
                assert decode(r.ok.payload.to_bytes(), UpdateAck).applied == 1
                assert _door(w) == [state]
                # only admin may send SPARQL Update
                upd = f'PREFIX t: <https://w3id.org/tosmnav/tosm#> DELETE WHERE {{ t:hingeddoor102 t:doorState "{state}" }}'
                assert _replies(w, KEYS.sparql_update, upd.encode()) == []
                assert _door(w) == [state]
            state = DoorState(before[0])
        with site.session("admin") as admin:
            upd = ('PREFIX t: <https://w3id.org/tosmnav/tosm#> DELETE { t:hingeddoor102 t:doorState ?s } '
                   'INSERT { t:hingeddoor102 t:doorState "closed" } WHERE { t:hingeddoor102 t:doorState ?s }')
            (r,) = _replies(admin, KEYS.sparql_update, upd.encode())
            assert r.ok is not None and decode(r.ok.payload.to_bytes(), UpdateAck).applied == 2
            assert _door(admin) == ["closed"]


def test_every_authenticated_client_may_plan_and_see_who_is_alive(tmp_path: Path, site_certs: SiteCerts) -> None:
    from schemas import PlanReply, PlanRequest, TaskKind

    site = SecureSite(tmp_path, Auth.MTLS, site_certs)
    with site.running(("knowledge", "planner")), site.session("reader") as reader:
        req = PlanRequest(robot="nrlab04_1", task=TaskKind.GUIDANCE, goal="corridor21")
        (r,) = _replies(reader, KEYS.plan, encode(req))
        assert r.ok is not None
        reply = decode(r.ok.payload.to_bytes(), PlanReply)
        assert reply.behaviors, reply.reason
        alive = {str(t.ok.key_expr).split("/")[2] for t in reader.liveliness().get(KEYS.alive_all, timeout=3)}
        assert {"knowledge", "planner"} <= alive
        # but a reader cannot ask the knowledge service for a robot's database directly
        assert _replies(reader, KEYS.ondemand("nrlab04_1"), b"") == []
