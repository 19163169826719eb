"""Zenoh adapter of the planner service.

Declares `<ns>/planner/plan` and `<ns>/info/planner/<instance>` (queryables), puts
`<ns>/planner/intent/<robot>` (each robot's current behavior sequence, a new revision per plan),
and gets `<ns>/knowledge/ondemand/<robot>` from the knowledge service on every request (the change
since the revision it holds: read-your-writes, see RemoteOnDemand).
"""

from __future__ import annotations

import dataclasses
import threading
from typing import Any

from schemas import (
    ErrorCode,
    ErrorReply,
    Keys,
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

__all__ = ["planner_setup", "RemoteOnDemand", "RemoteLookup"]


class RemoteOnDemand:
    """On-demand databases from the knowledge service, read-your-writes: every call asks the
    knowledge service for the change since the revision held (`OnDemandRequest.since`), so the answer
    is never older than the newest update it had acknowledged when the call was made. When nothing
    changed the reply is an empty delta (one small round trip); when something did, a few records.
    MapChanged events are not trusted for freshness (they are not ordered with acks, and anyone who
    may publish could forge a revision)."""

    def __init__(self, session: Any, keys: Keys, timeout: float = 5.0) -> None:
        self.session = session
        self.keys = keys
        self.timeout = timeout
        self._cache: dict[tuple[str, float | None], OnDemandDatabase] = {}
        self._lock = threading.Lock()

    def __call__(self, robot: str, assigned_at: float | None = None,
                 min_revision: int | None = None) -> OnDemandDatabase:
        with self._lock:
            held = self._cache.get((robot, assigned_at))
        try:
            db = self._fetch(robot, assigned_at, held, min_revision)
        except TosmError as exc:
            if held is None or exc.code is not ErrorCode.BAD_REQUEST:
                raise
            db = self._fetch(robot, assigned_at, None, min_revision)  # the delta did not fit: ask for all
        with self._lock:
            self._cache[(robot, assigned_at)] = db
            if len(self._cache) > 4096:
                self._cache.pop(next(iter(self._cache)))
        return db

    def _fetch(self, robot: str, assigned_at: float | None, held: OnDemandDatabase | None,
               min_revision: int | None) -> OnDemandDatabase:
        import zenoh

        payload = encode(OnDemandRequest(robot=robot, assigned_at=assigned_at, min_revision=min_revision,
                                         since=held.revision if held is not None else None))
        for r in self.session.get(self.keys.ondemand(robot), payload=payload,
                                  encoding=zenoh.Encoding(msgpack_encoding(OnDemandRequest.TYPE)),
                                  timeout=self.timeout):
            if r.ok is not None:
                msg = decode_any(r.ok.payload.to_bytes())
                if isinstance(msg, OnDemandDelta) and held is not None:
                    if not (msg.places or msg.removed_places or msg.objects or msg.removed_objects
                            or msg.connections_added or msg.connections_removed) and msg.head == _head(held):
                        return held  # unchanged: keep the object, so the planner's caches hit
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


_DESCRIBE = ("PREFIX tosm: <https://w3id.org/tosmnav/tosm#> SELECT ?k WHERE {{ VALUES ?k {{ tosm:Place tosm:Robot "
             "tosm:Object }} tosm:{name} a ?k }}")


class RemoteLookup:
    """What a name is in the whole map, asked of the knowledge service by SPARQL (only when a
    request names something outside the robot's database: the refusal path)."""

    def __init__(self, session: Any, keys: Keys, timeout: float = 2.0) -> None:
        self.session = session
        self.keys = keys
        self.timeout = timeout

    def __call__(self, name: str) -> str | None:
        import json

        from schemas.keys import valid_chunk

        if not valid_chunk(name):
            return None  # not a name the map can hold (and never spliced into a query)
        query = _DESCRIBE.format(name=name)
        for r in self.session.get(self.keys.sparql, payload=query.encode(), timeout=self.timeout):
            if r.ok is None:
                return None
            kinds = {b["k"]["value"].rsplit("#", 1)[-1] for b in json.loads(r.ok.payload.to_bytes())["results"]["bindings"]}
            return next((w.lower() for w in ("Place", "Robot", "Object") if w in kinds), None)
        return None


def _head(db: OnDemandDatabase) -> OnDemandDatabase:
    return dataclasses.replace(db, places=(), objects=(), connections=())


def planner_setup(keys: Keys, service: str = "planner") -> Any:
    def setup(session: Any, instance: str) -> list[Any]:
        pub = Publisher(session)
        source = RemoteOnDemand(session, keys)
        handlers = PlannerHandlers(PlannerCore(ondemand=source, lookup=RemoteLookup(session, keys)), keys,
                                   on_intent=lambda key, msg: key and pub.put(key, msg))
        out: list[Any] = [serve(session, keys, key, fn, service=service, instance=instance)
                for key, fn in handlers.routes().items()]

        def info(_req: Request) -> Reply:
            msg = ServiceInfo(service=service, instance=instance)
            return Reply(ok=True, payload=encode(msg), encoding=msgpack_encoding(msg.TYPE))

        out.append(serve(session, keys, keys.info(service, instance), info, service=service, instance=instance))
        return out

    return setup
