"""The console on Zenoh: the bus calls the HTTP side makes, the subscriptions that feed the live
state, the page's event streams and the Foxglove server, and the HTTP server's lifecycle.

Declares (all under the namespace): `info/console/<instance>`, subscribers on `robot/*/state`, `robot/*/events`,
`planner/intent/*`, `fleet/events/*`, `knowledge/events` and a liveliness subscriber on
`alive/knowledge/*` (a new knowledge service may hold another map). It asks `knowledge/sparql`,
`knowledge/sparql-update`, `knowledge/ondemand/<robot>`, `planner/plan/<robot>` (or `planner/plan`
when no replica owns the robot) and `fleet/*`.
Nothing is polled: the site model is re-read (as deltas) only when the map changed since it was
last read and someone asks for it.
"""

from __future__ import annotations

import dataclasses
import socket
import threading
from pathlib import Path
from typing import Any

from schemas import (
    DecodeError,
    Keys,
    MapChanged,
    OnDemandDatabase,
    PlanReply,
    PlanRequest,
    UpdateAck,
    decode,
    decode_any,
)
from schemas.fleet import (
    FleetCancelReply,
    FleetCancelRequest,
    SubmitReply,
    SubmitRequest,
    TaskList,
    TasksRequest,
    fleet_key,
)
from services.common.bus import serve_info
from services.common.client import KnowledgeClient, request, request_bytes, request_plan
from services.common.logs import get_logger, kv
from services.common.replica_reads import ReplicaReads

from .core import Access, Role
from .live import Hub, LiveState
from .sitemap import site_model

__all__ = ["ConsoleConfig", "ZenohConsoleBus", "console_setup", "bind"]

log = get_logger("console")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ConsoleConfig:
    host: str = "127.0.0.1"
    port: int = 8080
    tokens: dict[str, Role] = dataclasses.field(default_factory=dict)
    foxglove_port: int | None = None  # None: no Foxglove server
    timeout: float = 30.0  # seconds for a bus request (a submit plans every robot: up to 120)
    tls_cert: Path | None = None  # PEM: HTTPS, and wss:// for Foxglove
    tls_key: Path | None = None
    read_replicas: bool = False  # SPARQL queries and on-demand reads through the knowledge read replicas


