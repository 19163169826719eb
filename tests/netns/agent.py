"""A client that runs INSIDE a network namespace for tests/netns and reports on stdout, one JSON
object per line (the test in the root namespace never touches namespace addresses itself).

    python -m tests.netns.agent updates --connect EP --count N     # stream map updates
    python -m tests.netns.agent boxes   --connect EP                 # which boxes the map holds
    python -m tests.netns.agent plans   --connect EP --robot R --goal G --count N
    python -m tests.netns.agent task    --connect EP --robot R --goal G [--task delivery --stuff S]
    python -m tests.netns.agent ready   --connect EP --service S [--count N]
"""

from __future__ import annotations

import argparse
import json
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


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("command", choices=("updates", "boxes", "plans", "task", "ready"))
    ap.add_argument("--connect", required=True)
    ap.add_argument("--count", type=int, default=1)
    ap.add_argument("--period", type=float, default=0.02)
    ap.add_argument("--robot", default="nrlab04_1")
    ap.add_argument("--goal", default="corridor21")
    ap.add_argument("--task", default="guidance", choices=[t.value for t in TaskKind])
    ap.add_argument("--stuff", default=None, help="delivery: what is picked up where the robot is")
    ap.add_argument("--service", default="knowledge")
    ap.add_argument("--timeout", type=float, default=60.0)
    a = ap.parse_args()
    settings = ZenohSettings(mode="client", connect=(a.connect,), lease_ms=2000,  # wait for the router
                             overrides=(("connect/exit_on_failure", "false"), ("connect/timeout_ms", "-1")))
    with open_session(settings) as s:
        globals()[a.command](s, a)
    return 0


if __name__ == "__main__":
    sys.exit(main())
