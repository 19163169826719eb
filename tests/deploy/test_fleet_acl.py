"""The fleet keys under the secure site's ACL: an operator submits, cancels and allocates, a
reader lists the tasks and follows their events but cannot change them, and the dispatcher (a
client of the TLS router like the other services) reaches the planner and the knowledge service."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import pytest

from schemas import TaskKind, decode, encode
from schemas.fleet import (
    AllocateReply,
    AllocateRequest,
    FleetCancelReply,
    FleetCancelRequest,
    FleetEvent,
    SubmitReply,
    SubmitRequest,
    TaskList,
    fleet_key,
)
from tests.deploy.secure_site import KEYS, SecureSite
from tosmnav.deploy.certs import SiteCerts
from tosmnav.deploy.security import Auth

NS = KEYS.namespace


def _replies(s: Any, key: str, payload: bytes) -> list[Any]:
    return list(s.get(key, payload=payload, timeout=5.0))


def _ok(s: Any, leaf: str, payload: bytes) -> bytes:
    (r,) = _replies(s, fleet_key(NS, leaf), payload)
    assert r.ok is not None, r.err.payload.to_bytes()
    return bytes(r.ok.payload.to_bytes())


@pytest.mark.parametrize("auth", [Auth.MTLS, Auth.USRPWD])
def test_operators_submit_readers_follow(tmp_path: Path, site_certs: SiteCerts, auth: Auth) -> None:
    site = SecureSite(tmp_path, auth, site_certs)
    task = SubmitRequest(task=TaskKind.GUIDANCE, goal="corridor21", id="acl-1")
    with site.running(("knowledge", "planner", "dispatcher")), site.session("reader") as reader, \
            site.session("operator") as op:
        events: list[FleetEvent] = []
        seen = threading.Event()

        def on_event(s: Any) -> None:
            events.append(decode(s.payload.to_bytes(), FleetEvent))
            seen.set()

        sub = reader.declare_subscriber(f"{NS}/fleet/events/**", on_event)
        # a reader's writes are dropped by the router: no reply, no task
        assert _replies(reader, fleet_key(NS, "submit"), encode(task)) == []
        assert decode(_ok(reader, "tasks", b""), TaskList).tasks == ()
        rep = decode(_ok(op, "submit", encode(task)), SubmitReply)
        assert rep.task_id
        # no gateway runs: the robots are known from the map (the dispatcher asked the knowledge
        # service) and each was planned (it asked the planner): the task waits for one of them
        assert rep.candidates and any(c.duration is not None for c in rep.candidates), rep.reason
        assert seen.wait(15.0)  # the reader follows the task's events
        assert events[0].task_id == rep.task_id
        listed = decode(_ok(reader, "tasks", b""), TaskList)
        assert [t.task_id for t in listed.tasks] == [rep.task_id]
        assert _replies(reader, fleet_key(NS, "cancel"), encode(FleetCancelRequest(task_id=rep.task_id))) == []
        assert _replies(reader, fleet_key(NS, "allocate"), encode(AllocateRequest(tasks=(task,)))) == []
        plan = decode(_ok(op, "allocate", encode(AllocateRequest(tasks=(task,)))), AllocateReply)
        assert plan.objective
        gone = decode(_ok(op, "cancel", encode(FleetCancelRequest(task_id=rep.task_id))), FleetCancelReply)
        assert gone.cancelled, gone.reason
        sub.undeclare()
