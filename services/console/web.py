"""The console's HTTP side: a Starlette app over a `ConsoleBus` (the adapter's, on Zenoh).

Every endpoint answers JSON, errors as `{code, message}` with the bus's code mapped to an HTTP
status (core.HTTP_STATUS). Blocking bus calls run in Starlette's thread pool, so one slow query
does not hold the event streams. Requests are checked in this order: the Host header (a console
bound to loopback answers only loopback names, against DNS rebinding), the Origin of a request
that changes something (a page of another site may not drive it), the token's role, the body's
size and fields. Routes and their roles are in `ROUTES` and in the served openapi.json.
"""

from __future__ import annotations

import asyncio
import collections
import json
import urllib.parse
from collections.abc import AsyncIterator, Awaitable, Callable
from pathlib import Path
from typing import Any, Protocol

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response, StreamingResponse
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from schemas import ErrorCode, OnDemandDatabase, PlanReply, PlanRequest, TosmError, UpdateAck
from schemas.codec import MAX_PAYLOAD
from schemas.fleet import (
    FleetCancelReply,
    FleetCancelRequest,
    FleetTaskState,
    SubmitReply,
    SubmitRequest,
    TaskList,
    TasksRequest,
)

from .core import (
    MAX_BODY,
    Access,
    NoToken,
    Role,
    check_name,
    error_body,
    http_status,
    message_json,
    plan_from_json,
    submit_from_json,
)
from .live import Event, Hub, LiveState
from .sitemap import map_json, options, robot_json, site_model
from .sparql import JSON, TSV, json_to_tsv, negotiate

__all__ = ["ConsoleBus", "build_app", "STATIC", "OPENAPI"]

HERE = Path(__file__).parent
STATIC = HERE / "static"
OPENAPI = HERE / "openapi.json"
_QUEUE = 1000  # events a slow page may lag behind before its oldest are dropped
_KEEPALIVE = 15.0  # seconds between comments on a quiet event stream (proxies close idle ones)


class ConsoleBus(Protocol):
    """What the console asks of the bus (services/console/adapter.py answers on Zenoh)."""

    def sparql(self, text: str, selector: str) -> tuple[bytes, str]: ...
    def sparql_update(self, text: str) -> UpdateAck: ...
    def submit(self, req: SubmitRequest) -> SubmitReply: ...
    def tasks(self, req: TasksRequest) -> TaskList: ...
    def cancel(self, req: FleetCancelRequest) -> FleetCancelReply: ...
    def plan(self, req: PlanRequest) -> PlanReply: ...
    def databases(self) -> tuple[dict[str, OnDemandDatabase], int]: ...


def _error(exc: TosmError) -> JSONResponse:
    status = 401 if isinstance(exc, NoToken) else http_status(exc.code)  # 401: authenticate first
    return JSONResponse(error_body(exc.code, exc.message), status_code=status)


