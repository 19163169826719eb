"""Zenoh adapter of the planner service.

Declares `<ns>/planner/plan` and `<ns>/info/planner/<instance>` (queryables), puts
`<ns>/planner/intent/<robot>` (each robot's current behavior sequence, a new revision per plan),
subscribes `<ns>/knowledge/events` (to know when cached on-demand databases are stale), and gets
`<ns>/knowledge/ondemand/<robot>` from the knowledge service.
"""

from __future__ import annotations

import threading
from typing import Any

from schemas import (
    ErrorCode,
    ErrorReply,
    Keys,
    MapChanged,
    OnDemandDatabase,
    OnDemandDelta,
    OnDemandRequest,
    ServiceInfo,
    TosmError,
    decode,
    decode_any,
    encode,
)
from schemas.ondemand import patch
from services.common.bus import Publisher, Reply, Request, msgpack_encoding, serve

from .core import PlannerCore
from .handlers import PlannerHandlers

__all__ = ["planner_setup", "RemoteOnDemand"]


class RemoteOnDemand:
    """On-demand databases from the knowledge service. Each robot's database is kept until a
    MapChanged says the map moved on; then the next request asks for the change since the revision
    held (`OnDemandRequest.since`) and patches it, so a re-plan moves a few records, not the map."""

    def __init__(self, session: Any, keys: Keys, timeout: float = 5.0) -> None:
        self.session = session
        self.keys = keys
        self.timeout = timeout
        self._cache: dict[str, OnDemandDatabase] = {}
        self._revision = -1  # the newest map revision seen (events and replies)
        self._lock = threading.Lock()

    def on_event(self, sample: Any) -> None:
        try:
            ev = decode(sample.payload.to_bytes(), MapChanged)
        except TosmError:
            return
        with self._lock:
            self._revision = max(self._revision, ev.revision)

    def __call__(self, robot: str, assigned_at: float | None) -> OnDemandDatabase:
        with self._lock:
            held = self._cache.get(robot)
            fresh = held is not None and held.revision >= self._revision
        if held is not None and fresh and (assigned_at is None or held.assigned_at == assigned_at):
            return held
        try:
            db = self._fetch(robot, assigned_at, held)
        except TosmError as exc:
            if held is None or exc.code is not ErrorCode.BAD_REQUEST:
                raise
            db = self._fetch(robot, assigned_at, None)  # the delta did not fit what we hold: ask for all
        with self._lock:
            self._revision = max(self._revision, db.revision)
            self._cache[robot] = db
        return db

    def _fetch(self, robot: str, assigned_at: float | None, held: OnDemandDatabase | None) -> OnDemandDatabase:
        import zenoh

        payload = encode(OnDemandRequest(robot=robot, assigned_at=assigned_at,
                                         since=held.revision if held is not None else None))
        for r in self.session.get(self.keys.ondemand(robot), payload=payload,
                                  encoding=zenoh.Encoding(msgpack_encoding(OnDemandRequest.TYPE)),
                                  timeout=self.timeout):
            if r.ok is not None:
                msg = decode_any(r.ok.payload.to_bytes())
                if isinstance(msg, OnDemandDelta) and held is not None:
                    return patch(held, msg)
                if isinstance(msg, OnDemandDatabase):
                    return msg
                raise TosmError(f"the knowledge service answered {robot}'s database with a {msg.TYPE}",
                                ErrorCode.INTERNAL)
            err = decode(r.err.payload.to_bytes(), ErrorReply) if r.err.payload.to_bytes()[:1] else None
            if err is not None:
                raise TosmError(err.message, err.code)
            raise TosmError("the knowledge service did not answer in time", ErrorCode.TIMEOUT)
        raise TosmError(f"no knowledge service answers {self.keys.ondemand(robot)}: is it running?",
                        ErrorCode.UNAVAILABLE)


def planner_setup(keys: Keys, service: str = "planner") -> Any:
    def setup(session: Any, instance: str) -> list[Any]:
        pub = Publisher(session)
        source = RemoteOnDemand(session, keys)
        events = session.declare_subscriber(keys.events, source.on_event)
        handlers = PlannerHandlers(PlannerCore(ondemand=source), keys,
                                   on_intent=lambda key, msg: key and pub.put(key, msg))
        out: list[Any] = [events]
        out += [serve(session, keys, key, fn, service=service, instance=instance)
                for key, fn in handlers.routes().items()]

        def info(_req: Request) -> Reply:
            msg = ServiceInfo(service=service, instance=instance)
            return Reply(ok=True, payload=encode(msg), encoding=msgpack_encoding(msg.TYPE))

        out.append(serve(session, keys, keys.info(service, instance), info, service=service, instance=instance))
        return out

    return setup
