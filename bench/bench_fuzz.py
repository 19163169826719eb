"""Hostile input: thousands of malformed payloads to every key of a running site.

    python -m bench.bench_fuzz [--quick] [--seed N]

Starts knowledge, planner and (when `tosmnav gateway` exists) the robot gateway as processes on
loopback, takes a full CONSTRUCT dump of the store and its revision, then sends random bytes,
wrong types, huge values, unknown robots and places, invalid SPARQL, SPARQL injection in names
and contradictory map updates to every key. Each must get an error reply (a decodable
`tosm.ErrorReply`) or a refusal (a PlanReply / TaskReply / WorldAck that says no, with a reason);
no process may die and the dump and revision must be unchanged afterwards.

Then the hostile SPARQL of bench/abuse_cases.py (deep nesting, queries that ran for minutes,
SERVICE and LOAD), each of which must get its error reply within the time limit, and a plan
request beside the worst of them, answered in under a second.

Not sent (they are legitimate writes, not hostile input): a valid update, a PlanRequest with
`assigned_at` for a known robot (it records the task time, Rules 2–3), a valid task to a robot.
"""

from __future__ import annotations

import argparse
import collections
import json
import random
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from bench import progress
from schemas import (
    ErrorReply,
    Keys,
    MapChange,
    MapUpdate,
    OnDemandRequest,
    PlanReply,
    PlanRequest,
    TaskKind,
    TosmError,
    decode,
    encode,
)
from schemas.codec import pack, to_wire
from schemas.messages import ChangeKind, DoorState, PlanStatus

__all__ = ["run", "fuzz", "dump", "cases", "report", "FuzzReport", "INJECTIONS"]

INJECTIONS = ("corridor11> } ; DROP ALL ; #", "x> <y> <z> } INSERT DATA { <a> <b> <c> } #",
              'corridor11" ; DELETE WHERE { ?s ?p ?o } #', "corridor11\n} CLEAR ALL", "*", "**", "$*", "a/b", "@x",
              "", " ", "é" * 50, "\x00", "corridor11?x=1")
KNOWN_ROBOTS = ("nrlab04_1", "kirobot1", "smartcookie1", "nrlab02_1")
KNOWN_PLACES = ("corridor11", "corridor21", "road3", "hingeddoor102", "building1", "room118")
DUMP_Q = "CONSTRUCT { ?s ?p ?o } WHERE { { ?s ?p ?o } UNION { GRAPH ?g { ?s ?p ?o } } }"
SPARQL = "application/sparql-query"
MP = "application/msgpack"
DUMP_ATTEMPTS = 5  # the fuzz site's SPARQL time limit is short; a full dump may overrun it under load


@dataclass
class FuzzReport:
    sent: int = 0
    by_outcome: dict[str, int] = field(default_factory=lambda: collections.defaultdict(int))
    by_key: dict[str, int] = field(default_factory=lambda: collections.defaultdict(int))
    violations: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {"sent": self.sent, "outcomes": dict(self.by_outcome), "keys": dict(self.by_key),
                "violations": self.violations[:50], "violation_count": len(self.violations),
                "seconds": round(self.seconds, 2), "per_s": round(self.sent / self.seconds, 1) if self.seconds else 0}


# ---------------------------------------------------------------------------------------- payloads
def _name(rng: random.Random) -> str:
    pick = rng.random()
    if pick < 0.35:
        return rng.choice(INJECTIONS)
    if pick < 0.55:
        return rng.choice(KNOWN_PLACES + KNOWN_ROBOTS)
    if pick < 0.65:
        return "x" * rng.choice((1000, 70_000))
    return "".join(rng.choice("abcdefghijklmnopqrstuvwxyz0123456789_.-") for _ in range(rng.randint(1, 24)))