class _App:
    def __init__(self, bus: ConsoleBus, live: LiveState, hub: Hub, access: Access, loopback_only: bool) -> None:
        self.bus, self.live, self.hub, self.access = bus, live, hub, access
        self.loopback_only = loopback_only
        self._map: tuple[int, dict[str, Any]] | None = None

    # -------------------------------------------------------------- checks
    def _guard(self, request: Request, role: Role | None) -> TosmError | None:
        host_header = request.headers.get("host") or ""
        try:
            host = urllib.parse.urlsplit("//" + host_header).hostname or ""
        except ValueError:
            host = ""
        if self.loopback_only and host not in ("127.0.0.1", "localhost", "::1"):
            return TosmError(f"this console answers loopback names only, not Host {host_header[:60]!r}",
                             ErrorCode.FORBIDDEN)
        origin = request.headers.get("origin")
        if request.method not in ("GET", "HEAD") and origin is not None:
            if urllib.parse.urlsplit(origin).netloc != request.headers.get("host"):
                return TosmError(f"a page of {origin[:80]} may not change this site", ErrorCode.FORBIDDEN)
        return None if role is None else self.access.check(request.headers.get("authorization"), role)

    async def _body(self, request: Request, limit: int = MAX_BODY) -> bytes:
        declared = request.headers.get("content-length")
        if declared is not None and declared.isdigit() and int(declared) > limit:
            raise TosmError(f"the body has {declared} bytes; at most {limit} are taken", ErrorCode.TOO_LARGE)
        chunks: list[bytes] = []
        size = 0
        async for chunk in request.stream():
            size += len(chunk)
            if size > limit:
                raise TosmError(f"the body exceeds {limit} bytes", ErrorCode.TOO_LARGE)
            chunks.append(chunk)
        return b"".join(chunks)

    async def _json_body(self, request: Request) -> Any:
        raw = await self._body(request)
        try:
            return json.loads(raw)
        except (ValueError, UnicodeDecodeError) as exc:
            raise TosmError(f"the body is not JSON: {exc}", ErrorCode.DECODE_ERROR) from None
        except RecursionError:
            raise TosmError("the body nests too deeply to be a task", ErrorCode.DECODE_ERROR) from None

    def handler(self, role: Role | None, fn: Callable[[Request], Awaitable[Response]]) -> Callable[[Request], Awaitable[Response]]:
        async def run(request: Request) -> Response:
            denied = self._guard(request, role)
            if denied is not None:
                return _error(denied)
            try:
                return await fn(request)
            except TosmError as exc:
                return _error(exc)
        return run

    # -------------------------------------------------------------- pages
    async def index(self, _r: Request) -> Response:
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-cache"})

    async def openapi(self, _r: Request) -> Response:
        return FileResponse(OPENAPI, media_type="application/json")

    # -------------------------------------------------------------- SPARQL 1.1 Protocol
    async def sparql(self, request: Request) -> Response:
        params = dict(request.query_params)
        query = update = None
        if request.method == "POST":
            ctype = (request.headers.get("content-type") or "").split(";")[0].strip().lower()
            raw = await self._body(request, MAX_PAYLOAD)
            try:
                body = raw.decode("utf-8", errors="strict")
            except UnicodeDecodeError as exc:
                raise TosmError(f"the body is not UTF-8: {exc}", ErrorCode.DECODE_ERROR) from None
            if ctype == "application/sparql-query":
                query = body
            elif ctype == "application/sparql-update":
                update = body
            elif ctype == "application/x-www-form-urlencoded":
                form = urllib.parse.parse_qs(body, keep_blank_values=True)
                params.update({k: v[0] for k, v in form.items()})
            else:
                raise TosmError("POST a query as application/sparql-query, an update as application/sparql-update, "
                                "or either as a form (query= or update=)", ErrorCode.BAD_REQUEST)
        if params.get("default-graph-uri") or params.get("named-graph-uri") or params.get("using-graph-uri"):
            raise TosmError("default-graph-uri and named-graph-uri are not supported: name graphs with GRAPH "
                            "<urn:tosmnav:graph:asserted> (or inferred, tbox) in the query", ErrorCode.BAD_REQUEST)
        query = query if query is not None else params.get("query")
        update = update if update is not None else params.get("update")
        if update is not None:
            if request.method != "POST":
                raise TosmError("a SPARQL Update is sent with POST", ErrorCode.BAD_REQUEST)
            denied = self.access.check(request.headers.get("authorization"), Role.ADMIN)
            if denied is not None:
                raise denied
            ack = await run_in_threadpool(self.bus.sparql_update, update)
            return JSONResponse(message_json(ack))
        if not query:
            raise TosmError("give the query as the `query` parameter (GET or form POST) or as an "
                            "application/sparql-query body", ErrorCode.BAD_REQUEST)
        fmt = negotiate(request.headers.get("accept"), params.get("format") or params.get("output"))
        payload, media = await run_in_threadpool(self.bus.sparql, query, fmt.selector)
        if fmt.solutions == "tsv" and media.startswith(JSON):
            tsv = json_to_tsv(payload)
            if tsv is not None:
                return Response(tsv, media_type=TSV + "; charset=utf-8")
        return Response(payload, media_type=media)

    # -------------------------------------------------------------- the site
    def _dbs(self) -> tuple[dict[str, OnDemandDatabase], int]:
        return self.bus.databases()

    async def map(self, _r: Request) -> Response:
        dbs, revision = await run_in_threadpool(self._dbs)
        if self._map is None or self._map[0] != revision:
            self._map = (revision, await run_in_threadpool(lambda: map_json(site_model(dbs.values()), revision)))
        return JSONResponse(self._map[1])

    async def robots(self, _r: Request) -> Response:
        dbs, revision = await run_in_threadpool(self._dbs)
        queues: dict[str, list[dict[str, Any]]] = {r: [] for r in dbs}
        dispatcher = True
        try:
            tl = await run_in_threadpool(self.bus.tasks, TasksRequest(
                states=(FleetTaskState.ASSIGNED, FleetTaskState.EXECUTING)))
            for t in tl.tasks:
                queues.setdefault(t.robot, []).append({"task_id": t.task_id, "state": t.state.value,
                                                       "task": t.request.task.value})
        except TosmError:
            dispatcher = False  # no dispatcher on the bus: robots have no fleet queues
        out = [{**robot_json(db), **self.live.robot(name), "queue": queues.get(name, []) if dispatcher else None}
               for name, db in sorted(dbs.items())]
        return JSONResponse({"revision": revision, "robots": out})

    async def places(self, request: Request) -> Response:
        robot = request.query_params.get("robot", "")
        if robot:
            check_name(robot, "robot")
        await self._known_robot(robot)
        dbs, _rev = await run_in_threadpool(self._dbs)
        return JSONResponse(options(dbs, robot))

    # -------------------------------------------------------------- tasks and plans
    def _with_replans(self, task: Any) -> dict[str, Any]:
        return {**message_json(task), "replans": self.live.task_replans(task.task_id),
                "progress": self.live.progress(task.robot, task.task_id) if task.robot else None}

    async def list_tasks(self, request: Request) -> Response:
        try:
            states = tuple(FleetTaskState(s) for s in request.query_params.getlist("state"))
        except ValueError:
            raise TosmError(f"state: one of {', '.join(s.value for s in FleetTaskState)}", ErrorCode.BAD_REQUEST) from None
        robot = request.query_params.get("robot", "")
        if robot:
            check_name(robot, "robot")
        tl = await run_in_threadpool(self.bus.tasks, TasksRequest(states=states, robot=robot))
        return JSONResponse({"now": tl.now, "robots": list(tl.robots), "tasks": [self._with_replans(t) for t in tl.tasks]})

    async def _known_robot(self, robot: str) -> None:
        """A robot the map does not have is a 404 here, before the planner or dispatcher is asked."""
        if not robot:
            return
        dbs, _rev = await run_in_threadpool(self._dbs)
        if robot not in dbs:
            raise TosmError(f"no robot {robot!r} in the map; robots: {', '.join(sorted(dbs))}", ErrorCode.UNKNOWN_ROBOT)

    async def submit(self, request: Request) -> Response:
        req = submit_from_json(await self._json_body(request))
        await self._known_robot(req.robot)
        reply = await run_in_threadpool(self.bus.submit, req)
        return JSONResponse(message_json(reply))

    async def get_task(self, request: Request) -> Response:
        task_id = request.path_params["task_id"]
        check_name(task_id, "task_id")
        tl = await run_in_threadpool(self.bus.tasks, TasksRequest(task_ids=(task_id,)))
        if not tl.tasks:
            raise TosmError(f"no task {task_id!r} (see GET /api/tasks)", ErrorCode.NOT_FOUND)
        return JSONResponse(self._with_replans(tl.tasks[0]))

    async def cancel(self, request: Request) -> Response:
        task_id = request.path_params["task_id"]
        check_name(task_id, "task_id")
        reply = await run_in_threadpool(self.bus.cancel, FleetCancelRequest(task_id=task_id, reason="cancelled by an operator"))
        if not reply.cancelled and reply.state is None:
            raise TosmError(reply.reason or f"no task {task_id!r}", ErrorCode.NOT_FOUND)
        return JSONResponse(message_json(reply), status_code=200 if reply.cancelled else 409)

    async def plan(self, request: Request) -> Response:
        req = plan_from_json(await self._json_body(request))
        await self._known_robot(req.robot)
        reply = await run_in_threadpool(self.bus.plan, req)
        return JSONResponse(message_json(reply))

    # -------------------------------------------------------------- live events (SSE)
    async def events(self, request: Request) -> Response:
        wanted = {t for t in request.query_params.get("types", "").split(",") if t}
        loop = asyncio.get_running_loop()
        buf: collections.deque[Event | None] = collections.deque(maxlen=_QUEUE)
        wake = asyncio.Event()

        def push(ev: Event | None) -> None:
            buf.append(ev)
            wake.set()

        def deliver(ev: Event | None) -> None:  # on a Zenoh thread
            if ev is None or not wanted or ev["type"] in wanted:
                try:
                    loop.call_soon_threadsafe(push, ev)
                except RuntimeError:
                    pass  # the server's loop is closed: the stream is gone

        sid = self.hub.subscribe(deliver)

        async def stream() -> AsyncIterator[bytes]:
            try:
                yield b": tosmnav console events\n\n"
                while True:
                    try:
                        await asyncio.wait_for(wake.wait(), _KEEPALIVE)
                    except TimeoutError:
                        yield b": keepalive\n\n"
                        continue
                    wake.clear()
                    while buf:
                        ev = buf.popleft()
                        if ev is None:
                            return
                        yield f"event: {ev['type']}\ndata: {json.dumps(ev['data'], allow_nan=False)}\n\n".encode()
            finally:
                self.hub.unsubscribe(sid)

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


