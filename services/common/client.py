"""The client half of the bus: ask a queryable, get a typed reply or a typed error.

Every service that asks another (planner and gateway ask knowledge, gateway asks the planner,
perception asks knowledge) and the CLI go through `request()`, so a reply is decoded, and a
failure becomes a `TosmError` with the code the server sent, in one place:

- the server's `tosm.ErrorReply` -> `TosmError(message, code)`;
- no reply within `timeout` (zenoh answers with its own "Timeout" error) -> `ErrorCode.TIMEOUT`;
- no queryable matches the key at all -> `ErrorCode.UNAVAILABLE`.

`KnowledgeClient` is the one client of the knowledge service (on-demand databases, read-your-writes,
kept and patched from deltas; map updates; the robots the map knows; what a name is).
"""

from __future__ import annotations

import dataclasses
import json
import threading
import time
from typing import Any, TypeVar

from schemas import (
    DecodeError,
    ErrorCode,
    ErrorReply,
    Keys,
    KnowledgeRevision,
    MapUpdate,
    Message,
    OnDemandDatabase,
    OnDemandDelta,
    OnDemandRequest,
    PlanReply,
    PlanRequest,
    ServiceInfo,
    TosmError,
    UpdateAck,
    decode,
    decode_any,
    encode,
)
from schemas.ondemand import patch

from .bus import msgpack_encoding
from .replica_reads import ReplicaReads
from .revision_probe import ARRIVED, Revision, RevisionProbe

__all__ = ["request", "request_plan", "request_bytes", "raise_error_reply", "service_infos", "KnowledgeClient", "Read", "NoReply",
           "SPARQL_QUERY"]

M = TypeVar("M", bound=Message)
SPARQL_QUERY = "application/sparql-query"
_ZENOH_TIMEOUT = b"Timeout"  # the payload of the error reply zenoh itself gives when a query times out
_DESCRIBE = ("PREFIX tosm: <https://w3id.org/tosmnav/tosm#> SELECT ?k WHERE {{ VALUES ?k {{ tosm:Place tosm:Robot "
             "tosm:Object }} tosm:{name} a ?k }}")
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


def request_plan(session: Any, keys: Keys, req: PlanRequest, timeout: float) -> PlanReply:
    """A plan asked of the robot's owning planner replica on `plan/<robot>` (one hop less than the
    shared `plan`, which forwards there), or of `plan` when no replica declares the robot right
    now (an ownership change, a planner without replicas). A timeout is raised, not re-asked."""
    from schemas.keys import valid_chunk

    if valid_chunk(req.robot):
        try:
            return request(session, keys.plan_robot(req.robot), req, PlanReply, timeout)
        except NoReply as exc:
            if exc.code is not ErrorCode.UNAVAILABLE:
                raise
    return request(session, keys.plan, req, PlanReply, timeout)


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


@dataclasses.dataclass(frozen=True, kw_only=True)
class Read:
    """An on-demand database and the key that answered it."""

    db: OnDemandDatabase
    key: str


