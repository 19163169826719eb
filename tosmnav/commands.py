"""What each `tosmnav` subcommand does (argparse lives in cli.py)."""

from __future__ import annotations

import argparse
import functools
import json
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from schemas import ErrorCode, ErrorReply, Keys, TosmError, decode
from services.common.client import SPARQL_QUERY, NoReply, request_bytes, request_plan, service_infos
from services.common.lifecycle import (
    SHUTDOWN_BUDGET,
    STORE_SHUTDOWN_BUDGET,
    ShutdownWatchdog,
    install_stop_signals,
    instance_id,
    open_session,
    run_service,
    wait_for_stop,
)
from services.common.logs import get_logger, kv, setup_logging
from services.common.zconfig import ZenohSettings, parse_override

from .processes import ProcessGroup, wait_for_services

if TYPE_CHECKING:
    from services.knowledge.sparql_limits import SparqlLimits

__all__ = ["dispatch", "settings_from", "wait_for_services", "SiteProcesses", "no_reply"]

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
    from services.knowledge.config import sparql_settings
    from services.knowledge.core import KnowledgeCore
    from services.knowledge.readers import ReaderPool
    from services.knowledge.sites import resolve_site
    from services.knowledge.store import TripleStore

    try:
        limits, readers = sparql_settings(args)
    except ValueError as exc:
        raise TosmError(str(exc), ErrorCode.BAD_REQUEST) from None
    if args.replica:
        return _knowledge_replica(args, limits, readers)
    turtle = functools.cache(lambda: resolve_site(args.site).turtle)  # not needed by a store that holds the map
    if args.store is None or not args.store.exists():
        turtle()  # a misspelt site is refused before anything is made
    t0 = time.perf_counter()
    early: list[ReaderPool] = []  # readers started from the store while the map loads (a start from its facts file)

    def start_readers(store: TripleStore) -> None:
        pool = ReaderPool(lambda: store.checkpoint() or store.dump(), size=readers)
        early.append(pool)
        pool.start(store.revision() or 0)

    try:
        core = KnowledgeCore(turtle, site_name=args.site, store_path=args.store, freeze=True, on_store=start_readers)
        turtle.cache_clear()  # the text is in the store now (11 MB at x100)
        log.info("map loaded", extra=kv(site=args.site, revision=core.revision,
                                        ms=round((time.perf_counter() - t0) * 1e3, 1),
                                        inferred=core.inferred_count(), from_closure=core.started_from_closure,
                                        from_facts_file=core.started_from_cache, readers_started_early=bool(early)))
        keys = Keys(args.namespace)
        # a clean stop writes the store's facts and records files (the next start reads them): seconds
        # for a campus map on a loaded machine, within the process group's 15 s before SIGKILL
        budget = SHUTDOWN_BUDGET if args.store is None else STORE_SHUTDOWN_BUDGET
        return run_service("knowledge", settings_from(args), keys,
                           knowledge_setup(core, keys, limits=limits, readers=readers, pool=early[0] if early else None),
                           budget=budget)
    finally:
        for pool in early:
            pool.close()  # after the service's own close (a second close does nothing), or a failed start


def _knowledge_replica(args: argparse.Namespace, limits: SparqlLimits, readers: int) -> int:
    from schemas.replica import REPLICA_SERVICE
    from services.knowledge.replica_adapter import replica_setup

    if args.store is not None:
        raise TosmError("a read replica keeps its map in memory (the primary's --store is the durable one); "
                        "drop --store", ErrorCode.BAD_REQUEST)
    if not (args.replica_wait >= 0 and args.replica_check > 0):
        raise TosmError("--replica-wait must be >= 0 and --replica-check > 0 seconds", ErrorCode.BAD_REQUEST)
    keys = Keys(args.namespace)
    return run_service(REPLICA_SERVICE, settings_from(args), keys,
                       replica_setup(keys, limits=limits, readers=readers, wait_s=args.replica_wait,
                                     check_s=args.replica_check))


def cmd_planner(args: argparse.Namespace) -> int:
    from services.planner.adapter import planner_setup

    keys = Keys(args.namespace)
    return run_service("planner", settings_from(args), keys, planner_setup(keys))


