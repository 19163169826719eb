"""Key expressions of the tosmnav bus, under a configurable namespace (default `tosm`).

The table in schemas/README.md is generated from `Keys.table()`; a test keeps them equal.
"""

from __future__ import annotations

import dataclasses
import enum
import re

__all__ = ["Keys", "KeyInfo", "KeyKind", "valid_chunk", "MAX_CHUNK", "DEFAULT_NAMESPACE", "register_key_rows"]

DEFAULT_NAMESPACE = "tosm"
_CHUNK = re.compile(r"[A-Za-z0-9_.\-]+\Z")  # with .match: the whole name ("$" lets a final newline through)
#: Longest name in a key chunk: a key expression must fit one Zenoh batch (64 KiB), and no map needs more.
MAX_CHUNK = 256


def valid_chunk(name: str) -> bool:
    """A name usable as one key-expression chunk (no wildcards, slashes or `@`, at most MAX_CHUNK long)."""
    return isinstance(name, str) and len(name) <= MAX_CHUNK and bool(_CHUNK.match(name))


class KeyKind(enum.StrEnum):
    """How a key is used: what a client declares to meet it."""

    PUT = "put"
    QUERYABLE = "queryable"
    LIVELINESS = "liveliness"
    PUT_OR_QUERYABLE = "put / queryable"  # both: puts apply at once, a query gets an ack
    PUT_AND_LATEST = "put + queryable"  # put as it changes; a query gets the latest value


@dataclasses.dataclass(frozen=True, kw_only=True)
class KeyInfo:
    key: str
    kind: KeyKind
    payload: str
    encoding: str
    declared_by: str


_EXTRA_ROWS: list[tuple[int, object]] = []


def register_key_rows(order: int, rows: object) -> None:
    """Let a schema module (robot, perception, ...) add its rows to the key table.

    `rows` is a callable `(namespace) -> tuple[KeyInfo, ...]`; `order` sorts the groups."""
    _EXTRA_ROWS.append((order, rows))
    _EXTRA_ROWS.sort(key=lambda r: r[0])


