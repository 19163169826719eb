"""The main job: the paper's scenarios across processes on loopback, executed, recorded, replay-checked.

Per site, a router, the knowledge service, the planner, the robot gateway with its simulated fleet
and the perception service run as their own processes (the paper's experiment site under the
namespace `tosm`, the SKKU building under `skku`). A client records everything to MCAP, asks for
the paper's listings (plans only), then has the robots execute the scenarios on the simulated
fleet — the delivery while boxes block road3 at 200 s of simulated time (section 5.3.1, Figure 8),
guidance, surveillance and patrol at the same time — and prints each beside the paper's figures.
Then it stops the site and replays each recording through fresh cores: any reply that differs
fails the demo.
"""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path
from typing import Any

from schemas import Keys, PlanReply, TosmError, decode
from schemas.robot import TaskEvent, TaskOutcome, TaskReply, TaskResult
from services.common.client import request, request_plan, service_infos
from services.common.lifecycle import open_session, wait_for_stop
from services.common.recorder import McapRecorder
from services.common.zconfig import ZenohSettings, free_port

from .commands import SiteProcesses, wait_for_services
from .replay_check import check_recording
from .scenarios import SCENARIOS, Scenario, format_row, table

__all__ = ["run_demo"]

SERVICES = ["knowledge", "planner", "gateway", "perception"]


def _print_plan(title: str, reply: PlanReply) -> None:
    print(f"\n{title}\n  {reply.status.value}: {len(reply.behaviors)} behaviors, {reply.duration:.1f} s"
          + (f" — {reply.reason}" if reply.reason else ""))
    for i, b in enumerate(reply.behaviors, 1):
        print(f"  {i:3d} ({' '.join(b)})")


class _Watcher:
    """Collects a robot's task events; `final` is set when its task ends."""

    def __init__(self) -> None:
        self.events: list[TaskEvent] = []
        self.final = threading.Event()
        self.result: TaskResult | None = None

    def __call__(self, sample: Any) -> None:
        try:
            e = decode(sample.payload.to_bytes(), TaskEvent)
        except TosmError:
            return
        self.events.append(e)
        if e.final:
            self.result = e.result
            self.final.set()


def _execute(session: Any, keys: Keys, scenarios: list[Scenario], timeout: float) -> list[tuple[Scenario, Any]]:
    """Start every scenario's task on its robot at once; wait for all to end."""
    watchers: dict[str, _Watcher] = {}
    subs = []
    for sc in scenarios:
        w = watchers[sc.request.robot] = _Watcher()
        subs.append(session.declare_subscriber(keys.robot(sc.request.robot, "events"), w))
    try:
        for sc in scenarios:
            req = dataclasses.replace(sc.request, request_id=f"demo-{sc.name}")
            reply = request(session, keys.robot(req.robot, "task"), req, TaskReply, 30.0)
            if not reply.accepted:
                raise TosmError(f"{req.robot} refused {sc.name}: {reply.reason}")
        deadline = time.monotonic() + timeout
        for sc in scenarios:
            if not wait_for_stop(watchers[sc.request.robot].final, max(0.0, deadline - time.monotonic())):
                raise TosmError(f"{sc.name} did not finish within {timeout:.0f} s")
    finally:
        for s in subs:
            s.undeclare()
    return [(sc, watchers[sc.request.robot]) for sc in scenarios]


def _report_run(sc: Scenario, w: _Watcher) -> list[str]:
    r = w.result
    assert r is not None
    planned = [e for e in w.events if e.kind.value == "planned"]
    fails = [e for e in w.events if e.kind.value == "failure"]
    print(f"\n{sc.title}\n  executed by {sc.request.robot} on the simulated fleet")
    for i, e in enumerate(planned):
        label = "first plan" if i == 0 else f"re-plan {i}"
        print(f"  {label} at {e.sim_time:.0f} s: {e.status}" + (f" — {e.reason}" if e.reason else ""))
    for e in fails:
        print(f"  failure at {e.sim_time:.0f} s: {e.reason} {e.subject}")
    print(f"  {r.outcome.value} at {r.place}: {len(r.behaviors_done)} behaviors done, {r.replans} re-plans, "
          f"{r.sim_duration:.0f} s simulated (first plan {r.planned_duration:.0f} s"
          + (f"; paper {sc.paper_duration:.0f} s" if sc.paper_duration else "") + ")")
    if r.reason:
        print(f"  reason: {r.reason}")
    if r.replans:
        steps = [" ".join(b[2:4]) if b[0].startswith(("goto", "move")) else b[0] for b in r.behaviors_done]
        print(textwrap.fill("; ".join(steps), 118, initial_indent="  behaviors executed: ", subsequent_indent="    "))
    return [sc.name, sc.request.robot, r.outcome.value, str(len(r.behaviors_done)), f"{r.replans}",
            f"{r.planned_duration:.0f}", f"{r.sim_duration:.0f}", f"{sc.paper_duration or '—'}"]


RUN_HEADER = ["scenario", "robot", "outcome", "behaviors done", "re-plans", "planned s", "executed s (sim)", "paper s"]


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True))  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths]), *(line(r) for r in rows)])


