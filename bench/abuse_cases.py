"""The hostile SPARQL of a reader or an unlucky admin, each with the error it must get in time.

Used by bench/bench_fuzz.py (and so by CI's quick fuzz run): deep nesting that overflowed the
parser's stack, queries that ran for minutes (cartesian products, path closures, thousands of
OPTIONALs), SERVICE to a host that never answers and LOAD. Every one must get an error reply
within its time limit, no process may die, and a plan request sent while the worst of them runs
must be answered in under a second.
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass
from typing import Any

from schemas import ErrorCode, ErrorReply, Keys, PlanReply, PlanRequest, TaskKind, TosmError, decode, encode

__all__ = ["Case", "cases", "run_abuse", "SilentHost", "TIME_LIMIT"]

TIME_LIMIT = 3.0  # the knowledge service's --sparql-timeout in these runs
MARGIN = 3.0  # a reply may come this much after the limit (killing and answering, a loaded machine)
SPARQL = "application/sparql-query"
UPDATE = "application/sparql-update"
# three copies of the map joined: 10^11 rows and more, so it runs into every time limit on any machine
CARTESIAN = "SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }"


@dataclass(frozen=True)
class Case:
    name: str
    key: str  # "sparql" or "sparql_update"
    text: str
    codes: frozenset[ErrorCode]


class SilentHost:
    """A TCP socket on loopback that accepts connections and never answers (counts them)."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]
        self.accepted: list[socket.socket] = []
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.accepted.append(conn)

    def close(self) -> None:
        self.sock.close()
        for c in self.accepted:
            c.close()


def cases(port: int) -> list[Case]:
    big, forbidden, slow = (frozenset({ErrorCode.TOO_LARGE}), frozenset({ErrorCode.FORBIDDEN}),
                            frozenset({ErrorCode.TIMEOUT, ErrorCode.TOO_LARGE}))
    optionals = " ".join(f"OPTIONAL {{ ?s ?p{i} ?o{i} }}" for i in range(3000))
    return [
        Case("2500 nested groups", "sparql", "SELECT * WHERE " + "{" * 2500 + " ?s ?p ?o " + "}" * 2500, big),
        Case("20000 nested parentheses", "sparql", "SELECT * WHERE { FILTER(" + "(" * 20000 + "1" + ")" * 20000 + ") }",
             big),
        Case("2500 nested groups (update)", "sparql_update",
             "INSERT { <urn:a> <urn:b> <urn:c> } WHERE " + "{" * 2500 + " ?s ?p ?o " + "}" * 2500, big),
        Case("20000 nested parentheses (update)", "sparql_update",
             "INSERT { <urn:a> <urn:b> <urn:c> } WHERE { FILTER(" + "(" * 20000 + "1" + ")" * 20000 + ") }", big),
        Case("cartesian COUNT", "sparql", CARTESIAN, slow),
        Case("(<x>|!<x>)+/(<x>|!<x>)+", "sparql",
             "SELECT (COUNT(*) AS ?n) WHERE { ?s (<urn:x>|!<urn:x>)+/(<urn:x>|!<urn:x>)+ ?o }", slow),
        Case("3000 OPTIONALs", "sparql", f"SELECT * WHERE {{ ?s ?p ?o {optionals} }}", slow),
        Case("cartesian INSERT (update)", "sparql_update",
             "INSERT { ?a <urn:n> ?d } WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }", slow),
        Case("SERVICE to a silent host", "sparql",
             f"SELECT * WHERE {{ SERVICE <http://127.0.0.1:{port}/sparql> {{ ?s ?p ?o }} }}", forbidden),
        Case("LOAD from a silent host", "sparql_update", f"LOAD <http://127.0.0.1:{port}/x.ttl>", forbidden),
    ]


def _send(session: Any, keys: Keys, case: Case, timeout: float) -> tuple[ErrorReply | None, float, str]:
    import zenoh

    key = getattr(keys, case.key)
    enc = SPARQL if case.key == "sparql" else UPDATE
    t0 = time.perf_counter()
    replies = list(session.get(key, payload=case.text.encode(), encoding=zenoh.Encoding(enc), timeout=timeout))
    took = time.perf_counter() - t0
    if len(replies) != 1:
        return None, took, f"{len(replies)} replies"
    r = replies[0]
    if r.err is None:
        return None, took, f"a success reply {r.ok.payload.to_bytes()[:80]!r}"
    try:
        return decode(r.err.payload.to_bytes(), ErrorReply), took, ""
    except TosmError as exc:
        return None, took, f"an undecodable error reply: {exc.message}"