def _junk(rng: random.Random, depth: int = 0) -> Any:
    pick = rng.randrange(9 if depth < 3 else 6)
    return [lambda: None, lambda: rng.randint(-2**63, 2**64 - 1), lambda: rng.random() * 1e308,
            lambda: _name(rng), lambda: bool(rng.getrandbits(1)), lambda: rng.randbytes(rng.randint(0, 64)),
            lambda: [_junk(rng, depth + 1) for _ in range(rng.randint(0, 5))],
            lambda: {_name(rng): _junk(rng, depth + 1) for _ in range(rng.randint(0, 5))},
            lambda: {"_type": rng.choice(("tosm.PlanRequest", "tosm.MapUpdate", "tosm.ErrorReply", "x")),
                     "_v": rng.choice((1, 2, -1, "1")), **{_name(rng): _junk(rng, depth + 1) for _ in range(3)}}][pick]()


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    return "list" if isinstance(v, (list, tuple)) else type(v).__name__


def _wrong_typed(rng: random.Random, msg: Any) -> bytes:
    """A valid message's wire map with one set field replaced by junk of another type (never None,
    never the same kind of value: that could make a legitimate request, e.g. a real task)."""
    wire = to_wire(msg)
    fields = [k for k in wire if not k.startswith("_") and wire[k] is not None]
    key = rng.choice(fields)
    while True:
        junk = _junk(rng)
        if junk is not None and _kind(junk) != _kind(wire[key]):
            break
    wire[key] = junk
    return pack(wire)


def _bad_change(rng: random.Random) -> MapChange:
    """A change the knowledge service must refuse: unknown names, contradictions, out-of-range values."""
    k = rng.choice(list(ChangeKind))
    unknown = "".join(rng.choice("qwxz") for _ in range(8)) + "9"
    choices = [
        MapChange(kind=k, subject=rng.choice(INJECTIONS)),
        MapChange(kind=k, subject=unknown, place=unknown),
        MapChange(kind=ChangeKind.OBJECT_ADDED, subject="hingeddoor102", object_class="Box", place="corridor11",
                  x=0.0, y=0.0),  # exists already
        MapChange(kind=ChangeKind.OBJECT_ADDED, subject=unknown, object_class=rng.choice(INJECTIONS),
                  place="corridor11", x=0.0, y=0.0),
        MapChange(kind=ChangeKind.OBJECT_ADDED, subject=unknown, object_class="Box", x=1e9, y=-1e9),
        MapChange(kind=ChangeKind.OBJECT_ADDED, subject=unknown, object_class="Box", place=rng.choice(INJECTIONS),
                  x=0.0, y=0.0),
        MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor102",
                  state=rng.choice(("wide", "", INJECTIONS[0]))),  # type: ignore[arg-type]  # not a door state
        MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor102", state=DoorState.OPEN, confidence=rng.choice((-1.0, 7.0))),
        MapChange(kind=ChangeKind.DOOR_STATE, subject="corridor11", state=DoorState.OPEN),  # not a door
        MapChange(kind=ChangeKind.PLACE_BLOCKED, subject="building1"),  # not a leaf place
        MapChange(kind=ChangeKind.ROBOT_LOCATED, subject="nrlab04_1", place=rng.choice(("building1", unknown))),
        MapChange(kind=ChangeKind.ROBOT_LOCATED, subject="nrlab04_1"),
        MapChange(kind=ChangeKind.TASK_ASSIGNED, subject="nrlab04_1", value=rng.choice((-1.0, 25.0, None))),
        MapChange(kind=ChangeKind.CONNECTION_REMOVED, subject="corridor11", place="road3"),  # not connected
        MapChange(kind=ChangeKind.OBJECT_REIDENTIFIED, subject="hingeddoor102", new_name="hingeddoor103"),
        MapChange(kind=ChangeKind.OBJECT_MOVED, subject="hingeddoor102"),
    ]
    return rng.choice(choices)


def _good_change() -> MapChange:
    return MapChange(kind=ChangeKind.DOOR_STATE, subject="hingeddoor103", state=DoorState.AJAR)