def cmd_router(args: argparse.Namespace) -> int:
    stop = threading.Event()
    install_stop_signals(stop)
    # a config file's own endpoints (TLS, say) win over the loopback default
    listen = tuple(args.listen) or (() if args.config is not None else ("tcp/127.0.0.1:7447",))
    keys = Keys(args.namespace)
    watchdog = ShutdownWatchdog("router")
    try:
        with open_session(settings_from(args, mode="router", listen=listen)) as session:
            token = session.liveliness().declare_token(keys.alive("router", instance_id()))
            log.info("router ready", extra=kv(zid=str(session.zid()), listen=list(listen)))
            wait_for_stop(stop)
            watchdog.arm()
            token.undeclare()
    finally:
        watchdog.disarm()
    return 0


# what `tosmnav up` starts by default: enough for `tosmnav run` (a gateway) and map updates from sensors
SITE_SERVICES = ("knowledge", "planner", "gateway", "perception", "dispatcher", "console")
CONSOLE_ADDRESS = "127.0.0.1:8080"


def console_address(preferred: str = CONSOLE_ADDRESS) -> str:
    """Where `up` puts the console: 127.0.0.1:8080, or a free loopback port when that one is taken."""
    import socket

    from services.common.zconfig import free_port

    host, _, port = preferred.rpartition(":")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, int(port)))
            return preferred
        except OSError:
            return f"{host}:{free_port(host)}"


class SiteProcesses(ProcessGroup):
    """A router plus one process per service, all on this machine; stopped by SIGINT, by pid."""

    def __init__(self, endpoint: str, services: list[str], *, site: str = "paper", store: Path | None = None,
                 namespace: str = "tosm", log_dir: Path | None = None,
                 extra_args: dict[str, list[str]] | None = None) -> None:
        super().__init__(log_dir=log_dir)
        self.endpoint = endpoint
        self.services = services
        self.site = site
        self.store = store
        self.namespace = namespace
        self.extra_args = extra_args or {}

    def start(self, services: list[str] | None = None) -> None:
        """The router, then `services` (default: all of them); the rest can follow with `start_service`."""
        self.spawn("router", "router", "--listen", self.endpoint, "--namespace", self.namespace)
        for svc in self.services if services is None else services:
            self.start_service(svc)

    def start_service(self, svc: str) -> None:
        argv = [svc, "--mode", "peer", "--connect", self.endpoint, "--namespace", self.namespace]
        if svc == "knowledge":
            argv += ["--site", self.site]
            if self.store is not None:
                argv += ["--store", str(self.store)]
        self.spawn(svc, *argv, *self.extra_args.get(svc, []))

    def __enter__(self) -> SiteProcesses:
        self.start()
        return self


def cmd_up(args: argparse.Namespace) -> int:
    if args.layout is not None:
        from .cmd_deploy import cmd_site

        return cmd_site(argparse.Namespace(layout=args.layout, host=args.host, only=[], dry_run=False, log_dir=None))
    endpoint = (args.listen or ["tcp/127.0.0.1:7447"])[0]
    services = [s for s in args.services.split(",") if s]
    keys = Keys(args.namespace)
    stop = threading.Event()
    install_stop_signals(stop)
    console = console_address() if "console" in services else ""
    site = SiteProcesses(endpoint, services, site=args.site, store=args.store, namespace=args.namespace,
                         extra_args={"console": ["--http", console]} if console else None)
    site.start()
    try:
        with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as session:
            wait_for_services(session, keys, services, 60.0, site.check_alive)
        print(f"tosmnav site up on {endpoint}: {', '.join(services)} (Ctrl-C stops)"
              + (f"; the console: http://{console}/" if console else ""), flush=True)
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


# the service that serves a key, by the key's first part under the namespace
_SERVES = {"knowledge": "knowledge", "planner": "planner", "robot": "gateway", "world": "gateway",
           "perception": "perception"}


def no_reply(session: Any, keys: Keys, key: str, timeout: float) -> TosmError:
    """Why a query got no reply, where that can be told: a router's access control drops a denied
    query without a word, so if the service that serves `key` is alive, say it may be denied."""
    parts = key.split("/")
    rest = parts[len(keys.namespace.split("/")):]
    service = rest[1] if rest[:1] == ["info"] and len(rest) > 1 else _SERVES.get(rest[0] if rest else "", "")
    alive = bool(service) and any(
        r.ok is not None for r in session.liveliness().get(keys.alive(service, "*"), timeout=min(timeout, 2.0)))
    if alive:
        return TosmError(f"the {service} service is up but sent no reply to {key} within {timeout:g} s: the "
                         "router's access control may deny this identity that query (deploy/README.md), or "
                         "the service is overloaded (try a longer --timeout)", ErrorCode.FORBIDDEN)
    who = f"no {service} service" if service else "no service"
    return TosmError(f"{who} answers {key}: is the site up? (tosmnav status)", ErrorCode.UNAVAILABLE)


