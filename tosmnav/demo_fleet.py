"""The fleet scenario of the demo: a dozen tasks of all four kinds, submitted without robots.

A site of processes on loopback (router, knowledge, planner, the robot gateway with the paper's
simulated fleet, the dispatcher) under the namespace `fleet`. Each task is submitted to
`fleet/submit` with no robot; the dispatcher's choice is printed with its reason (every robot's
cost, or what stops it), then every task is followed on `fleet/events/<task_id>` to its end. A
task no robot can do is submitted too, and its refusal names each robot's obstacle. The gateway
and the dispatcher run at the same speed-up, so estimates and actual finishes are comparable.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from schemas import Keys, TaskKind, TosmError, decode
from schemas.fleet import FleetEvent, FleetTaskState, SubmitReply, SubmitRequest, SubmitStatus, fleet_key
from services.common.client import request
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings, free_port

from .cmd_fleet import format_reply
from .commands import SiteProcesses, wait_for_services

__all__ = ["run_fleet_demo", "FLEET_TASKS"]

SERVICES = ["knowledge", "planner", "gateway", "dispatcher"]
SPEEDUP = "100"

FLEET_TASKS: tuple[SubmitRequest, ...] = (
    SubmitRequest(task=TaskKind.GUIDANCE, goal="room311", id="guide-room311"),
    SubmitRequest(task=TaskKind.GUIDANCE, goal="room111", id="guide-room111"),
    SubmitRequest(task=TaskKind.GUIDANCE, goal="corridor32", id="guide-corridor32"),
    SubmitRequest(task=TaskKind.GUIDANCE, goal="room215", id="guide-room215"),
    SubmitRequest(task=TaskKind.DELIVERY, goal="road8", stuff="stuff1", id="deliver-road8"),
    SubmitRequest(task=TaskKind.DELIVERY, goal="corridor32", stuff="stuff1", id="deliver-corridor32", priority=1),
    SubmitRequest(task=TaskKind.DELIVERY, goal="road17", stuff="stuff1", id="deliver-road17"),
    SubmitRequest(task=TaskKind.SURVEILLANCE, places=("corridor38", "corridor39"), return_home=True,
                  id="inspect-corridor38-39"),
    SubmitRequest(task=TaskKind.SURVEILLANCE, places=("road3", "road10"), id="inspect-road3-10"),
    SubmitRequest(task=TaskKind.PATROL, region="outdoor1", return_home=True, id="patrol-outdoor1"),
    SubmitRequest(task=TaskKind.PATROL, places=("corridor21", "corridor24"), id="patrol-floor2"),
    SubmitRequest(task=TaskKind.PATROL, places=("corridor33", "corridor35"), return_home=True, id="patrol-floor3"),
)
#: behind hingeddoor110, closed: no robot of the site can get there
IMPOSSIBLE = SubmitRequest(task=TaskKind.GUIDANCE, goal="room123", id="guide-room123")


class _Follower:
    def __init__(self) -> None:
        self.events: list[FleetEvent] = []
        self.cond = threading.Condition()

    def __call__(self, sample: Any) -> None:
        try:
            e = decode(bytes(sample.payload.to_bytes()), FleetEvent)
        except TosmError:
            return
        with self.cond:
            self.events.append(e)
            self.cond.notify_all()

    def final(self, task_ids: set[str]) -> dict[str, FleetEvent]:
        return {e.task_id: e for e in self.events if e.final and e.task_id in task_ids}

    def wait_all(self, task_ids: set[str], timeout: float) -> dict[str, FleetEvent]:
        with self.cond:
            self.cond.wait_for(lambda: len(self.final(task_ids)) == len(task_ids), timeout)
            return self.final(task_ids)


def run_fleet_demo(out: Path, *, port: int = 0, timeout: float = 600.0) -> int:
    """Run the scenario; the number of problems (0: every feasible task succeeded, the impossible one
    was refused with every robot's obstacle)."""
    ns = "fleet"
    keys = Keys(ns)
    endpoint = f"tcp/127.0.0.1:{port or free_port()}"
    print(f"\n=== fleet: router on {endpoint}, namespace {ns!r}, services {', '.join(SERVICES)}; "
          f"{len(FLEET_TASKS)} tasks submitted without a robot ===")
    procs = SiteProcesses(endpoint, SERVICES, site="paper", namespace=ns, log_dir=out / "logs" / ns,
                          extra_args={"gateway": ["--speedup", SPEEDUP], "dispatcher": ["--speedup", SPEEDUP]})
    procs.start()
    problems = 0
    try:
        with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as session:
            wait_for_services(session, keys, SERVICES, 180.0, procs.check_alive)
            follow = _Follower()
            sub = session.declare_subscriber(fleet_key(ns, "events/*"), follow)
            try:
                replies: list[tuple[SubmitRequest, SubmitReply]] = []
                for task in (*FLEET_TASKS, IMPOSSIBLE):
                    rep = request(session, fleet_key(ns, "submit"), task, SubmitReply, 120.0)
                    replies.append((task, rep))
                    print(f"\n{task.id} ({task.task.value}):\n" + format_reply(rep))
                refused = [rep for t, rep in replies if t is IMPOSSIBLE]
                if refused[0].status is not SubmitStatus.REFUSED or not all(
                        c.obstacle is not None for c in refused[0].candidates):
                    print(f"expected {IMPOSSIBLE.id} refused with every robot's obstacle")
                    problems += 1
                ids = {rep.task_id for t, rep in replies if t is not IMPOSSIBLE}
                ends = follow.wait_all(ids, timeout)
            finally:
                sub.undeclare()
        print("\nThe fleet's tasks, as they ended:")
        print(f"  {'task':<24} {'robot':<13} {'state':<10} {'estimated':>9} {'finished':>9}")
        for task, rep in replies:
            if task is IMPOSSIBLE:
                continue
            end = ends.get(rep.task_id)
            state = end.state.value if end else "unfinished"
            est = f"{rep.estimate_finish:.0f} s" if rep.estimate_finish is not None else "-"
            print(f"  {task.id:<24} {(end.robot if end else rep.robot) or '-':<13} {state:<10} {est:>9} "
                  f"{f'{end.at:.0f} s' if end else '-':>9}")
            problems += end is None or end.state is not FleetTaskState.SUCCEEDED
    finally:
        codes = procs.stop()
    if any(codes.values()):
        print(f"services exited with {codes}")
        problems += 1
    print("fleet scenario " + ("passed" if not problems else f"FAILED ({problems} problems)"))
    return problems