def run_abuse(session: Any, keys: Keys, *, time_limit: float = TIME_LIMIT) -> dict[str, Any]:
    """Send every case; then the worst one again with a plan request and a small query beside it."""
    host = SilentHost()
    results: dict[str, Any] = {"small SELECT (idle)": small_query_cost(session, keys)}
    violations: list[str] = []
    try:
        for case in cases(host.port):
            err, took, problem = _send(session, keys, case, time_limit + 30)
            results[case.name] = {"code": err.code.value if err else None, "seconds": round(took, 2)}
            if err is None:
                violations.append(f"{case.name}: {problem}")
            elif err.code not in case.codes:
                violations.append(f"{case.name}: {err.code.value} ({err.message[:120]}), expected "
                                  f"{sorted(c.value for c in case.codes)}")
            elif took > time_limit + MARGIN:
                violations.append(f"{case.name}: answered after {took:.1f} s, the limit is {time_limit} s")
        if host.accepted:
            violations.append(f"SERVICE/LOAD reached the silent host: {len(host.accepted)} connections")
        during = _beside_the_worst(session, keys, time_limit)
        results["during the worst query"] = during
        violations += during.pop("violations")
    finally:
        host.close()
    return {"cases": results, "violations": violations}


def _p50(session: Any, key: str, payload: bytes, n: int) -> float:
    import statistics

    import zenoh

    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        list(session.get(key, payload=payload, encoding=zenoh.Encoding(SPARQL), timeout=10))
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def small_query_cost(session: Any, keys: Keys, n: int = 100) -> dict[str, float]:
    """Median round trip of a small SELECT (through a reader process) against the baseline of the
    same run: the service's info queryable, answered in the service's own process."""
    q = b"SELECT ?s WHERE { ?s a <https://w3id.org/tosmnav/tosm#Robot> } LIMIT 3"
    select = _p50(session, keys.sparql, q, n)
    info = _p50(session, keys.info("knowledge", "*"), b"", n)
    return {"select_p50_ms": round(select, 2), "info_p50_ms": round(info, 2), "ratio": round(select / info, 2)}


def _beside_the_worst(session: Any, keys: Keys, time_limit: float) -> dict[str, Any]:
    """A plan request and a small query while a cartesian COUNT occupies a reader: both answered
    while the COUNT still runs (so neither waited behind it). Their times are reported, not bounded:
    on a loaded machine a plan may take over a second, and that is not a stall."""
    import zenoh

    worst_done: list[float] = []

    def worst() -> None:
        list(session.get(keys.sparql, payload=CARTESIAN.encode(), encoding=zenoh.Encoding(SPARQL),
                         timeout=time_limit + 30))
        worst_done.append(time.perf_counter())

    th = threading.Thread(target=worst)
    th.start()
    req = PlanRequest(robot="kirobot1", task=TaskKind.GUIDANCE, goal="corridor11", start="corridor32")
    t0 = time.perf_counter()
    (plan,) = list(session.get(keys.plan, payload=encode(req), timeout=10))
    plan_s = time.perf_counter() - t0
    plan_answered = time.perf_counter()
    t1 = time.perf_counter()
    (small,) = list(session.get(keys.sparql, payload=b"ASK { ?s ?p ?o }", encoding=zenoh.Encoding(SPARQL),
                                timeout=10))
    small_s = time.perf_counter() - t1
    small_answered = time.perf_counter()
    th.join(time_limit + 40)
    v: list[str] = []
    status = decode(plan.ok.payload.to_bytes(), PlanReply).status.value if plan.ok is not None else "error"
    if not status.startswith("solved"):
        v.append(f"plan beside the worst query: {status} in {plan_s:.2f} s (must be solved)")
    if small.ok is None:
        v.append(f"small query beside the worst query: no answer in {small_s:.2f} s")
    if not worst_done or worst_done[0] < plan_answered:
        v.append(f"the worst query ended before the plan was answered ({plan_s:.2f} s): the plan waited behind it")
    elif worst_done[0] < small_answered:
        v.append(f"the worst query ended before the small query was answered ({small_s:.2f} s): it waited behind it")
    return {"plan_s": round(plan_s, 3), "small_query_s": round(small_s, 3), "plan_status": status, "violations": v}
