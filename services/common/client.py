"""The client half of the bus: ask a queryable, get a typed reply or a typed error.

Every service that asks another (planner and gateway ask knowledge, gateway asks the planner,
perception asks knowledge) and the CLI go through `request()`, so a reply is decoded, and a
failure becomes a `TosmError` with the code the server sent, in one place:

- the server's `tosm.ErrorReply` -> `TosmError(message, code)`;
- no reply within `timeout` (zenoh answers with its own "Timeout" error) -> `ErrorCode.TIMEOUT`;
- no queryable matches the key at all -> `ErrorCode.UNAVAILABLE`.

`KnowledgeClient` is the one client of the knowledge service (on-demand databases kept and patched
from deltas, map updates, the robots the map knows).
"""

from __future__ import annotations

import json
import threading
from typing import Any, TypeVar

from schemas import (
    DecodeError,
    ErrorCode,
    ErrorReply,
    Keys,
    MapChanged,
    MapUpdate,
    Message,
    OnDemandDatabase,
    OnDemandDelta,
    OnDemandRequest,
    ServiceInfo,
    TosmError,
    UpdateAck,
    decode,
    decode_any,
    encode,
)
from schemas.ondemand import patch

from .bus import msgpack_encoding

__all__ = ["request", "request_bytes", "raise_error_reply", "service_infos", "KnowledgeClient", "NoReply",
           "SPARQL_QUERY"]

M = TypeVar("M", bound=Message)
SPARQL_QUERY = "application/sparql-query"
_ZENOH_TIMEOUT = b"Timeout"  # the payload of the error reply zenoh itself gives when a query times out
_ROBOTS = "SELECT DISTINCT ?r WHERE { GRAPH ?g { ?r a <https://w3id.org/tosmnav/tosm#Robot> } } ORDER BY ?r"


class NoReply(TosmError):
    """No service answered (UNAVAILABLE) or none in time (TIMEOUT), as opposed to an error reply:
    a command line can tell "is the site up?" from "the service refused"."""


def raise_error_reply(key: str, payload: bytes, timeout: float) -> None:
    """Raise the `TosmError` an error reply stands for (always raises)."""
    try:
        err = decode(payload, ErrorReply)
    except DecodeError:
        if payload == _ZENOH_TIMEOUT:
            raise NoReply(f"no reply on {key} within {timeout} s", ErrorCode.TIMEOUT) from None
        raise TosmError(f"{key} answered with an error that is not a tosm.ErrorReply: {payload[:200]!r}",
                        ErrorCode.INTERNAL) from None
    raise TosmError(err.message, err.code)


def request_bytes(session: Any, key: str, payload: bytes, encoding: str, timeout: float) -> tuple[bytes, str]:
    """Send one query; the first reply's payload and encoding, or the typed error it stands for."""
    import zenoh

    for r in session.get(key, payload=payload or None, encoding=zenoh.Encoding(encoding), timeout=timeout):
        if r.ok is not None:
            return bytes(r.ok.payload.to_bytes()), str(r.ok.encoding)
        raise_error_reply(key, bytes(r.err.payload.to_bytes()), timeout)
    raise NoReply(f"no service answers {key}: is it running?", ErrorCode.UNAVAILABLE)


def request(session: Any, key: str, message: Message, reply_type: type[M], timeout: float) -> M:
    """Send `message` to the queryable on `key` and decode its reply as `reply_type`."""
    payload, _enc = request_bytes(session, key, encode(message), msgpack_encoding(message.TYPE), timeout)
    return decode(payload, reply_type)


def service_infos(session: Any, keys: Keys, service: str = "*", instance: str = "*",
                  timeout: float = 2.0) -> list[ServiceInfo]:
    """Ask every matching `<ns>/info/<service>/<instance>` who it is (replies that fail are skipped:
    a service going down while asked is not an error of the asker)."""
    out: list[ServiceInfo] = []
    for r in session.get(keys.info(service, instance), timeout=timeout):
        if r.ok is None:
            continue
        try:
            out.append(decode(bytes(r.ok.payload.to_bytes()), ServiceInfo))
        except DecodeError:
            continue
    return out


class KnowledgeClient:
    """The knowledge service as seen by the services that ask it.

    Each robot's on-demand database is kept until a MapChanged (or the ack of an update sent
    through this client) says the map moved on; then the next request asks for the change since
    the revision held (`OnDemandRequest.since`) and patches it, so a re-plan moves a few records,
    not the map."""

    def __init__(self, session: Any, keys: Keys, timeout: float = 5.0) -> None:
        self.session = session
        self.keys = keys
        self.timeout = timeout
        self._cache: dict[str, OnDemandDatabase] = {}
        self._revision = -1  # the newest map revision seen (events and replies)
        self._lock = threading.Lock()

    def on_event(self, sample: Any) -> None:
        """Subscriber callback for `<ns>/knowledge/events`."""
        self.on_event_bytes(bytes(sample.payload.to_bytes()))

    def on_event_bytes(self, payload: bytes) -> None:
        try:
            ev = decode(payload, MapChanged)
        except TosmError:
            return
        self._seen(ev.revision)

    def _seen(self, revision: int) -> None:
        with self._lock:
            self._revision = max(self._revision, revision)

    def __call__(self, robot: str, assigned_at: float | None) -> OnDemandDatabase:
        return self.ondemand(robot, assigned_at)

    def ondemand(self, robot: str, assigned_at: float | None = None) -> OnDemandDatabase:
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
        req = OnDemandRequest(robot=robot, assigned_at=assigned_at, since=held.revision if held is not None else None)
        payload, _enc = request_bytes(self.session, self.keys.ondemand(robot), encode(req),
                                      msgpack_encoding(OnDemandRequest.TYPE), self.timeout)
        msg = decode_any(payload)
        if isinstance(msg, OnDemandDelta) and held is not None:
            return patch(held, msg)
        if isinstance(msg, OnDemandDatabase):
            return msg
        raise TosmError(f"the knowledge service answered {robot}'s database with a {msg.TYPE}", ErrorCode.INTERNAL)

    def update(self, update: MapUpdate) -> UpdateAck:
        """Apply a batch of changes; the databases held are stale from the ack's revision on."""
        ack = request(self.session, self.keys.update, update, UpdateAck, self.timeout)
        self._seen(ack.revision)
        return ack

    def robots(self) -> tuple[str, ...]:
        """The local names of the robots the map knows, sorted."""
        payload, _enc = request_bytes(self.session, self.keys.sparql, _ROBOTS.encode(), SPARQL_QUERY, self.timeout)
        try:
            rows = json.loads(payload)["results"]["bindings"]
            return tuple(b["r"]["value"].rsplit("#", 1)[-1] for b in rows)
        except (ValueError, KeyError, TypeError) as exc:
            raise TosmError(f"the knowledge service answered the robot query with {payload[:200]!r}: {exc}",
                            ErrorCode.INTERNAL) from None