def _get_one(session: Any, key: str, payload: bytes, encoding: str, timeout: float,
             keys: Keys | None = None) -> tuple[bool, bytes, str]:
    import zenoh

    for r in session.get(key, payload=payload, encoding=zenoh.Encoding(encoding), timeout=timeout):
        if r.ok is not None:
            return True, r.ok.payload.to_bytes(), str(r.ok.encoding)
        return False, r.err.payload.to_bytes(), str(r.err.encoding)
    raise no_reply(session, keys or Keys(key.split("/")[0]), key, timeout)


def _fail(err: TosmError | bytes) -> int:
    """An error reply: the service answered and refused (no answer at all is `no_reply`'s)."""
    if isinstance(err, bytes):
        try:
            reply = decode(err, ErrorReply)
        except TosmError:
            print(f"error: {err[:500]!r}", file=sys.stderr)
            return 1
        err = TosmError(reply.message, reply.code)
    print(f"error {err.code.value}: {err.message}", file=sys.stderr)
    return 1


def cmd_sparql(args: argparse.Namespace) -> int:
    text = Path(args.query[1:]).read_text() if args.query.startswith("@") else args.query
    keys = Keys(args.namespace)
    with open_session(_client_settings(args)) as session:
        # the service stops the query a little before we give up, so that its timeout error reaches us
        if args.replica == "any":  # the live replicas in turn (the primary when none is live)
            from services.common.client import KnowledgeClient
            from services.common.replica_reads import ReplicaReads

            replicas = ReplicaReads(session, keys)
            try:
                replicas.wait(1, min(2.0, args.timeout / 4))  # their tokens: a round trip after subscribing
                client = KnowledgeClient(session, keys, args.timeout, replicas=replicas)
                payload, enc, key = client.sparql(text, min_revision=args.min_revision, timeout=args.timeout)
            except NoReply:
                raise no_reply(session, keys, keys.sparql, args.timeout) from None
            except TosmError as exc:
                return _fail(exc)
            finally:
                replicas.undeclare()
            sys.stdout.write(payload.decode() + "\n")
            print(f"answered by {key}" + (f" ({enc.partition(';')[2]})" if ";" in enc else ""), file=sys.stderr)
            return 0
        key = keys.sparql
        if args.replica:  # a read replica's key; --min-revision: never a map older than that
            from schemas.keys import valid_chunk
            from schemas.replica import replica_key

            if not valid_chunk(args.replica):
                raise TosmError(f"--replica {args.replica!r} is not an instance name (see `tosmnav status`)",
                                ErrorCode.BAD_REQUEST)
            key = replica_key(keys.namespace, args.replica, "sparql")
        selector = f"{key}?timeout={args.timeout * 0.9:g}"
        if args.min_revision is not None:
            selector += f";min_revision={args.min_revision}"
        try:
            payload, enc = request_bytes(session, selector, text.encode(), SPARQL_QUERY, args.timeout)
        except NoReply:
            raise no_reply(session, keys, key, args.timeout) from None
        except TosmError as exc:
            return _fail(exc)
    sys.stdout.write(payload.decode() + "\n")
    if args.replica:  # where the answer came from, beside (not in) the result
        print(f"answered {enc.partition(';')[2] or 'by ' + key}", file=sys.stderr)
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    from schemas import PlanRequest, TaskKind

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
            reply = request_plan(session, keys, req, args.timeout)
        except NoReply:
            raise no_reply(session, keys, keys.plan, args.timeout) from None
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
            wait_for_stop(stop, args.duration)
        finally:
            rec.stop()
    print(f"recorded {rec.summary()} to {args.file}")
    return 0


REPLAY_UNCHECKABLE = 3  # exit code of replay --check on a recording it cannot check (1: differences)


def cmd_replay(args: argparse.Namespace) -> int:
    if args.check:
        from .replay_check import check_recording

        result = check_recording(args.file)
        if result.refused:
            print(f"tosmnav replay: cannot check {args.file}: {result.refused}", file=sys.stderr)
            return REPLAY_UNCHECKABLE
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


def cmd_bench(args: argparse.Namespace) -> int:
    from bench.__main__ import main as bench_main

    return bench_main([*(["--quick"] if args.quick else []), "--out", str(args.out),
                       *(["--only", args.only] if args.only else [])])


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    return run_demo(args.out, port=args.port)


def dump_json(value: Any) -> str:
    return json.dumps(value, indent=2, sort_keys=True)