class KnowledgeClient:
    """The knowledge service as seen by the services that ask it, read-your-writes: every
    `ondemand` call asks for the change since the revision held (`OnDemandRequest.since`), so the
    answer is never older than the newest update the knowledge service had acknowledged when the
    call was made. When nothing changed the reply is an empty delta (one small round trip) and the
    held object is kept (the planner's caches hit); when something did, a few records are patched.
    MapChanged events are not trusted for freshness: they are not ordered with acks, and whoever
    may publish could forge a revision.

    With databases held for many robots, one `<ns>/knowledge/revision` check in flight answers for
    every caller whose request arrived before it started (`RevisionProbe`): a held database at the service's
    revision now (and of the same service process) is current without asking its robot's key."""

    def __init__(self, session: Any, keys: Keys, timeout: float = 5.0, *,
                 replicas: ReplicaReads | None = None) -> None:
        """With `replicas`, on-demand reads go to the robot's read replica (the primary when none is
        live), each with `min_revision` at least the newest revision this client holds or had
        acknowledged, so a replica never answers from before what this client saw or wrote; for
        another client's writes pass their ack's revision as `min_revision`."""
        self.session = session
        self.keys = keys
        self.timeout = timeout
        self.replicas = replicas
        self._cache: dict[tuple[str, float | None], OnDemandDatabase] = {}
        self._lock = threading.Lock()
        self._floor = 0  # the newest revision this client got in an ack or a database
        self._acked_at = float("-inf")  # when it last got an ack (time.monotonic, as ARRIVED)
        self._turn = -1  # the replica the last SPARQL query went to, in the sorted live ones
        # (robot, assigned_at) -> the epoch of the service process a held database came from, as the
        # last revision check before its fetch saw it (None: not known; the database is asked again)
        self._epochs: dict[tuple[str, float | None], str | None] = {}
        self.probe = RevisionProbe(self._revision, backoff=10.0, unsupported=lambda e: (
            isinstance(e, TosmError) and e.code is ErrorCode.UNAVAILABLE))

    def __call__(self, robot: str, assigned_at: float | None = None) -> OnDemandDatabase:
        return self.ondemand(robot, assigned_at)

    def ondemand(self, robot: str, assigned_at: float | None = None,
                 min_revision: int | None = None) -> OnDemandDatabase:
        return self.read(robot, assigned_at, min_revision).db

    def read(self, robot: str, assigned_at: float | None = None, min_revision: int | None = None) -> Read:
        """A robot's database and the key that answered it (a replica's or the primary's)."""
        line = (robot, assigned_at)
        with self._lock:
            held = self._cache.get(line)
            tag = self._epochs.get(line)
        # a check that started after the request being handled arrived (ARRIVED) holds every update
        # acknowledged before it was sent, and one after this client's last ack holds its own writes
        arrived = ARRIVED.get()
        since = None if arrived is None else max(arrived, self._acked_at)
        if held is not None and self.replicas is None and (min_revision or 0) <= held.revision:
            now = self.probe.current(since)
            if now is not None and now.epoch == tag and now.revision == held.revision:
                return Read(db=held, key=self.keys.ondemand(robot))
            epoch = now.epoch if now is not None else None
        else:  # the epoch seen before the fetch (a restart after it only costs the next read a fetch)
            epoch = self.probe.last_epoch()
            if epoch is None and self.replicas is None:
                now = self.probe.current(since)  # once: this client's first read
                epoch = now.epoch if now is not None else None
        try:
            got = self._fetch(robot, assigned_at, held, min_revision)
        except TosmError as exc:
            if held is None or exc.code is not ErrorCode.BAD_REQUEST:
                raise
            got = self._fetch(robot, assigned_at, None, min_revision)  # the delta did not fit: ask for all
        with self._lock:
            self._cache[line] = got.db
            self._epochs[line] = epoch
            self._floor = max(self._floor, got.db.revision)
            if len(self._cache) > 4096:
                self._epochs.pop(next(iter(self._cache)), None)
                self._cache.pop(next(iter(self._cache)))
        return got

    def _revision(self) -> Revision:
        payload, _enc = request_bytes(self.session, self.keys.revision, b"", "", self.timeout)
        msg = decode(payload, KnowledgeRevision)
        return Revision(revision=msg.revision, epoch=msg.epoch)

    def _fetch(self, robot: str, assigned_at: float | None, held: OnDemandDatabase | None,
               min_revision: int | None) -> Read:
        since = held.revision if held is not None else None
        replica = self.replicas.choose(robot) if self.replicas is not None else None
        if replica is not None and self.replicas is not None:
            with self._lock:
                floor = max(self._floor, since or 0, min_revision or 0)
            req = OnDemandRequest(robot=robot, assigned_at=assigned_at, since=since,
                                  min_revision=floor if floor > 0 else None)
            key = self.replicas.ondemand_key(replica, robot)
            try:
                return Read(db=self._ask(key, req, robot, held), key=key)
            except NoReply as exc:  # gone: an unanswered key goes to the primary, a timeout is raised
                if exc.code is not ErrorCode.UNAVAILABLE:
                    self.replicas.timed_out(replica)  # its token may outlive it by a lease
                    raise
            except TosmError as exc:  # the primary itself is behind the floor: it went back (no store)
                if exc.code is not ErrorCode.STALE or (min_revision or 0) >= floor:
                    raise
                with self._lock:
                    self._floor = 0  # the primary's map is the truth; ask it as a plain client would
        req = OnDemandRequest(robot=robot, assigned_at=assigned_at, min_revision=min_revision, since=since)
        return Read(db=self._ask(self.keys.ondemand(robot), req, robot, held), key=self.keys.ondemand(robot))

    def _ask(self, key: str, req: OnDemandRequest, robot: str, held: OnDemandDatabase | None) -> OnDemandDatabase:
        payload, _enc = request_bytes(self.session, key, encode(req), msgpack_encoding(OnDemandRequest.TYPE),
                                      self.timeout)
        msg = decode_any(payload)
        if isinstance(msg, OnDemandDelta) and held is not None:
            if msg.revision == held.revision:
                return held  # unchanged (a database is a function of its robot, revision and time)
            return patch(held, msg)
        if isinstance(msg, OnDemandDatabase):
            return msg
        raise TosmError(f"the knowledge service answered {robot}'s database with a {msg.TYPE}", ErrorCode.INTERNAL)

    def retain(self, robots: frozenset[str]) -> None:
        """Forget the databases held for robots not in `robots` (a planner replica's own robots)."""
        with self._lock:
            for key in [k for k in self._cache if k[0] not in robots]:
                del self._cache[key]
                self._epochs.pop(key, None)

    def sparql(self, text: str, *, accept: str = "", min_revision: int | None = None,
               timeout: float | None = None) -> tuple[bytes, str, str]:
        """A SPARQL query's reply, its encoding and the key that answered. With `replicas`, queries
        go to the live read replicas in turn (the primary when none is live, or the one asked has
        no queryable), each with `min_revision` at least the newest revision this client holds or
        had acknowledged: never a map from before what this client saw or wrote. A replica that
        lets a query time out is passed over for a while and the timeout raised (not asked again:
        the query may be what is slow)."""
        wait = self.timeout if timeout is None else timeout
        params = [f"timeout={wait * 0.9:g}"] + ([f"accept={accept}"] if accept else [])
        replica, floor = None, 0
        if self.replicas is not None:
            usable = self.replicas.usable()
            if usable:
                with self._lock:
                    self._turn = (self._turn + 1) % len(usable)
                    replica = usable[self._turn]
                    floor = max(self._floor, min_revision or 0)
        if replica is not None and self.replicas is not None:
            key = self.replicas.sparql_key(replica)
            selector = key + "?" + ";".join(params + ([f"min_revision={floor}"] if floor > 0 else []))
            try:
                payload, enc = request_bytes(self.session, selector, text.encode(), SPARQL_QUERY, wait)
                return payload, enc, key
            except NoReply as exc:  # gone: an unanswered key goes to the primary, a timeout is raised
                if exc.code is not ErrorCode.UNAVAILABLE:
                    self.replicas.timed_out(replica)
                    raise
        key = self.keys.sparql
        payload, enc = request_bytes(self.session, key + "?" + ";".join(params), text.encode(), SPARQL_QUERY, wait)
        return payload, enc, key

    def saw(self, revision: int) -> None:
        """`revision` was acknowledged to this client by another way (a SPARQL update's ack): later
        reads through replicas are never older."""
        with self._lock:
            self._floor = max(self._floor, revision)
            self._acked_at = time.monotonic()

    def describe(self, name: str) -> str | None:
        """What a name is in the whole map ("place", "robot", "object") or None, by SPARQL: the
        planner asks only when a request names something outside the robot's database."""
        from schemas.keys import valid_chunk

        if not valid_chunk(name):
            return None  # not a name the map can hold (and never spliced into a query)
        query = _DESCRIBE.format(name=name)
        try:
            payload, _enc = request_bytes(self.session, self.keys.sparql, query.encode(), SPARQL_QUERY, self.timeout)
            kinds = {b["k"]["value"].rsplit("#", 1)[-1] for b in json.loads(payload)["results"]["bindings"]}
        except (TosmError, ValueError, KeyError, TypeError):
            return None  # unknown is the answer when the service cannot tell
        return next((w.lower() for w in ("Place", "Robot", "Object") if w in kinds), None)

    def update(self, update: MapUpdate) -> UpdateAck:
        """Apply a batch of changes (the next `ondemand` call is at the ack's revision or later)."""
        ack = request(self.session, self.keys.update, update, UpdateAck, self.timeout)
        with self._lock:
            self._floor = max(self._floor, ack.revision)
            self._acked_at = time.monotonic()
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
