"""`tosmnav dispatcher` (the fleet dispatcher service), `tosmnav submit` (give the fleet a task,
robot optional, and follow it to its end) and `tosmnav tasks` (the dispatcher's table)."""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["register", "cmd_dispatcher", "cmd_submit", "cmd_tasks", "format_reply", "format_fleet_event"]


def _at_least_one(text: str) -> int:
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def register(sub: Any, zenoh_args: Callable[..., None]) -> None:
    p = sub.add_parser("dispatcher", help="run the fleet dispatcher: robots chosen per task, queues, re-allocation")
    zenoh_args(p)
    p.add_argument("--speedup", type=float, default=20.0,
                   help="simulated seconds per wall second of the estimates: the gateway's --speedup "
                        "(0: wall seconds)")
    p.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for the planner and gateways")
    p.add_argument("--max-attempts", type=int, default=3, help="robots a task is started on before it fails")
    p.add_argument("--store", type=Path, default=None,
                   help="keep the tasks in this SQLite file across restarts (default: in memory)")
    p.add_argument("--plan-width", type=_at_least_one, default=8,
                   help="plans of one submitted task in flight at once, to the planner replicas (1: one at a time)")
    p.add_argument("--read-replicas", action="store_true",
                   help="read the robots' databases for the lower bounds, and the site's places, from the "
                        "knowledge read replicas (never older than the last map change heard)")
    p.set_defaults(func=cmd_dispatcher)

    p = sub.add_parser("submit", help="give the fleet a task (the dispatcher picks the robot) and follow it")
    zenoh_args(p, default_mode="client")
    from tosmnav.cli import task_args

    task_args(p, "delivery", robot_required=False)
    p.add_argument("--priority", type=int, default=0, help="higher first")
    p.add_argument("--id", default="", help="your id for the task: submitting it again does not add a task")
    p.add_argument("--deadline", type=float, help="latest finish, seconds on the dispatcher's clock")
    p.add_argument("--no-wait", action="store_true", help="print the reply and return")
    p.add_argument("--timeout", type=float, default=3600.0, help="wall seconds to wait for the end")
    p.set_defaults(func=cmd_submit)

    p = sub.add_parser("tasks", help="list the fleet dispatcher's tasks")
    zenoh_args(p, default_mode="client")
    p.add_argument("--state", action="append", default=[],
                   choices=("queued", "assigned", "executing", "succeeded", "failed", "cancelled"),
                   help="only tasks in this state (repeatable)")
    p.add_argument("--cancel", metavar="TASK_ID", help="cancel this task instead")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the dispatcher")
    p.set_defaults(func=cmd_tasks)


def cmd_dispatcher(args: argparse.Namespace) -> int:
    from schemas import Keys
    from services.common.lifecycle import run_service
    from services.dispatcher.adapter import dispatcher_setup
    from services.dispatcher.config import DispatcherConfig
    from tosmnav.commands import settings_from

    cfg = DispatcherConfig(speedup=args.speedup, timeout=args.timeout, max_attempts=args.max_attempts,
                           store=args.store, plan_width=args.plan_width, read_replicas=args.read_replicas)
    keys = Keys(args.namespace)
    stop = threading.Event()  # also ends the wait for the knowledge service at start (Ctrl-C)
    return run_service("dispatcher", settings_from(args), keys, dispatcher_setup(keys, cfg, stop=stop), stop=stop)


def format_reply(rep: Any) -> str:
    def s(x: float | None) -> str:
        return "?" if x is None else f"{x:.0f} s"

    head = f"{rep.task_id}: {rep.status.value}"
    if rep.robot:
        head += f" to {rep.robot}, from {s(rep.estimate_start)} to {s(rep.estimate_finish)}"
    lines = [head, f"  why: {rep.reason}"]
    for c in rep.candidates:
        if c.feasible:
            lines.append(f"  {c.robot:<14} can: {s(c.duration)} from {c.from_place or '?'}, done at {s(c.finish)}")
        elif not c.planned and c.obstacle is None:  # bounded out: it could not have finished sooner
            lines.append(f"  {c.robot:<14} {c.reason}")
        else:
            kind = c.obstacle.value if c.obstacle else "other"
            lines.append(f"  {c.robot:<14} cannot: {kind}{' ' + c.subject if c.subject else ''} — {c.reason}")
    return "\n".join(lines)


