"""Knowledge read replicas: their keys and the status they report.

A replica declares its own keys, `<ns>/knowledge/replica/<instance>/...`, never the primary's
shared ones: Zenoh gives a query to one complete queryable, so a replica on the shared keys would
take reads (and read-your-writes promises) from the primary at random. Clients that want to
spread reads ask a replica by its key (`KnowledgeClient(replicas=...)` picks one per robot and
sends the `min_revision` that keeps its reads no older than its own writes); everything else
keeps asking the primary.
"""

from __future__ import annotations

from .base import Message, message
from .keys import KeyInfo, KeyKind, register_key_rows

__all__ = ["ReplicaStatus", "SnapshotRequest", "SnapshotPage", "replica_key", "replica_key_rows", "REPLICA_SERVICE"]

REPLICA_SERVICE = "knowledge-replica"  # the service name of a replica (liveliness, info)


def replica_key(namespace: str, instance: str, leaf: str) -> str:
    """`<ns>/knowledge/replica/<instance>/<leaf>`: sparql, ondemand/<robot>, update, sparql-update, status,
    events."""
    return f"{namespace}/knowledge/replica/{instance}/{leaf}"


@message("tosm.ReplicaStatus")
class ReplicaStatus(Message):
    """Where a knowledge read replica stands: its revision, and how often it had to catch up."""

    instance: str
    primary: str  # the key its writes go to (the primary's update key)
    revision: int
    applied: int = 0  # deltas (MapChanged) applied since the last snapshot
    catch_ups: int = 0  # snapshots loaded after the first (a missed delta, a lag, a change it cannot replay)
    last_catch_up: str = ""  # why the last one happened
    forwarded: int = 0  # reads sent on to the primary (min_revision not reached in time)
    served: int = 0  # reads answered by the replica itself (SPARQL queries and on-demand databases)


@message("tosm.SnapshotRequest")
class SnapshotRequest(Message):
    """A page of the primary's map at one revision (`<ns>/knowledge/snapshot`): the first ask
    (no cursor) takes the snapshot; the pages after it are asked by its cursor and their number,
    so that a lost reply is asked again."""

    cursor: str = ""
    page: int = 0


@message("tosm.SnapshotPage")
class SnapshotPage(Message):
    """One page of a snapshot: N-Triples of one named graph (the T-box's pages first, then the
    asserted A-box's), every page of a cursor from the same revision."""

    cursor: str
    revision: int
    site: str
    page: int
    pages: int
    graph: str
    ntriples: bytes


def replica_key_rows(ns: str) -> tuple[KeyInfo, ...]:
    mp = "application/msgpack"
    base = f"{ns}/knowledge/replica/<instance>"
    d = "knowledge --replica"
    return (
        KeyInfo(key=f"{ns}/knowledge/snapshot", kind=KeyKind.QUERYABLE,
                payload="tosm.SnapshotRequest -> tosm.SnapshotPage: the T-box and asserted graphs at one revision, "
                        "in pages of a few MB from one snapshot of the store (what a replica loads and catches up "
                        "from, however busy the map)", encoding=mp, declared_by="knowledge"),
        KeyInfo(key=f"{ns}/alive/{REPLICA_SERVICE}/<instance>", kind=KeyKind.LIVELINESS,
                payload="(token, declared once the replica's snapshot is loaded) clients send each robot's reads to "
                        "the live replica that rendezvous hashing of the robot gives (services.common.replica_reads)",
                encoding="-", declared_by=d),
        KeyInfo(key=f"{base}/sparql", kind=KeyKind.QUERYABLE,
                payload="SPARQL 1.1 query (UTF-8 text); selector min_revision=N waits briefly, then forwards",
                encoding="as knowledge/sparql, with `;revision=N` (the replica's) or `;forwarded` in the reply "
                         "encoding", declared_by=d),
        KeyInfo(key=f"{base}/ondemand/<robot>", kind=KeyKind.QUERYABLE,
                payload="as knowledge/ondemand/<robot>; never older than min_revision (waits briefly, then "
                        "forwards to the primary)",
                encoding=mp, declared_by=d),
        KeyInfo(key=f"{base}/update", kind=KeyKind.QUERYABLE,
                payload="refused (forbidden): the error names the primary's key", encoding=mp, declared_by=d),
        KeyInfo(key=f"{base}/sparql-update", kind=KeyKind.QUERYABLE,
                payload="refused (forbidden): the error names the primary's key", encoding=mp, declared_by=d),
        KeyInfo(key=f"{base}/status", kind=KeyKind.QUERYABLE, payload="-> tosm.ReplicaStatus", encoding=mp,
                declared_by=d),
        KeyInfo(key=f"{base}/events", kind=KeyKind.PUT, payload="tosm.ReplicaStatus, after each catch-up from a "
                "snapshot (`last_catch_up` says why)", encoding=mp, declared_by=d),
    )


register_key_rows(15, replica_key_rows)