def cases(rng: random.Random, keys: Keys, gateway: bool) -> Iterator[tuple[str, bytes, str, str]]:
    """Endless (key, payload, encoding, category) tuples, each of them hostile."""
    robots = [*KNOWN_ROBOTS, "r2d2", *INJECTIONS[:3]]
    while True:
        cat = rng.choice(("bytes", "wrong_type", "huge", "unknown", "sparql", "update", "injection"))
        target = rng.choice(("sparql", "sparql_update", "update", "ondemand", "plan", "plan", "update",
                             *(("task", "cancel", "world") if gateway else ())))
        robot = rng.choice(robots)
        if target == "ondemand":
            key = keys.ondemand(rng.choice(("r2d2", "nobody", "ghost-7")))
        elif target in ("task", "cancel"):
            key = keys.robot(rng.choice(("r2d2", "ghost-7", *KNOWN_ROBOTS)), target)
        elif target == "world":
            key = f"{keys.namespace}/world/events"
        else:
            key = getattr(keys, target)
        if cat == "bytes":
            yield key, rng.randbytes(rng.randint(0, 3000)), rng.choice((MP, SPARQL, "")), cat
        elif cat == "huge":
            big = rng.choice((b"x" * (9 << 20), pack({"_type": "tosm.PlanRequest", "_v": 1, "robot": "a" * (2 << 20),
                                                      "task": "guidance"}),
                              encode(MapUpdate(changes=(_good_change(),) * 10_001)),
                              ("SELECT * WHERE { " + "?s ?p ?o . " * 120_000 + "}").encode()))
            yield key, big, MP, cat
        elif cat == "sparql" or target in ("sparql", "sparql_update"):
            text = rng.choice(("SELEC ?x WHERE {", "DROP ALL", "CLEAR GRAPH <urn:tosmnav:graph:asserted>",
                               "INSERT DATA { <a> <b> <c> }", f"SELECT * WHERE {{ <{INJECTIONS[0]}> ?p ?o }}",
                               "DELETE WHERE { ?s ?p ?o ", "LOAD <http://example.org/x>", rng.choice(INJECTIONS),
                               "PREFIX : <x> SELECT * { ?s :p \"unterminated }"))
            # read key: updates are invalid there; update key: only syntax errors (a valid one would write)
            if target == "sparql_update":
                text = text.replace("DROP ALL", "DROP ALLX").replace("INSERT DATA {", "INSERT DATA {{")
                text = text.replace("CLEAR GRAPH", "CLEAR GRAF") + " }}}"
            yield key, text.encode(errors="replace"), SPARQL, "sparql"
        elif target == "update" or cat == "update":
            changes = [_bad_change(rng) for _ in range(rng.randint(1, 3))]
            if rng.random() < 0.3:
                changes.insert(0, _good_change())  # one bad change must reject the whole batch
            upd = MapUpdate(changes=tuple(changes), source=_name(rng)[:100])
            payload = _wrong_typed(rng, upd) if cat == "wrong_type" else encode(upd)
            yield keys.update, payload, MP, "update"
        elif target in ("plan", "task"):
            if target == "task" and cat not in ("wrong_type", "bytes"):
                key = keys.robot(rng.choice(("r2d2", "ghost-7")), "task")  # a known robot's task is a real task
            known = robot in KNOWN_ROBOTS
            req = PlanRequest(robot=robot if cat != "unknown" else "r2d2", task=rng.choice(list(TaskKind)),
                              goal=rng.choice(INJECTIONS) if cat == "injection" else "nowhere" + _name(rng)[:30],
                              stuff=rng.choice((None, _name(rng)[:80])), pickup=rng.choice((None, "lobby9")),
                              places=tuple(_name(rng)[:80] for _ in range(rng.randint(0, 3))),
                              region=rng.choice((None, _name(rng)[:80])), start=rng.choice((None, INJECTIONS[0])),
                              assigned_at=None if known else rng.choice((None, 9.0, -5.0, 1e300)),
                              backend=rng.choice(("tosm", "tosm", "kairos", INJECTIONS[0])),
                              blocked=tuple(rng.choice(INJECTIONS) for _ in range(rng.randint(0, 2))))
            payload = _wrong_typed(rng, req) if cat == "wrong_type" else encode(req)
            yield key, payload, MP, cat
        elif target == "ondemand":
            msg = OnDemandRequest(robot=robot, assigned_at=rng.choice((None, 30.0)))
            yield key, _wrong_typed(rng, msg) if cat == "wrong_type" else encode(msg), MP, cat
        else:
            yield key, pack(_junk(rng)), MP, cat


