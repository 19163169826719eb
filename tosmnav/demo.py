"""The main job: the paper's scenarios across processes on loopback, recorded and replay-checked.

A router, the knowledge service and the planner run as their own processes (one site per
namespace: the paper's experiment site under `tosm`, the SKKU building under `skku`). A client
records everything to MCAP, plans each scenario over Zenoh, blocks road3 the way perception would
report it and asks for the re-plan, reads the map with SPARQL, then stops the site and replays the
recordings through fresh cores: any reply that differs fails the demo.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from schemas import (
    ChangeKind,
    ErrorReply,
    Keys,
    MapChange,
    MapUpdate,
    PlanReply,
    PlanRequest,
    TosmError,
    UpdateAck,
    decode,
    encode,
)
from services.common.lifecycle import open_session
from services.common.recorder import McapRecorder
from services.common.zconfig import ZenohSettings

from .commands import SiteProcesses, wait_for_services
from .replay_check import check_recording
from .scenarios import SCENARIOS, Scenario, format_row, table

__all__ = ["run_demo"]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _get(session: Any, key: str, payload: bytes, timeout: float = 30.0) -> bytes:
    import zenoh

    for r in session.get(key, payload=payload, encoding=zenoh.Encoding("application/msgpack"), timeout=timeout):
        if r.ok is not None:
            return bytes(r.ok.payload.to_bytes())
        err = decode(r.err.payload.to_bytes(), ErrorReply)
        raise TosmError(f"{key}: {err.message}", err.code)
    raise TosmError(f"no reply on {key}")


def _plan(session: Any, keys: Keys, req: PlanRequest) -> PlanReply:
    return decode(_get(session, keys.plan, encode(req)), PlanReply)


def _print_plan(title: str, reply: PlanReply) -> None:
    print(f"\n{title}\n  {reply.status.value}: {len(reply.behaviors)} behaviors, {reply.duration:.1f} s"
          + (f" — {reply.reason}" if reply.reason else ""))
    for i, b in enumerate(reply.behaviors, 1):
        print(f"  {i:3d} ({' '.join(b)})")


def _run_site(session: Any, keys: Keys, scenarios: tuple[Scenario, ...]) -> tuple[list[list[str]], int]:
    rows: list[list[str]] = []
    failures = 0
    for sc in scenarios:
        t0 = time.perf_counter()
        reply = _plan(session, keys, sc.request)
        ms = (time.perf_counter() - t0) * 1e3
        _print_plan(sc.title, reply)
        rows.append(format_row(sc, reply, ms))
        if not reply.status.value.startswith("solved") or (sc.expected and reply.behaviors != sc.expected):
            failures += 1
        if sc.blocked_after and sc.replan_from:
            # perception reports the barricade; the knowledge service announces it; the planner re-plans
            upd = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject=sc.blocked_after),),
                            source="perception", request_id=f"{sc.name}-blocked")
            ack = decode(_get(session, keys.update, encode(upd)), UpdateAck)
            again = _plan(session, keys, PlanRequest(**{**_fields(sc.request), "start": sc.replan_from,
                                                        "pickup": None}))
            _print_plan(f"  re-plan from {sc.replan_from} after {sc.blocked_after} was blocked "
                        f"(map revision {ack.revision})", again)
            used = {a for b in again.behaviors for a in b[2:]}
            if sc.blocked_after in used or not again.status.value.startswith("solved"):
                failures += 1
            rows.append(format_row(Scenario(name=sc.name + "-replan", title="", site=sc.site,
                                            request=sc.request), again, 0.0))
            clear = MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_CLEARED, subject=sc.blocked_after),))
            _get(session, keys.update, encode(clear))
    return rows, failures


def _fields(req: PlanRequest) -> dict[str, Any]:
    import dataclasses

    return {f.name: getattr(req, f.name) for f in dataclasses.fields(req)}


def run_demo(out: Path, *, port: int = 0) -> int:
    out.mkdir(parents=True, exist_ok=True)
    sites = sorted({s.site for s in SCENARIOS})
    failures = 0
    all_rows: list[list[str]] = []
    recordings: list[Path] = []
    for site in sites:
        ns = "tosm" if site == "paper" else site
        keys = Keys(ns)
        endpoint = f"tcp/127.0.0.1:{port or _free_port()}"
        scenarios = tuple(s for s in SCENARIOS if s.site == site)
        print(f"\n=== site {site!r}: router on {endpoint}, namespace {ns!r} ===")
        procs = SiteProcesses(endpoint, ["knowledge", "planner"], site=site, namespace=ns, log_dir=out / "logs" / ns)
        procs.start()
        rec_path = out / f"demo-{ns}.mcap"
        try:
            with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as session:
                wait_for_services(session, keys, ["knowledge", "planner"], 120.0, procs.check_alive)
                rec = McapRecorder(rec_path, keys, metadata={"site": site}).attach(session)
                try:
                    for _r in session.get(keys.info("*", "*"), timeout=5.0):
                        pass
                    rows, f = _run_site(session, keys, scenarios)
                    all_rows += rows
                    failures += f
                    q = ("PREFIX tosm: <https://w3id.org/tosmnav/tosm#> SELECT ?robot (COUNT(?p) AS ?places) "
                         "WHERE { ?robot tosm:canWorkingAt ?p . ?p tosm:isLeafPlace true } GROUP BY ?robot ORDER BY ?robot")
                    for r in session.get(keys.sparql, payload=q.encode(), timeout=10):
                        body = json.loads(r.ok.payload.to_bytes()) if r.ok is not None else {}
                        print("\nSPARQL over Zenoh — working leaf places per robot:")
                        for b in body.get("results", {}).get("bindings", []):
                            print(f"  {b['robot']['value'].rsplit('#', 1)[1]:<14} {b['places']['value']}")
                finally:
                    rec.stop()
            print(f"\nrecorded {rec.count} messages to {rec_path}")
        finally:
            codes = procs.stop()
        if any(codes.values()):
            print(f"services exited with {codes}")
            failures += 1
        recordings.append(rec_path)
    print("\n" + table(all_rows))
    for path in recordings:
        result = check_recording(path)
        for d in result.differences:
            print(f"DIFF {d}")
        print(f"replay --check {path}: {result.checked} replies checked, {len(result.differences)} differences")
        failures += 0 if result.ok else 1
    print("\ndemo " + ("passed" if not failures else f"FAILED ({failures} problems)"))
    return 0 if not failures else 1
