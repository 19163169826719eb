"""`tosmnav gateway` (the robot gateway service) and `tosmnav run` (start a task, watch it, cancel it)."""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["register", "main", "cmd_gateway", "cmd_run", "format_event"]


def register(sub: Any, zenoh_args: Callable[..., None]) -> None:
    p = sub.add_parser("gateway", help="run the robot gateway: the simulated fleet and the executive")
    zenoh_args(p)
    p.add_argument("--driver", default="sim",
                   help="robot driver: sim (the simulated fleet) or ros2 (robots over rmw_zenoh; docs/ros2.md)")
    p.add_argument("--robots", default="", help="comma-separated robots (default: every robot of the map)")
    p.add_argument("--scenario", default=None, help="world scenario: a JSON file or a bundled name (road3, ...)")
    p.add_argument("--seed", type=int, default=None, help="RNG seed (default: the scenario's, else 0)")
    p.add_argument("--speedup", type=float, default=20.0, help="simulated seconds per second; 0 = flat out")
    p.add_argument("--tick", type=float, default=1.0, help="simulated seconds between state reports")
    p.add_argument("--max-replans", type=int, default=10, help="re-plans a task may take before it fails")
    p.add_argument("--ros2-config", metavar="FILE", default=None,
                   help="with --driver ros2: per-robot namespace, domain id, frames and the RMF door/lift topics "
                        "(TOML or JSON; docs/ros2.md); its robots are the default --robots")
    p.add_argument("--camera-hz", type=float, default=0.0,
                   help="publish simulated RGB-D and ultrasonic frames at this rate of simulated time (0: off)")
    p.set_defaults(func=cmd_gateway)

    p = sub.add_parser("run", help="start a task on a robot and print its progress until it ends")
    zenoh_args(p, default_mode="client")
    from tosmnav.cli import task_args

    task_args(p, task_default="delivery")
    p.add_argument("--start", help="where the simulator puts the robot first")
    p.add_argument("--task-id", default="", help="the task's id (default: <robot>-<n>); with --cancel: which task")
    p.add_argument("--cancel", action="store_true", help="cancel the robot's running task instead")
    p.add_argument("--quiet", action="store_true", help="print only behaviors, failures and the end")
    p.add_argument("--timeout", type=float, default=3600.0, help="wall seconds to wait for the end")
    p.set_defaults(func=cmd_run)


def cmd_gateway(args: argparse.Namespace) -> int:
    from schemas import Keys
    from services.common.lifecycle import run_service
    from services.planner.tasks import region_nodes
    from services.robot_gateway.adapter import gateway_setup
    from services.robot_gateway.config import GatewayConfig
    from services.robot_gateway.driver import DRIVERS
    from services.robot_gateway.errors import DriverUnavailable
    from tosmnav.commands import settings_from

    if args.driver not in DRIVERS:  # now, not after waiting for the knowledge service
        raise DriverUnavailable(f"unknown driver {args.driver!r}; known: {', '.join(sorted(DRIVERS))}")

    robots = tuple(r for r in args.robots.split(",") if r)
    if args.ros2_config is not None:
        if args.driver != "ros2":
            raise DriverUnavailable(f"--ros2-config is for --driver ros2, not --driver {args.driver}")
        from services.robot_gateway.ros2.config import load_site

        robots = robots or tuple(load_site(args.ros2_config).robots)  # a bad file fails now, in one line
    cfg = GatewayConfig(driver=args.driver, robots=robots, driver_config=args.ros2_config,
                        scenario=args.scenario, seed=args.seed, speedup=args.speedup, tick=args.tick,
                        max_replans=args.max_replans, camera_hz=args.camera_hz)
    keys = Keys(args.namespace)
    stop = threading.Event()  # one flag: SIGINT also ends the wait for the knowledge service at start
    return run_service("gateway", settings_from(args), keys, gateway_setup(keys, cfg, stop=stop, region_nodes=region_nodes),
                       stop=stop)


