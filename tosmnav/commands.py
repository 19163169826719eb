"""What each `tosmnav` subcommand does (argparse lives in cli.py)."""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from schemas import ErrorCode, Keys, TosmError
from services.common.client import SPARQL_QUERY, NoReply, request, request_bytes, service_infos
from services.common.lifecycle import install_stop_signals, instance_id, open_session, run_service
from services.common.logs import get_logger, kv, setup_logging
from services.common.zconfig import ZenohSettings, parse_override

__all__ = ["dispatch", "settings_from", "wait_for_services", "SiteProcesses"]

log = get_logger("cli")


def settings_from(args: argparse.Namespace, **override: Any) -> ZenohSettings:
    base = ZenohSettings(
        mode=args.mode, listen=tuple(args.listen), connect=tuple(args.connect), config_file=args.config,
        overrides=tuple(parse_override(c) for c in args.cfg), multicast=args.multicast,
    )
    return base.with_(**override) if override else base


def dispatch(args: argparse.Namespace) -> int:
    handler = globals().get("cmd_" + args.command.replace("-", "_"))
    if handler is None:
        raise TosmError(f"unknown command {args.command}", ErrorCode.BAD_REQUEST)
    if hasattr(args, "log_level"):
        setup_logging(args.log_level, args.command)
    else:
        setup_logging("info", args.command)
    return int(handler(args))


# ---------------------------------------------------------------------------------- services


def cmd_knowledge(args: argparse.Namespace) -> int:
    from services.knowledge.adapter import knowledge_setup
    from services.knowledge.core import KnowledgeCore
    from services.knowledge.sites import resolve_site

    site = resolve_site(args.site)
    t0 = time.perf_counter()
    core = KnowledgeCore(site.turtle, site_name=args.site, store_path=args.store)
    log.info("map loaded", extra=kv(site=args.site, revision=core.revision, ms=round((time.perf_counter() - t0) * 1e3, 1),
                                    inferred=len(core.inferred())))
    keys = Keys(args.namespace)
    return run_service("knowledge", settings_from(args), keys, knowledge_setup(core, keys))


def cmd_planner(args: argparse.Namespace) -> int:
    from services.planner.adapter import planner_setup

    keys = Keys(args.namespace)
    return run_service("planner", settings_from(args), keys, planner_setup(keys))


def cmd_router(args: argparse.Namespace) -> int:
    stop = threading.Event()
    install_stop_signals(stop)
    listen = tuple(args.listen) or ("tcp/127.0.0.1:7447",)
    keys = Keys(args.namespace)
    with open_session(settings_from(args, mode="router", listen=listen)) as session:
        token = session.liveliness().declare_token(keys.alive("router", instance_id()))
        log.info("router ready", extra=kv(zid=str(session.zid()), listen=list(listen)))
        stop.wait()
        token.undeclare()
    return 0