def format_fleet_event(e: Any) -> str:
    who = f" {e.robot}" if e.robot else ""
    moved = f" (was {e.previous_robot})" if e.previous_robot else ""
    est = f" est. {e.estimate_finish:.0f} s" if e.estimate_finish is not None and not e.final else ""
    return f"[{e.at:9.1f} s] {e.task_id} {e.state.value}{who}{moved}{est}" + (f" — {e.reason}" if e.reason else "")


def cmd_submit(args: argparse.Namespace) -> int:
    from schemas import Keys, TaskKind, TosmError, decode
    from schemas.fleet import FleetEvent, FleetTaskState, SubmitReply, SubmitRequest, SubmitStatus, fleet_key
    from services.common.client import NoReply, request
    from services.common.lifecycle import open_session
    from tosmnav.commands import _client_settings, _fail

    keys = Keys(args.namespace)
    msg = SubmitRequest(task=TaskKind(args.task), robot=args.robot, goal=args.goal, stuff=args.stuff,
                        pickup=args.pickup, places=tuple(p for p in args.places.split(",") if p), region=args.region,
                        return_home=args.return_home, assigned_at=args.assigned_at, priority=args.priority,
                        id=args.id, deadline=args.deadline)
    with open_session(_client_settings(args)) as session:
        done = threading.Event()
        lock = threading.Lock()
        state: dict[str, Any] = {"task": None, "early": [], "last": None}

        def show(e: FleetEvent) -> None:
            print(format_fleet_event(e), flush=True)
            if e.final:
                state["last"] = e.state
                done.set()

        def on_event(sample: Any) -> None:
            try:
                e = decode(bytes(sample.payload.to_bytes()), FleetEvent)
            except TosmError:
                return
            with lock:
                if state["task"] is None:
                    state["early"].append(e)
                elif e.task_id == state["task"]:
                    show(e)

        sub = session.declare_subscriber(fleet_key(keys.namespace, "events/*"), on_event)
        try:
            try:
                rep = request(session, fleet_key(keys.namespace, "submit"), msg, SubmitReply, 120.0)
            except NoReply as exc:
                print(f"no dispatcher answers ({exc.message}): is it running (tosmnav status)?", file=sys.stderr)
                return 1
            except TosmError as exc:
                return _fail(exc)
            print(format_reply(rep), flush=True)
            if rep.status is SubmitStatus.REFUSED:
                return 1
            if args.no_wait:
                return 0
            with lock:
                state["task"] = rep.task_id
                for e in state["early"]:
                    if e.task_id == rep.task_id:
                        show(e)
            if not done.wait(args.timeout):
                print(f"the task did not end within {args.timeout:.0f} s", file=sys.stderr)
                return 1
        finally:
            sub.undeclare()
    return 0 if state["last"] is FleetTaskState.SUCCEEDED else 1


def cmd_tasks(args: argparse.Namespace) -> int:
    from schemas import Keys, TosmError
    from schemas.fleet import (
        FleetCancelReply,
        FleetCancelRequest,
        FleetTaskState,
        TaskList,
        TasksRequest,
        fleet_key,
    )
    from services.common.client import request
    from services.common.lifecycle import open_session
    from tosmnav.commands import _client_settings, _fail

    ns = Keys(args.namespace).namespace
    with open_session(_client_settings(args)) as session:
        try:
            if args.cancel:
                c = request(session, fleet_key(ns, "cancel"), FleetCancelRequest(task_id=args.cancel),
                            FleetCancelReply, args.timeout)
                print(f"{c.task_id}: {'cancelling' if c.cancelled else 'not cancelled'} — {c.reason}")
                return 0 if c.cancelled else 1
            tl = request(session, fleet_key(ns, "tasks"),
                         TasksRequest(states=tuple(FleetTaskState(s) for s in args.state)), TaskList, args.timeout)
        except TosmError as exc:
            return _fail(exc)
    print(f"{len(tl.tasks)} tasks at {tl.now:.0f} s; live robots: {', '.join(tl.robots) or 'none'}")
    for t in tl.tasks:
        what = t.request.goal or ",".join(t.request.places) or t.request.region or ""
        print(f"  {t.task_id:<8} {t.state.value:<10} {t.robot or '-':<14} {t.request.task.value} {what}"
              + (f" — {t.reason}" if t.reason else ""))
    return 0
