"""Planner replicas under the secure site's ACL: two replicas (one `planner` identity) declare
their tokens on `planner/replica/**` and each robot's `planner/plan/<robot>` key, a reader asks a
robot's replica directly, and a `plan` on the shared key reaching the replica that does not own the
robot is forwarded to the owner (the planner may ask `planner/plan/*`): one answer per request."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import pytest
import zenoh

from schemas import PlanReply, PlanRequest, TaskKind, decode, encode
from services.common.client import request_plan
from services.common.matching import wait_queryable
from tests.deploy.secure_site import KEYS, SecureSite
from tests.system.procs import spawn, stop
from tosmnav.deploy.certs import SiteCerts
from tosmnav.deploy.security import Auth, acl

ROBOTS = ("kirobot1", "nrlab02_1", "nrlab04_1", "smartcookie1")


def _wait_replicas(session: Any, want: int, timeout: float = 60.0) -> None:
    live: set[str] = set()
    cond = threading.Condition()

    def on_token(s: Any) -> None:
        with cond:
            (live.add if s.kind == zenoh.SampleKind.PUT else live.discard)(str(s.key_expr))
            cond.notify_all()

    sub = session.liveliness().declare_subscriber(KEYS.planner_replica("*"), on_token, history=True)
    try:
        with cond:
            assert cond.wait_for(lambda: len(live) == want, timeout), live
    finally:
        sub.undeclare()


def test_planner_rules_cover_replicas() -> None:
    rules = {r["id"]: r for r in acl("tosm", Auth.MTLS)["rules"]}
    assert "tosm/planner/plan/*" in rules["planner_serve_in"]["key_exprs"]
    assert "tosm/planner/plan/*" in rules["planner_ask_in"]["key_exprs"]  # the forward of a shared `plan`
    assert rules["planner_replica_token"]["key_exprs"] == ["tosm/planner/replica/**"]
    for who in ("reader", "gateway", "dispatcher"):
        assert {"tosm/planner/plan", "tosm/planner/plan/*"} <= set(rules[f"{who}_ask_in"]["key_exprs"]), who
    # nobody else may serve a robot's plans or pose as a replica
    others = [r for r in rules.values() if not r["id"].startswith(("planner_", "admin_", "router_"))]
    assert not [r["id"] for r in others if "declare_queryable" in r["messages"]
                and any(k.startswith("tosm/planner") for k in r["key_exprs"])]
    assert not [r["id"] for r in others if "liveliness_token" in r["messages"] and r["flows"] == ["ingress"]
                and any(k.startswith("tosm/planner") for k in r["key_exprs"])]


@pytest.mark.parametrize("auth", [Auth.MTLS])
def test_replicas_serve_a_reader_by_robot(tmp_path: Path, site_certs: SiteCerts, auth: Auth) -> None:
    site = SecureSite(tmp_path, auth, site_certs)
    with site.running(("knowledge", "planner")), site.session("admin") as admin, site.session("reader") as reader:
        second = spawn("planner", "--config", str(site.confs / "planner.json5"))
        try:
            _wait_replicas(admin, 2)
            for robot in ROBOTS:
                wait_queryable(admin, KEYS.plan_robot(robot), timeout=60.0)
            for robot in ROBOTS:
                req = PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal="corridor11"
                                  if robot != "smartcookie1" else "road17")
                (direct,) = list(reader.get(KEYS.plan_robot(robot), payload=encode(req), timeout=30.0))
                assert direct.ok is not None, direct.err.payload.to_bytes()
                assert decode(direct.ok.payload.to_bytes(), PlanReply).robot == robot
                for _ in range(3):  # on the shared key, whichever replica gets it: one answer
                    replies = list(reader.get(KEYS.plan, payload=encode(req), timeout=30.0))
                    assert len(replies) == 1 and replies[0].ok is not None, \
                        [bytes(r.err.payload.to_bytes()) for r in replies if r.err is not None]
                rep = request_plan(reader, KEYS, req, 30.0)
                assert rep.robot == robot and rep.status.value.startswith("solved"), rep.reason
        finally:
            code, out = stop(second)
            assert code == 0, out[-2000:]