class SiteProcesses:
    """A router plus one process per service, all on this machine; stopped by SIGINT, by pid."""

    def __init__(self, endpoint: str, services: list[str], *, site: str = "paper", store: Path | None = None,
                 namespace: str = "tosm", log_dir: Path | None = None,
                 extra_args: dict[str, list[str]] | None = None) -> None:
        self.endpoint = endpoint
        self.services = services
        self.site = site
        self.store = store
        self.namespace = namespace
        self.log_dir = log_dir
        self.extra_args = extra_args or {}
        self.procs: list[tuple[str, subprocess.Popen[bytes]]] = []

    def _spawn(self, name: str, argv: list[str]) -> None:
        out: Any = subprocess.DEVNULL
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out = open(self.log_dir / f"{name}.log", "wb")  # noqa: SIM115 - lives as long as the child
        proc = subprocess.Popen([sys.executable, "-m", "tosmnav", *argv], stdout=out, stderr=out)
        self.procs.append((name, proc))

    def start(self) -> None:
        ns = ["--namespace", self.namespace]
        self._spawn("router", ["router", "--listen", self.endpoint, *ns])
        for svc in self.services:
            argv = [svc, "--mode", "peer", "--connect", self.endpoint, *ns]
            if svc == "knowledge":
                argv += ["--site", self.site]
                if self.store is not None:
                    argv += ["--store", str(self.store)]
            self._spawn(svc, argv + self.extra_args.get(svc, []))

    def check_alive(self) -> None:
        for name, proc in self.procs:
            if proc.poll() is not None:
                raise TosmError(f"{name} exited with code {proc.returncode}", ErrorCode.UNAVAILABLE)

    def stop(self, timeout: float = 15.0) -> dict[str, int]:
        """SIGINT the services, then the router they talk through; SIGKILL what does not exit."""
        codes: dict[str, int] = {}
        services = [(n, p) for n, p in self.procs if n != "router"]
        routers = [(n, p) for n, p in self.procs if n == "router"]
        for group in (services, routers):
            for _name, proc in group:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
            for name, proc in group:
                try:
                    codes[name] = proc.wait(timeout)
                except subprocess.TimeoutExpired:
                    log.warning("did not stop on SIGINT; killing", extra=kv(service=name, pid=proc.pid))
                    proc.kill()
                    codes[name] = proc.wait()
        return codes

    def __enter__(self) -> SiteProcesses:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def wait_for_services(session: Any, keys: Keys, services: list[str], timeout: float,
                      check: Any = None) -> list[str]:
    """Wait (on liveliness, not sleeps) until every named service has a token; return the tokens."""
    deadline = time.monotonic() + timeout
    seen: set[str] = set()
    ready = threading.Event()
    lock = threading.Lock()

    def on_token(sample: Any) -> None:
        parts = str(sample.key_expr).split("/")
        with lock:
            if len(parts) >= 3:
                seen.add(parts[-2])
            if all(s in seen for s in services):
                ready.set()

    sub = session.liveliness().declare_subscriber(keys.alive_all, on_token, history=True)
    try:
        while not ready.wait(0.2):
            if check is not None:
                check()
            if time.monotonic() > deadline:
                missing = sorted(set(services) - seen)
                raise TosmError(f"services not up after {timeout:.0f} s: {', '.join(missing)}", ErrorCode.TIMEOUT)
    finally:
        sub.undeclare()
    return sorted(seen)


def cmd_up(args: argparse.Namespace) -> int:
    if args.layout is not None:
        from .cmd_deploy import cmd_site

        return cmd_site(argparse.Namespace(layout=args.layout, host=args.host, only=[], dry_run=False, log_dir=None))
    endpoint = (args.listen or ["tcp/127.0.0.1:7447"])[0]
    services = [s for s in args.services.split(",") if s]
    keys = Keys(args.namespace)
    stop = threading.Event()
    install_stop_signals(stop)
    site = SiteProcesses(endpoint, services, site=args.site, store=args.store, namespace=args.namespace)
    site.start()
    try:
        with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as session:
            wait_for_services(session, keys, services, 60.0, site.check_alive)
        print(f"tosmnav site up on {endpoint}: {', '.join(services)} (Ctrl-C stops)", flush=True)
        while not stop.wait(0.5):
            site.check_alive()
    finally:
        codes = site.stop()
        log.info("site stopped", extra=kv(exit_codes=codes))
    return 0


# ---------------------------------------------------------------------------------- clients


def _client_settings(args: argparse.Namespace) -> ZenohSettings:
    """Clients connect to the site's router (default: tosmnav up's tcp/127.0.0.1:7447)."""
    if args.connect or args.listen or args.config:
        return settings_from(args)
    return settings_from(args, connect=("tcp/127.0.0.1:7447",))


def cmd_status(args: argparse.Namespace) -> int:
    keys = Keys(args.namespace)
    with open_session(_client_settings(args)) as session:
        tokens = sorted(str(r.ok.key_expr) for r in session.liveliness().get(keys.alive_all, timeout=args.timeout)
                        if r.ok is not None)
    if not tokens:
        print("no live tosmnav services")
        return 1
    for t in tokens:
        parts = t.split("/")
        print(f"{parts[-2]:<14} {parts[-1]}")
    return 0