@dataclasses.dataclass(frozen=True)
class Keys:
    namespace: str = DEFAULT_NAMESPACE

    def __post_init__(self) -> None:
        parts = self.namespace.split("/")
        if not self.namespace or not all(valid_chunk(p) for p in parts):
            raise ValueError(f"namespace {self.namespace!r} must be '/'-separated chunks of [A-Za-z0-9_.-]")

    def _k(self, *chunks: str) -> str:
        return "/".join((self.namespace, *chunks))

    # knowledge
    @property
    def sparql(self) -> str:
        return self._k("knowledge", "sparql")

    @property
    def sparql_update(self) -> str:
        return self._k("knowledge", "sparql-update")

    @property
    def update(self) -> str:
        return self._k("knowledge", "update")

    @property
    def events(self) -> str:
        return self._k("knowledge", "events")

    def ondemand(self, robot: str) -> str:
        return self._k("knowledge", "ondemand", robot)

    @property
    def revision(self) -> str:
        return self._k("knowledge", "revision")

    @property
    def snapshot(self) -> str:
        return self._k("knowledge", "snapshot")

    # planner
    @property
    def plan(self) -> str:
        return self._k("planner", "plan")

    def plan_robot(self, robot: str) -> str:
        """One robot's plans, declared only by the replica that owns the robot (routing by robot)."""
        return self._k("planner", "plan", robot)

    def planner_replica(self, instance: str) -> str:
        """A planner replica's liveliness token; the live ones are the members ownership is hashed over."""
        return self._k("planner", "replica", instance)

    def intent(self, robot: str) -> str:
        return self._k("planner", "intent", robot)

    # robots
    def robot(self, robot: str, leaf: str) -> str:
        return self._k("robot", robot, leaf)

    # perception
    def door(self, door: str) -> str:
        return self._k("perception", "door", door)

    def objects(self, robot: str) -> str:
        return self._k("perception", "objects", robot)

    # plumbing
    def alive(self, service: str, instance: str) -> str:
        return self._k("alive", service, instance)

    def info(self, service: str, instance: str) -> str:
        return self._k("info", service, instance)

    @property
    def alive_all(self) -> str:
        return self._k("alive", "**")

    def tap(self, direction: str, key: str) -> str:
        """Where an adapter re-publishes a query or reply it handled, for the recorder."""
        rest = key[len(self.namespace) + 1:] if key.startswith(self.namespace + "/") else key
        return self._k("_tap", direction, rest)

    @property
    def all(self) -> str:
        return self._k("**")

    def table(self) -> tuple[KeyInfo, ...]:
        extra: list[KeyInfo] = []
        for _order, rows in _EXTRA_ROWS:
            extra.extend(rows(self.namespace))  # type: ignore[operator]
        return (*self._core_table(), *extra)

    def _core_table(self) -> tuple[KeyInfo, ...]:
        ns = self.namespace
        mp = "application/msgpack"
        return (
            KeyInfo(key=f"{ns}/knowledge/sparql", kind=KeyKind.QUERYABLE, payload="SPARQL 1.1 query (UTF-8 text)",
                    encoding="request text/plain or application/sparql-query; reply application/sparql-results+json "
                             "(SELECT/ASK) or application/n-triples (CONSTRUCT/DESCRIBE)",
                    declared_by="knowledge"),
            KeyInfo(key=f"{ns}/knowledge/sparql-update", kind=KeyKind.QUERYABLE,
                    payload="SPARQL 1.1 Update (UTF-8 text) -> tosm.UpdateAck",
                    encoding="application/sparql-update; reply " + mp, declared_by="knowledge (admin only)"),
            KeyInfo(key=f"{ns}/knowledge/update", kind=KeyKind.QUERYABLE, payload="tosm.MapUpdate -> tosm.UpdateAck",
                    encoding=mp, declared_by="knowledge"),
            KeyInfo(key=f"{ns}/knowledge/ondemand/<robot>", kind=KeyKind.QUERYABLE,
                    payload="(empty or tosm.OnDemandRequest) -> tosm.OnDemandDatabase, or tosm.OnDemandDelta when `since` is given", encoding=mp,
                    declared_by="knowledge"),
            KeyInfo(key=f"{ns}/knowledge/revision", kind=KeyKind.QUERYABLE,
                    payload="(empty) -> tosm.KnowledgeRevision: the map's revision now, to check held databases "
                    "for every robot in one round trip", encoding=mp, declared_by="knowledge"),
            KeyInfo(key=f"{ns}/knowledge/events", kind=KeyKind.PUT, payload="tosm.MapChanged", encoding=mp,
                    declared_by="knowledge"),
            KeyInfo(key=f"{ns}/planner/plan", kind=KeyKind.QUERYABLE, payload="tosm.PlanRequest -> tosm.PlanReply",
                    encoding=mp, declared_by="planner"),
            KeyInfo(key=f"{ns}/planner/plan/<robot>", kind=KeyKind.QUERYABLE,
                    payload="tosm.PlanRequest -> tosm.PlanReply (the robot's owner only; `plan` forwards here)",
                    encoding=mp, declared_by="planner (the replica owning <robot>)"),
            KeyInfo(key=f"{ns}/planner/replica/<instance>", kind=KeyKind.LIVELINESS, payload="(token, no payload)",
                    encoding="-", declared_by="planner (each replica)"),
            KeyInfo(key=f"{ns}/planner/intent/<robot>", kind=KeyKind.PUT, payload="tosm.BehaviorSequence",
                    encoding=mp, declared_by="planner"),
            KeyInfo(key=f"{ns}/alive/<service>/<instance>", kind=KeyKind.LIVELINESS, payload="(token, no payload)",
                    encoding="-", declared_by="every service"),
            KeyInfo(key=f"{ns}/info/<service>/<instance>", kind=KeyKind.QUERYABLE, payload="-> tosm.ServiceInfo",
                    encoding=mp, declared_by="every service"),
            KeyInfo(key=f"{ns}/_tap/query/<key>", kind=KeyKind.PUT, payload="tosm.QueryTap", encoding=mp,
                    declared_by="every queryable adapter"),
            KeyInfo(key=f"{ns}/_tap/reply/<key>", kind=KeyKind.PUT, payload="tosm.ReplyTap", encoding=mp,
                    declared_by="every queryable adapter"),
        )