# ---------------------------------------------------------------------------------------- checks
def _refusal(key: str, payload: bytes) -> str | None:
    """None if an ok-reply says no (with a reason); else what is wrong with it."""
    if key.endswith("/planner/plan"):
        r = decode(payload, PlanReply)
        if r.status in (PlanStatus.REFUSED, PlanStatus.ERROR, PlanStatus.UNSOLVABLE) and r.reason:
            return None
        return f"plan answered {r.status.value} with reason {r.reason!r}"
    if key.endswith("/task") or key.endswith("/cancel"):
        from schemas.robot import TaskReply

        t = decode(payload, TaskReply)
        return None if not t.accepted and t.reason else f"task reply accepted={t.accepted} reason={t.reason!r}"
    if key.endswith("/world/events"):
        from schemas.robot import WorldAck

        w = decode(payload, WorldAck)
        return None if not w.applied and w.reason else f"world event applied={w.applied}"
    return f"success reply {payload[:120]!r}"


def fuzz(session: Any, keys: Keys, n: int, *, seed: int = 0, gateway: bool = False,
         timeout: float = 15.0) -> FuzzReport:
    import zenoh

    rng = random.Random(seed)
    rep = FuzzReport()
    t0 = time.perf_counter()
    progress.total(n)
    for key, payload, enc, cat in cases(rng, keys, gateway):
        if rep.sent >= n:
            break
        progress.step(f"{cat} on {key}")
        rep.sent += 1
        label = key.split("/", 1)[1]
        label = label if not label.startswith(("robot/", "knowledge/ondemand/")) else label.rsplit("/", 1)[0] + "/*"
        rep.by_key[label] += 1
        kw: dict[str, Any] = {"payload": payload, "timeout": timeout}
        if enc:
            kw["encoding"] = zenoh.Encoding(enc)
        replies = list(session.get(key, **kw))
        what = f"{cat} -> {key} {payload[:60]!r}"
        if len(replies) != 1:
            rep.by_outcome["no_reply" if not replies else "many_replies"] += 1
            rep.violations.append(f"{len(replies)} replies: {what}")
            continue
        r = replies[0]
        if r.err is not None:
            try:
                err = decode(r.err.payload.to_bytes(), ErrorReply)
            except TosmError:
                rep.by_outcome["undecodable_error"] += 1
                rep.violations.append(f"error reply is not a tosm.ErrorReply ({r.err.payload.to_bytes()[:80]!r}): {what}")
                continue
            rep.by_outcome[f"error:{err.code.value}"] += 1
            continue
        try:
            problem = _refusal(key, r.ok.payload.to_bytes())
        except TosmError as exc:
            problem = f"undecodable ok reply: {exc.message}"
        if problem is None:
            rep.by_outcome["refused"] += 1
        else:
            rep.by_outcome["accepted"] += 1
            rep.violations.append(f"{problem}: {what}")
    rep.seconds = time.perf_counter() - t0
    return rep