def format_event(e: Any) -> str:
    head = f"[{e.sim_time:9.1f} s] {e.kind.value:<16}"
    if e.behavior and e.kind.value.startswith("behavior"):
        head += f" ({' '.join(e.behavior)})"
    if e.action:
        head += f" {e.action}({', '.join(e.args)})"
    tail = " ".join(x for x in (e.status, e.subject, e.reason) if x)
    if e.result is not None:
        r = e.result
        tail += (f"\n  result: {r.outcome.value} at {r.place}; {len(r.behaviors_done)} behaviors, {r.replans} re-plans,"
                 f" {r.sim_duration:.1f} s simulated (first plan {r.planned_duration:.1f} s, lost {r.lost_time:.1f} s)")
    return f"{head} {tail}".rstrip()


_QUIET = {"planned", "behavior_done", "failure", "replanning", "finished"}


def cmd_run(args: argparse.Namespace) -> int:

    from schemas import Keys, PlanRequest, TaskKind, TosmError, decode
    from schemas.robot import CancelRequest, TaskEvent, TaskOutcome, TaskReply
    from services.common.client import NoReply, request
    from services.common.lifecycle import open_session, wait_for_stop
    from tosmnav.commands import _client_settings, _fail, no_reply

    keys = Keys(args.namespace)
    with open_session(_client_settings(args)) as session:
        if args.cancel:
            msg: Any = CancelRequest(robot=args.robot, task_id=args.task_id)
            key = keys.robot(args.robot, "cancel")
        else:
            msg = PlanRequest(robot=args.robot, task=TaskKind(args.task), goal=args.goal, stuff=args.stuff,
                              pickup=args.pickup, places=tuple(p for p in args.places.split(",") if p),
                              region=args.region, return_home=args.return_home, start=args.start,
                              assigned_at=args.assigned_at, request_id=args.task_id)
            key = keys.robot(args.robot, "task")
        done = threading.Event()
        state: dict[str, Any] = {"task": None, "early": [], "outcome": None}
        lock = threading.Lock()

        def show(e: TaskEvent) -> None:
            if not args.quiet or e.kind.value in _QUIET:
                print(format_event(e), flush=True)
            if e.final:
                state["outcome"] = e.result.outcome if e.result else None
                done.set()

        def on_event(sample: Any) -> None:
            try:
                e = decode(sample.payload.to_bytes(), TaskEvent)
            except TosmError:
                return
            with lock:
                if state["task"] is None:
                    state["early"].append(e)
                elif e.task_id == state["task"]:
                    show(e)

        sub = None if args.cancel else session.declare_subscriber(keys.robot(args.robot, "events"), on_event)
        try:
            try:
                reply = request(session, key, msg, TaskReply, 30.0)
            except NoReply:
                raise no_reply(session, keys, key, 30.0) from None
            except TosmError as exc:
                return _fail(exc)
            verb = "cancel" if args.cancel else "task"
            print(f"{verb} {reply.task_id or '-'} on {reply.robot}: {'accepted' if reply.accepted else 'refused'}"
                  + (f" — {reply.reason}" if reply.reason else ""), flush=True)
            if args.cancel or not reply.accepted:
                return 0 if reply.accepted else 1
            with lock:
                state["task"] = reply.task_id
                for e in state["early"]:
                    if e.task_id == reply.task_id:
                        show(e)
            if not wait_for_stop(done, args.timeout):  # in slices: Ctrl-C taken by a zenoh thread still ends it
                print(f"the task did not end within {args.timeout:.0f} s", file=sys.stderr)
                return 1
        finally:
            if sub is not None:
                sub.undeclare()
    return 0 if state["outcome"] is TaskOutcome.SUCCEEDED else 1


def main(argv: list[str] | None = None) -> int:
    from tosmnav.cli import main as cli_main

    return cli_main(["gateway", *(sys.argv[1:] if argv is None else argv)], own_process=argv is None)
