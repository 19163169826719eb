"""A client that runs INSIDE a network namespace for tests/netns and reports on stdout, one JSON
object per line (the test in the root namespace never touches namespace addresses itself).

    python -m tests.netns.agent updates --connect EP --count N     # stream map updates
    python -m tests.netns.agent boxes   --connect EP                 # which boxes the map holds
    python -m tests.netns.agent plans   --connect EP --robot R --goal G --count N
    python -m tests.netns.agent task    --connect EP --robot R --goal G [--task delivery --stuff S]
    python -m tests.netns.agent ready   --connect EP --service S [--count N]
    python -m tests.netns.agent reads   --connect EP --duration S --count K   # reads over K replicas, with writes
    python -m tests.netns.agent replica --connect EP --instance I              # one replica's status and a read
    python -m tests.netns.agent owners  --connect EP --count K                 # who serves each robot's plans
    python -m tests.netns.agent robotplans --connect EP --duration S          # plans for each robot in turn
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from typing import Any

import zenoh

from schemas import (
    ChangeKind,
    ErrorReply,
    Keys,
    MapChange,
    MapUpdate,
    PlanReply,
    PlanRequest,
    TaskKind,
    TosmError,
    UpdateAck,
    decode,
    encode,
)
from services.common.bus import msgpack_encoding
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings

KEYS = Keys("tosm")
BOXES_Q = "PREFIX t: <https://w3id.org/tosmnav/tosm#> SELECT ?b WHERE { ?b a t:Box ; t:isInsideOf t:road1 }"


_SAY = threading.Lock()


def say(**fields: Any) -> None:
    """One JSON line, whole: Zenoh callbacks print from their own threads, and print() writes the
    text and the newline separately, so two unguarded prints can run into one unreadable line."""
    line = json.dumps(fields) + "\n"
    with _SAY:
        sys.stdout.write(line)
        sys.stdout.flush()


def _get(s: Any, key: str, payload: bytes, enc: str, timeout: float) -> tuple[str, Any]:
    for r in s.get(key, payload=payload, encoding=zenoh.Encoding(enc), timeout=timeout):
        if r.ok is not None:
            return "ok", (r.ok.payload.to_bytes(), str(r.replier_id) if r.replier_id else "")
        raw = r.err.payload.to_bytes()
        try:
            return "err", decode(raw, ErrorReply).message
        except TosmError:
            return "err", raw[:200].decode(errors="replace")
    return "none", None


def updates(s: Any, a: argparse.Namespace) -> None:
    for i in range(a.count):
        name = f"nsbox{i}"
        upd = MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=name, object_class="Box",
                                           place="road1", x=0.0, y=0.0),), source="netns-test")
        kind, val = _get(s, KEYS.update, encode(upd), msgpack_encoding(MapUpdate.TYPE), 3.0)
        if kind == "ok":
            say(acked=name, revision=decode(val[0], UpdateAck).revision)
        else:
            say(unacked=name, why=kind, detail=str(val)[:200])
        time.sleep(a.period)  # a steady stream, not a synchronisation
    say(done=True)


def boxes(s: Any, _a: argparse.Namespace) -> None:
    kind, val = _get(s, KEYS.sparql, BOXES_Q.encode(), "application/sparql-query", 10.0)
    rows = json.loads(val[0])["results"]["bindings"] if kind == "ok" else []
    say(ok=kind == "ok", boxes=sorted(b["b"]["value"].rsplit("#", 1)[1] for b in rows))


def plans(s: Any, a: argparse.Namespace) -> None:
    req = PlanRequest(robot=a.robot, task=TaskKind.GUIDANCE, goal=a.goal)
    for i in range(a.count):
        t0 = time.perf_counter()
        kind, val = _get(s, KEYS.plan, encode(req), msgpack_encoding(PlanRequest.TYPE), 5.0)
        ms = round((time.perf_counter() - t0) * 1e3, 1)
        if kind == "ok":
            rep = decode(val[0], PlanReply)
            say(i=i, ok=True, replier=val[1].split("zid: ")[-1].split(",")[0], status=rep.status.value, behaviors=len(rep.behaviors), ms=ms)
        else:
            say(i=i, ok=False, why=kind, detail=str(val)[:200], ms=ms)
        time.sleep(a.period)
    say(done=True)


def task(s: Any, a: argparse.Namespace) -> None:
    from schemas.robot import TaskEvent, TaskReply

    done = threading.Event()

    def on_event(sample: Any) -> None:
        e = decode(sample.payload.to_bytes(), TaskEvent)
        out: dict[str, Any] = {"event": e.kind.value, "task": e.task_id, "reason": e.reason, "status": e.status, "final": e.final,
               "behavior": list(e.behavior) if e.behavior else None}
        if e.result is not None:
            out.update(outcome=e.result.outcome.value, place=e.result.place, replans=e.result.replans)
        say(**out)
        if e.final:
            done.set()

    sub = s.declare_subscriber(KEYS.robot(a.robot, "events"), on_event)
    req = PlanRequest(robot=a.robot, task=TaskKind(a.task), goal=a.goal, stuff=a.stuff)
    # Every gateway declares <ns>/robot/*/task, so ask all of them and keep the one that drives the
    # robot (issue for the gateway: declare one key per robot it drives, then one answer suffices).
    replies = [decode(r.ok.payload.to_bytes(), TaskReply)
               for r in s.get(KEYS.robot(a.robot, "task"), payload=encode(req), target=zenoh.QueryTarget.ALL,
                              consolidation=zenoh.ConsolidationMode.NONE,
                              encoding=zenoh.Encoding(msgpack_encoding(PlanRequest.TYPE)), timeout=30.0)
               if r.ok is not None]
    if not replies:
        say(accepted=False, why="none", detail="no gateway answered")
    else:
        rep = next((r for r in replies if r.accepted), replies[0])
        say(accepted=rep.accepted, reason=rep.reason, task=rep.task_id)
        if rep.accepted:
            say(finished=done.wait(a.timeout))
    sub.undeclare()


def ready(s: Any, a: argparse.Namespace) -> None:
    seen: set[str] = set()
    ok = threading.Event()

    def on_token(sample: Any) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            seen.add(str(sample.key_expr))
            if len(seen) >= a.count:
                ok.set()

    sub = s.liveliness().declare_subscriber(f"{KEYS.namespace}/alive/{a.service}/*", on_token, history=True)
    say(ready=ok.wait(a.timeout), tokens=sorted(seen))
    sub.undeclare()


class CountingSession:
    """The real session, asked with consolidation off: every reply of every query is kept and
    counted (a read answered twice would show here, where the first-reply client hides it)."""

    def __init__(self, session: Any) -> None:
        self.session = session
        self.counts: list[tuple[str, int]] = []

    def get(self, key: str, **kw: Any) -> Any:
        got = list(self.session.get(key, consolidation=zenoh.ConsolidationMode.NONE, **kw))
        self.counts.append((key, sum(1 for r in got if r.ok is not None)))
        return iter(got)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.session, name)


ROBOTS = ("kirobot1", "nrlab02_1", "nrlab04_1", "smartcookie1")


def reads(s: Any, a: argparse.Namespace) -> None:
    """On-demand reads through `KnowledgeClient(replicas=...)`, cycling over the robots, with a map
    update through the same client every `--write-every` reads: each read says which key answered,
    its revision, the newest ack before it and how many replies each of its queries got."""
    from schemas import ErrorCode
    from services.common.client import KnowledgeClient
    from services.common.replica_reads import ReplicaReads

    counting = CountingSession(s)
    replicas = ReplicaReads(s, KEYS)
    client = KnowledgeClient(counting, KEYS, timeout=a.read_timeout, replicas=replicas)
    say(replicas=replicas.wait(a.count, a.timeout), live=list(replicas.live()))
    acked = 0
    end = time.monotonic() + a.duration
    i = 0
    while time.monotonic() < end and not (a.until_file and os.path.exists(a.until_file)):
        if a.write_every and i % a.write_every == 0:
            try:
                ack = client.update(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=f"rdbox{i}",
                                                                 object_class="Box", place="road1", x=0.0, y=0.0),),
                                              source="netns-reads"))
                acked = ack.revision
                say(acked=ack.revision)
            except TosmError as exc:
                say(unacked=i, why=exc.code.value)
        robot = ROBOTS[i % len(ROBOTS)]
        tried = replicas.choose(robot) or "primary"
        before = len(counting.counts)
        t0 = time.perf_counter()
        try:
            got = client.read(robot)
            inst = got.key.split("/")[-3] if "/replica/" in got.key else "primary"
            say(i=i, ok=True, robot=robot, instance=inst, revision=got.db.revision, floor=acked,
                replies=[n for _k, n in counting.counts[before:]], ms=round((time.perf_counter() - t0) * 1e3, 1),
                t=time.monotonic())
        except TosmError as exc:
            say(i=i, ok=False, robot=robot, tried=tried, why=exc.code.value, detail=exc.message[:160],
                replies=[n for _k, n in counting.counts[before:]], t=time.monotonic(),
                timeout=exc.code is ErrorCode.TIMEOUT)
        i += 1
        time.sleep(a.period)  # a steady stream, not a synchronisation
    replicas.undeclare()
    say(done=True, reads=i)


def replica(s: Any, a: argparse.Namespace) -> None:
    """One read of a replica at the primary's revision, then the replica's own status."""
    from schemas import OnDemandDatabase, OnDemandRequest
    from schemas.replica import ReplicaStatus, replica_key
    from services.common.client import service_infos

    primary = max(i.revision for i in service_infos(s, KEYS, "knowledge", timeout=5.0))
    req = OnDemandRequest(robot=a.robot, min_revision=primary)
    kind2, val2 = _get(s, replica_key(KEYS.namespace, a.instance, f"ondemand/{a.robot}"), encode(req),
                       msgpack_encoding(OnDemandRequest.TYPE), 10.0)
    db = decode(val2[0], OnDemandDatabase) if kind2 == "ok" else None
    kind, val = _get(s, replica_key(KEYS.namespace, a.instance, "status"), b"", "application/msgpack", 10.0)
    status = decode(val[0], ReplicaStatus) if kind == "ok" else None
    say(primary=primary, status=None if status is None else {"revision": status.revision, "catch_ups": status.catch_ups,
        "applied": status.applied, "forwarded": status.forwarded},
        read=None if db is None else db.revision, read_error=None if kind2 == "ok" else str(val2)[:200])


def owners(s: Any, a: argparse.Namespace) -> None:
    """The live planner replicas and, for each robot, the zid of the replica that answers its
    `plan/<robot>` (its owner) and whether the shared `plan` got one answer."""
    seen: set[str] = set()
    cond = threading.Condition()

    def on_token(sample: Any) -> None:
        with cond:
            (seen.add if sample.kind == zenoh.SampleKind.PUT else seen.discard)(str(sample.key_expr).rsplit("/", 1)[-1])
            cond.notify_all()

    sub = s.liveliness().declare_subscriber(KEYS.planner_replica("*"), on_token, history=True)
    with cond:
        cond.wait_for(lambda: len(seen) >= a.count, a.timeout)
    out: dict[str, Any] = {}
    for robot in ROBOTS:
        req = PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal="road17" if robot == "smartcookie1" else a.goal)
        got = list(s.get(KEYS.plan_robot(robot), payload=encode(req), consolidation=zenoh.ConsolidationMode.NONE,
                         encoding=zenoh.Encoding(msgpack_encoding(PlanRequest.TYPE)), timeout=30.0))
        shared = list(s.get(KEYS.plan, payload=encode(req), consolidation=zenoh.ConsolidationMode.NONE,
                            encoding=zenoh.Encoding(msgpack_encoding(PlanRequest.TYPE)), timeout=30.0))
        ok = [r for r in got if r.ok is not None]
        out[robot] = {"replies": len(got), "shared_replies": len(shared),
                      "shared_ok": sum(1 for r in shared if r.ok is not None),
                      "replier": str(ok[0].replier_id).split("zid: ")[-1].split(",")[0] if ok and ok[0].replier_id else "",
                      "status": decode(ok[0].ok.payload.to_bytes(), PlanReply).status.value if ok else ""}
    sub.undeclare()
    say(replicas=sorted(seen), robots=out)


def robotplans(s: Any, a: argparse.Namespace) -> None:
    """Guidance plans for each robot in turn, one at a time, until `--until-file` exists, asked as
    services.common.client.request_plan asks: on `plan/<robot>` (its owner's key), and on the
    shared `plan` when no replica declares the robot right now. Each line says which key answered
    ("robot" or "shared"), which replica replied (zid: on the robot key, the owner), how many
    replies each query got (ConsolidationMode.NONE would show a second one) and when (monotonic)."""
    enc = zenoh.Encoding(msgpack_encoding(PlanRequest.TYPE))
    end = time.monotonic() + a.duration
    i = 0
    while time.monotonic() < end and not (a.until_file and os.path.exists(a.until_file)):
        robot = ROBOTS[i % len(ROBOTS)]
        req = PlanRequest(robot=robot, task=TaskKind.GUIDANCE, goal="road17" if robot == "smartcookie1" else a.goal,
                          request_id=f"rp{i}")
        t0 = time.perf_counter()
        counts: list[int] = []
        ok: list[Any] = []
        via = ""
        for name, key in (("robot", KEYS.plan_robot(robot)), ("shared", KEYS.plan)):
            via = name
            got = list(s.get(key, payload=encode(req), encoding=enc, timeout=a.read_timeout,
                             consolidation=zenoh.ConsolidationMode.NONE))
            counts.append(len(got))
            ok = [r for r in got if r.ok is not None]
            if got:  # an answer (or an error) from the key: no fall-back
                break
        base = dict(i=i, robot=robot, replies=counts, via=via, ms=round((time.perf_counter() - t0) * 1e3, 1),
                    t=time.monotonic())
        if ok:
            rep = decode(ok[0].ok.payload.to_bytes(), PlanReply)
            say(**base, ok=True, status=rep.status.value,
                replier=str(ok[0].replier_id).split("zid: ")[-1].split(",")[0] if ok[0].replier_id else "")
        else:
            say(**base, ok=False, why="error reply" if counts[-1] else "no reply")
        i += 1
        time.sleep(a.period)  # a steady stream, not a synchronisation
    say(done=True, plans=i)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("command", choices=("updates", "boxes", "plans", "task", "ready", "reads", "replica", "owners",
                                           "robotplans"))
    ap.add_argument("--connect", required=True)
    ap.add_argument("--count", type=int, default=1)
    ap.add_argument("--period", type=float, default=0.02)
    ap.add_argument("--robot", default="nrlab04_1")
    ap.add_argument("--goal", default="corridor21")
    ap.add_argument("--task", default="guidance", choices=[t.value for t in TaskKind])
    ap.add_argument("--stuff", default=None, help="delivery: what is picked up where the robot is")
    ap.add_argument("--service", default="knowledge")
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--duration", type=float, default=60.0, help="reads, robotplans: seconds to ask for")
    ap.add_argument("--until-file", default="", help="reads, robotplans: stop when this file exists (or after --duration)")
    ap.add_argument("--read-timeout", type=float, default=4.0, help="reads, robotplans: seconds one request may take")
    ap.add_argument("--write-every", type=int, default=10, help="reads: a map update every N reads (0: none)")
    ap.add_argument("--instance", default="", help="replica: the replica's instance")
    a = ap.parse_args()
    settings = ZenohSettings(mode="client", connect=(a.connect,), lease_ms=2000,  # wait for the router
                             overrides=(("connect/exit_on_failure", "false"), ("connect/timeout_ms", "-1")))
    with open_session(settings) as s:
        globals()[a.command](s, a)
    return 0


if __name__ == "__main__":
    sys.exit(main())