def dump(session: Any, keys: Keys) -> tuple[frozenset[str], int]:
    """Every stored triple (N-Triples lines, all graphs) and the knowledge service's revision."""
    import zenoh

    from schemas import ErrorCode, ErrorReply, ServiceInfo

    for _attempt in range(DUMP_ATTEMPTS):
        (r,) = list(session.get(keys.sparql, payload=DUMP_Q.encode(), encoding=zenoh.Encoding(SPARQL), timeout=30))
        if r.ok is not None:
            break
        err = decode(r.err.payload.to_bytes(), ErrorReply)
        if err.code is not ErrorCode.TIMEOUT:  # the site's short time limit, on a loaded machine: ask again
            raise RuntimeError(f"the dump of every triple was refused: {err.code.value}: {err.message}")
    else:
        raise RuntimeError(f"the dump of every triple overran the time limit {DUMP_ATTEMPTS} times")
    lines = frozenset(x for x in r.ok.payload.to_bytes().decode().splitlines() if x.strip())

    revs = [decode(x.ok.payload.to_bytes(), ServiceInfo).revision for x in session.get(keys.info("knowledge", "*"),
                                                                                      timeout=10) if x.ok]
    return lines, max(revs)


def run(quick: bool = False, *, seed: int = 0, n: int | None = None, abuse: bool = True) -> dict[str, Any]:
    from bench.abuse_cases import TIME_LIMIT, run_abuse
    from bench.site_procs import Site, has_command

    count = n if n is not None else (600 if quick else 5000)
    gateway = has_command("gateway")
    out: dict[str, Any] = {"payloads": count, "gateway": gateway, "seed": seed}
    site = Site(planners=1, gateway=gateway, knowledge_args=("--sparql-timeout", str(TIME_LIMIT),
                                                                     "--sparql-update-timeout", str(TIME_LIMIT)))
    with site:
        before, rev0 = dump(site.session, site.keys)
        rep = fuzz(site.session, site.keys, count, seed=seed, gateway=gateway)
        if abuse:
            out["abuse"] = run_abuse(site.session, site.keys)
            rep.violations += [f"abuse: {v}" for v in out["abuse"]["violations"]]
        alive = site.check_alive()
        after, rev1 = dump(site.session, site.keys)
    out.update(rep.as_dict())
    out.update(alive=alive, triples=len(before), facts_unchanged=before == after and rev0 == rev1,
               revision=[rev0, rev1], added=sorted(after - before)[:5], removed=sorted(before - after)[:5],
               exit_codes=site.exit_codes)
    out["ok"] = out["facts_unchanged"] and not out["violation_count"] and all(c == 0 for c in site.exit_codes.values())
    return out


def report(res: dict[str, Any]) -> str:
    """The figures of a run, for bench/report/REPORT.md."""
    lines = [f"{res['sent']} hostile payloads to {len(res['keys'])} keys in {res['seconds']} s ({res['per_s']}/s), "
             f"seed {res['seed']}",
             f"violations (no reply, several replies, a success, an undecodable error): {res['violation_count']}",
             f"stored facts unchanged: {res['facts_unchanged']} ({res['triples']} triples, revision "
             f"{res['revision'][0]} -> {res['revision'][1]}); process exit codes: {res['exit_codes']}", "",
             "outcome                     count"]
    lines += [f"{k:<27} {v}" for k, v in sorted(res["outcomes"].items(), key=lambda kv: -kv[1])]
    lines += [f"  e.g. {v}" for v in res["violations"][:5]]
    if "abuse" in res:
        lines += ["", "hostile SPARQL                      reply           seconds"]
        lines += [f"{k:<35} {v.get('code')!s:<15} {v.get('seconds', '')}" for k, v in res["abuse"]["cases"].items()
                  if isinstance(v, dict) and "code" in v]
        d = res["abuse"]["cases"].get("during the worst query", {})
        c = res["abuse"]["cases"].get("small SELECT (idle)", {})
        lines.append(f"beside a cartesian COUNT: plan {d.get('plan_status')} in {d.get('plan_s')} s, "
                     f"small query in {d.get('small_query_s')} s")
        lines.append(f"small SELECT p50 {c.get('select_p50_ms')} ms through a reader process, "
                     f"{c.get('ratio')}x the info queryable's {c.get('info_p50_ms')} ms (same run)")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("-n", type=int, default=None)
    args = ap.parse_args()
    print(json.dumps(run(args.quick, seed=args.seed, n=args.n), indent=2, default=str))


if __name__ == "__main__":
    main()