def bind(host: str, port: int) -> socket.socket:
    """The listening socket, bound now, so that a port in use is an error at start, not later."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host.strip("[]"), port))
    except OSError as exc:
        sock.close()
        from schemas import ErrorCode, TosmError

        raise TosmError(f"cannot listen on {host}:{port}: {exc.strerror or exc} (another console? pick "
                        "another --http HOST:PORT)", ErrorCode.UNAVAILABLE) from None
    sock.listen(128)
    return sock


def media_type(encoding: str) -> str:
    """A reply's encoding as an HTTP media type: a read replica's `;revision=N` and `;forwarded`
    say where the answer came from, not what it is."""
    kept = [p for p in encoding.split(";") if not p.strip().startswith("revision=") and p.strip() != "forwarded"]
    return ";".join(kept)


class ZenohConsoleBus:
    """The `web.ConsoleBus` on a Zenoh session; thread-safe."""

    def __init__(self, session: Any, keys: Keys, timeout: float = 30.0, *,
                 replicas: ReplicaReads | None = None) -> None:
        self.session, self.keys, self.timeout = session, keys, timeout
        self.knowledge = KnowledgeClient(session, keys, timeout, replicas=replicas)
        self._lock = threading.Lock()
        self._dbs: dict[str, OnDemandDatabase] = {}
        self._stale = True
        self.on_model: list[Any] = []  # called with the new SiteModel after each re-read

    def stale(self) -> None:
        with self._lock:
            self._stale = True

    def databases(self) -> tuple[dict[str, OnDemandDatabase], int]:
        with self._lock:
            if not self._stale and self._dbs:
                return dict(self._dbs), max(db.revision for db in self._dbs.values())
            self._stale = False
        try:
            dbs = {r: self.knowledge.ondemand(r) for r in self.knowledge.robots()}
        except BaseException:
            self.stale()
            raise
        with self._lock:
            changed = {r: d.revision for r, d in dbs.items()} != {r: d.revision for r, d in self._dbs.items()}
            self._dbs = dbs
        if changed and self.on_model:
            model = site_model(dbs.values())
            for f in self.on_model:
                f(model)
        return dict(dbs), max((db.revision for db in dbs.values()), default=0)

    def sparql(self, text: str, selector: str) -> tuple[bytes, str]:
        """The query's reply and media type, from a read replica when the console reads through
        them (never older than the updates this console was acknowledged), else the primary."""
        payload, enc, _key = self.knowledge.sparql(text, accept=selector)
        return payload, media_type(enc)

    def sparql_update(self, text: str) -> UpdateAck:
        payload, _enc = request_bytes(self.session, self.keys.sparql_update, text.encode(), "application/sparql-update",
                                      self.timeout)
        ack = decode(payload, UpdateAck)
        self.knowledge.saw(ack.revision)  # this console's later reads include its update, replica or not
        return ack

    def submit(self, req: SubmitRequest) -> SubmitReply:
        return request(self.session, fleet_key(self.keys.namespace, "submit"), req, SubmitReply, max(self.timeout, 120.0))

    def tasks(self, req: TasksRequest) -> TaskList:
        return request(self.session, fleet_key(self.keys.namespace, "tasks"), req, TaskList, self.timeout)

    def cancel(self, req: FleetCancelRequest) -> FleetCancelReply:
        return request(self.session, fleet_key(self.keys.namespace, "cancel"), req, FleetCancelReply, self.timeout)

    def plan(self, req: PlanRequest) -> PlanReply:
        return request_plan(self.session, self.keys, req, self.timeout)


def _read_map(bus: ZenohConsoleBus) -> None:
    from schemas import TosmError

    try:
        bus.databases()
    except TosmError as exc:
        log.warning("cannot read the map", extra=kv(code=exc.code.value, error=exc.message))


class _Server:
    """The HTTP server (uvicorn, in its own thread) and the Foxglove server, stopped by `undeclare`."""

    def __init__(self, app: Any, sock: socket.socket, hub: Hub, foxglove: Any, cfg: ConsoleConfig) -> None:
        import uvicorn

        self.hub, self.foxglove, self.sock = hub, foxglove, sock
        config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off",
                                timeout_graceful_shutdown=2, ws="none",
                                ssl_certfile=str(cfg.tls_cert) if cfg.tls_cert else None,
                                ssl_keyfile=str(cfg.tls_key) if cfg.tls_key else None)
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [sock]}, name="console-http",
                                       daemon=True)
        self.thread.start()

    def undeclare(self) -> None:
        self.hub.close()  # open event streams end, so the graceful shutdown has nothing to wait for
        self.server.should_exit = True
        self.thread.join(3.0)
        self.sock.close()
        if self.foxglove is not None:
            self.foxglove.stop()


def console_setup(keys: Keys, cfg: ConsoleConfig, sock: socket.socket) -> Any:
    """`run_service`'s setup: subscriptions, the HTTP server on `sock`, the Foxglove server."""
    from .web import build_app

    def setup(session: Any, instance: str) -> list[Any]:
        live, hub = LiveState(), Hub()
        replicas = ReplicaReads(session, keys) if cfg.read_replicas else None
        bus = ZenohConsoleBus(session, keys, cfg.timeout, replicas=replicas)
        fox = None
        if cfg.foxglove_port is not None:
            from .foxglove_live import FoxgloveLive

            tls = (cfg.tls_cert.read_bytes(), cfg.tls_key.read_bytes()) if cfg.tls_cert and cfg.tls_key else None
            fox = FoxgloveLive(cfg.host, cfg.foxglove_port, tls=tls)
            bus.on_model.append(fox.set_model)
        ns = keys.namespace

        def on_sample(sample: Any) -> None:
            key = str(sample.key_expr)
            try:
                msg = decode_any(bytes(sample.payload.to_bytes()))
            except DecodeError as exc:
                log.debug("undecodable sample", extra=kv(key=key, error=exc.message))
                return
            if isinstance(msg, MapChanged):
                bus.stale()
            for event in live.apply(msg):
                hub.publish(event)
            if fox is not None:
                fox.on_message(key, msg)

        handles: list[Any] = [session.declare_subscriber(k, on_sample) for k in (
            keys.robot("*", "state"), keys.robot("*", "events"), keys.intent("*"), fleet_key(ns, "events/*"),
            keys.events)]
        def on_knowledge(_sample: Any) -> None:
            bus.stale()
            if fox is not None:  # Foxglove shows the map without anyone asking for it: read it now
                threading.Thread(target=_read_map, args=(bus,), daemon=True).start()

        handles.append(session.liveliness().declare_subscriber(keys.alive("knowledge", "*"), on_knowledge,
                                                               history=True))
        app = build_app(bus, live, hub, Access(cfg.tokens), loopback_only=cfg.host in ("127.0.0.1", "localhost", "::1"))
        handles.append(serve_info(session, keys, "console", instance))
        if replicas is not None:
            handles.append(replicas)  # stop following the replicas' tokens with the rest
        handles.append(_Server(app, sock, hub, fox, cfg))
        if not cfg.tokens and cfg.host not in ("127.0.0.1", "localhost", "::1"):
            log.warning("the console listens beyond loopback without --auth: whoever reaches it may do everything",
                        extra=kv(host=cfg.host))
        host, port = sock.getsockname()[:2]
        scheme = "https" if cfg.tls_cert else "http"
        log.info("console serving", extra=kv(url=f"{scheme}://{host}:{port}/", auth=bool(cfg.tokens),
                                             foxglove=None if fox is None else f"ws://{cfg.host}:{fox.port}"))
        return handles

    return setup