def _fail(exc: TosmError) -> int:
    """An error reply: the service answered and refused (no answer at all raises NoReply)."""
    print(f"error {exc.code.value}: {exc.message}", file=sys.stderr)
    return 1


def cmd_sparql(args: argparse.Namespace) -> int:
    text = Path(args.query[1:]).read_text() if args.query.startswith("@") else args.query
    keys = Keys(args.namespace)
    with open_session(_client_settings(args)) as session:
        try:
            payload, _enc = request_bytes(session, keys.sparql, text.encode(), SPARQL_QUERY, args.timeout)
        except NoReply:
            raise
        except TosmError as exc:
            return _fail(exc)
    sys.stdout.write(payload.decode() + "\n")
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    from schemas import PlanReply, PlanRequest, TaskKind

    req = PlanRequest(robot=args.robot, task=TaskKind(args.task), goal=args.goal, stuff=args.stuff,
                      pickup=args.pickup, places=tuple(p for p in args.places.split(",") if p), region=args.region,
                      return_home=args.return_home, start=args.start, assigned_at=args.assigned_at,
                      backend=args.backend)
    if args.emit_pddl is not None:
        from services.knowledge.core import KnowledgeCore
        from services.knowledge.sites import resolve_site
        from services.planner.core import PlannerCore

        kc = KnowledgeCore(resolve_site(args.site).turtle, site_name=args.site)
        domain, problem = PlannerCore(ondemand=kc.ondemand).emit_pddl(req, args.emit_pddl)
        print(f"wrote {domain} and {problem}")
        return 0
    keys = Keys(args.namespace)
    with open_session(_client_settings(args)) as session:
        try:
            reply = request(session, keys.plan, req, PlanReply, args.timeout)
        except NoReply:
            raise
        except TosmError as exc:
            return _fail(exc)
    print(f"{reply.status.value}: {len(reply.behaviors)} behaviors, {reply.duration:.1f} s"
          + (f" — {reply.reason}" if reply.reason else ""))
    for i, b in enumerate(reply.behaviors, 1):
        print(f"{i:3d} ({' '.join(b)})")
    return 0 if reply.behaviors or reply.status.value.startswith("solved") else 1


def cmd_record(args: argparse.Namespace) -> int:
    from services.common.recorder import McapRecorder

    keys = Keys(args.namespace)
    stop = threading.Event()
    install_stop_signals(stop)
    with open_session(_client_settings(args)) as session:
        rec = McapRecorder(args.file, keys).attach(session)
        try:
            # ask every service who it is, so that replay --check can rebuild its core
            service_infos(session, keys, timeout=2.0)
            print(f"recording {keys.all} to {args.file} (Ctrl-C stops)", flush=True)
            stop.wait(args.duration)
        finally:
            rec.stop()
    print(f"recorded {rec.count} messages")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    if args.check:
        from .replay_check import check_recording

        result = check_recording(args.file)
        for d in result.differences:
            print(f"DIFF {d}")
        for k in result.skipped:
            print(f"skipped (no core for this key): {k}")
        print(f"replay check: {result.checked} replies checked, {len(result.differences)} differences")
        return 0 if result.ok else 1
    from services.common.replay import read_metadata, republish

    ns = read_metadata(args.file).get("namespace", args.namespace)
    with open_session(_client_settings(args)) as session:
        n = republish(session, args.file, ns, speed=None if args.fast else args.speed)
    print(f"re-published {n} samples")
    return 0


def cmd_tables(args: argparse.Namespace) -> int:
    from .tables import print_tables

    return print_tables(args.site)


def cmd_scenarios(args: argparse.Namespace) -> int:
    from .scenarios import print_scenarios

    return print_scenarios([s for s in args.only.split(",") if s])


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    return run_demo(args.out, port=args.port)


def dump_json(value: Any) -> str:
    return json.dumps(value, indent=2, sort_keys=True)