def _start_console(endpoint: str, ns: str, out: Path) -> subprocess.Popen[bytes] | None:
    """The operator's console beside the run, its URL printed; outside the checked services, so
    that a console that cannot start (a slow machine, no free port) never fails the demo."""
    url = f"127.0.0.1:{free_port()}"
    try:
        (out / "logs" / ns).mkdir(parents=True, exist_ok=True)
        log_file = open(out / "logs" / ns / "console.log", "wb")  # noqa: SIM115 - the child writes it
        proc = subprocess.Popen([sys.executable, "-m", "tosmnav", "console", "--mode", "peer", "--connect", endpoint,
                                 "--namespace", ns, "--http", url], stdout=log_file, stderr=subprocess.STDOUT)
        log_file.close()
    except OSError as exc:
        print(f"(the console did not start: {exc})")
        return None
    print(f"the console of this run, while it lasts: http://{url}/")
    return proc


def _stop_console(proc: subprocess.Popen[bytes] | None) -> None:
    if proc is None:
        return
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(15.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _site(site: str, out: Path, port: int) -> tuple[list[list[str]], list[list[str]], int, Path]:
    ns = "tosm" if site == "paper" else site
    keys = Keys(ns)
    endpoint = f"tcp/127.0.0.1:{port or free_port()}"
    scenarios = [s for s in SCENARIOS if s.site == site]
    executed = [s for s in scenarios if s.expected is None]  # the listings are plans only, as in the paper
    robots = sorted({s.request.robot for s in scenarios})
    print(f"\n=== site {site!r}: router on {endpoint}, namespace {ns!r}, services {', '.join(SERVICES)} ===")
    extra = {"gateway": ["--speedup", "0", "--camera-hz", "0.1"] + (["--scenario", "road3"] if site == "paper" else []),
             "perception": ["--robots", ",".join(robots)]}
    procs = SiteProcesses(endpoint, SERVICES, site=site, namespace=ns, log_dir=out / "logs" / ns, extra_args=extra)
    # the gateway tells the map where its robots really stand when it starts (a map update): the recorder
    # is attached before it, so that the recording holds every change from the site's first revision
    procs.start([s for s in SERVICES if s != "gateway"])
    rec_path = out / f"demo-{ns}.mcap"
    plan_rows: list[list[str]] = []
    run_rows: list[list[str]] = []
    failures = 0
    try:
        with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as session:
            wait_for_services(session, keys, [s for s in SERVICES if s != "gateway"], 180.0, procs.check_alive)
            console = _start_console(endpoint, ns, out) if site == "paper" else None
            rec = McapRecorder(rec_path, keys, metadata={"site": site}).attach(session)
            try:
                service_infos(session, keys, timeout=5.0)  # the knowledge service at its first revision
                procs.start_service("gateway")
                wait_for_services(session, keys, ["gateway"], 180.0, procs.check_alive)
                service_infos(session, keys, timeout=5.0)
                for sc in scenarios:
                    t0 = time.perf_counter()
                    reply = request_plan(session, keys, sc.request, 30.0)
                    plan_rows.append(format_row(sc, reply, (time.perf_counter() - t0) * 1e3))
                    if sc.expected is not None:
                        _print_plan(sc.title + " (planned over Zenoh)", reply)
                        failures += int(reply.behaviors != sc.expected)
                    failures += int(not reply.status.value.startswith("solved"))
                for sc, w in _execute(session, keys, executed, timeout=600.0):
                    run_rows.append(_report_run(sc, w))
                    failures += int(w.result is None or w.result.outcome is not TaskOutcome.SUCCEEDED)
                    if sc.blocked_after and w.result is not None and not w.result.replans:
                        print(f"  expected a re-plan around {sc.blocked_after}")
                        failures += 1
                q = ("PREFIX tosm: <https://w3id.org/tosmnav/tosm#> SELECT ?place WHERE { ?place tosm:isBlocked true }")
                for r in session.get(keys.sparql, payload=q.encode(), timeout=10):
                    rows = json.loads(r.ok.payload.to_bytes())["results"]["bindings"] if r.ok is not None else []
                    names = [b["place"]["value"].rsplit("#", 1)[1] for b in rows]
                    print(f"\nSPARQL over Zenoh — places the map now knows are blocked: {', '.join(names) or 'none'}")
            finally:
                rec.stop()
                _stop_console(console)
        print(f"recorded {rec.summary()} to {rec_path}")
    finally:
        codes = procs.stop()
    if any(codes.values()):
        print(f"services exited with {codes}")
        failures += 1
    return plan_rows, run_rows, failures, rec_path


def run_demo(out: Path, *, port: int = 0) -> int:
    out.mkdir(parents=True, exist_ok=True)
    failures = 0
    plan_rows: list[list[str]] = []
    run_rows: list[list[str]] = []
    recordings = []
    for site in ("paper", "skku"):
        p, r, f, path = _site(site, out, port)
        plan_rows += p
        run_rows += r
        failures += f
        recordings.append(path)
    from .demo_fleet import run_fleet_demo  # a dozen tasks submitted without robots, executed to the end

    failures += run_fleet_demo(out)
    print("\nPlans over Zenoh beside the paper's figures:\n" + table(plan_rows))
    print("\nExecution on the simulated fleet:\n" + _table(RUN_HEADER, run_rows))
    for path in recordings:
        result = check_recording(path)
        if result.refused:
            print(f"replay --check {path.name}: cannot check: {result.refused}")
        for d in result.differences:
            print(f"DIFF {d}")
        skipped = f", {len(result.skipped)} keys without a replayable core" if result.skipped else ""
        # the file's name only: the directory was printed with the recording, and long ones overflow 120 columns
        print(f"replay --check {path.name}: {result.checked} replies checked, {len(result.differences)} "
              f"differences{skipped}")
        failures += 0 if result.ok else 1
    print("\ndemo " + ("passed" if not failures else f"FAILED ({failures} problems)"))
    return 0 if not failures else 1