def build_app(bus: ConsoleBus, live: LiveState, hub: Hub, access: Access | None = None, *,
              loopback_only: bool = True) -> Starlette:
    a = _App(bus, live, hub, access or Access(), loopback_only)
    # admins are checked inside /sparql (an update); no route needs only them
    R, Op = Role.READER, Role.OPERATOR  # noqa: N806
    routes = [
        Route("/", a.handler(None, a.index)),  # the page and its files hold no data: no token needed
        Route("/openapi.json", a.handler(None, a.openapi)),
        Route("/sparql", a.handler(R, a.sparql), methods=["GET", "POST"]),
        Route("/api/map", a.handler(R, a.map)),
        Route("/api/robots", a.handler(R, a.robots)),
        Route("/api/places", a.handler(R, a.places)),
        Route("/api/tasks", a.handler(R, a.list_tasks), methods=["GET"]),
        Route("/api/tasks", a.handler(Op, a.submit), methods=["POST"]),
        Route("/api/tasks/{task_id}", a.handler(R, a.get_task), methods=["GET"]),
        Route("/api/tasks/{task_id}", a.handler(Op, a.cancel), methods=["DELETE"]),
        Route("/api/tasks/{task_id}/cancel", a.handler(Op, a.cancel), methods=["POST"]),
        Route("/api/plan", a.handler(R, a.plan), methods=["POST"]),
        Route("/api/events", a.handler(R, a.events)),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    return Starlette(routes=routes, exception_handlers={HTTPException: _http_error, Exception: _crash})


_HTTP_CODES = {404: ErrorCode.NOT_FOUND, 405: ErrorCode.BAD_REQUEST, 413: ErrorCode.TOO_LARGE}


async def _http_error(_r: Request, exc: Exception) -> Response:
    status = getattr(exc, "status_code", 500)
    what = {404: "no such endpoint (see /openapi.json)", 405: "this endpoint does not take that method"}
    return JSONResponse(error_body(_HTTP_CODES.get(status, ErrorCode.BAD_REQUEST), what.get(status, str(getattr(exc, "detail", "")))),
                        status_code=status)


async def _crash(_r: Request, exc: Exception) -> Response:
    return JSONResponse(error_body(ErrorCode.INTERNAL, f"the console failed: {type(exc).__name__}: {exc}"),
                        status_code=500)
