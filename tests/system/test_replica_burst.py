"""A read replica under a stream of writes, as processes behind a router: while deltas keep coming
the primary is always a few revisions ahead of it, and that is no reason to load a snapshot (on a
campus map a snapshot takes longer than the map stays unchanged, so it never held): the replica
follows the deltas to the primary's revision with no catch-up, checking the primary every 200 ms (a delta later than that on a loaded machine would read as quiet)."""

from __future__ import annotations

import subprocess
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from schemas import ChangeKind, ErrorReply, Keys, MapChange, MapUpdate, UpdateAck, decode, encode
from schemas.replica import REPLICA_SERVICE, ReplicaStatus, replica_key
from services.common.client import service_infos
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings, free_endpoint
from tests.system.procs import spawn, stop, wait_alive

NS = "t_kreplburst"
KEYS = Keys(NS)
T = "https://w3id.org/tosmnav/tosm#"


def _ok(s: Any, key: str, payload: bytes) -> tuple[bytes, str]:
    replies = list(s.get(key, payload=payload, timeout=30))
    assert len(replies) == 1, key
    r = replies[0]
    assert r.ok is not None, decode(r.err.payload.to_bytes(), ErrorReply)
    return bytes(r.ok.payload.to_bytes()), str(r.ok.encoding)


def _box(i: int) -> bytes:
    return encode(MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=f"burst{i}", object_class="Box",
                                               place="road1", x=0.01 * i, y=0.0, z=0.0),), source="test"))


def test_a_replica_follows_a_stream_of_writes_without_catching_up() -> None:
    ep = free_endpoint()
    zen = ("--namespace", NS, "--mode", "peer", "--connect", ep)
    procs: list[subprocess.Popen[bytes]] = [spawn("router", "--listen", ep, "--namespace", NS)]
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_alive(s, KEYS, "router", proc=procs[0])
            procs.append(spawn("knowledge", "--site", "paper", *zen))
            wait_alive(s, KEYS, "knowledge", proc=procs[1])
            procs.append(spawn("knowledge", "--replica", "--replica-wait", "30", "--replica-check", "0.2", *zen))
            wait_alive(s, KEYS, REPLICA_SERVICE, proc=procs[2])
            (info,) = service_infos(s, KEYS, REPLICA_SERVICE)
            with ThreadPoolExecutor(4) as pool:  # four writers at once: the primary stays ahead while they write
                revs = list(pool.map(lambda i: decode(_ok(s, KEYS.update, _box(i))[0], UpdateAck).revision,
                                     range(60)))
            last = max(revs)
            rk = replica_key(NS, info.instance, "sparql")
            mine, enc = _ok(s, f"{rk}?min_revision={last}", f"ASK {{ GRAPH ?g {{ <{T}burst59> a ?c }} }}".encode())
            assert b"true" in mine and enc.endswith(f";revision={last}"), enc
            st = decode(_ok(s, replica_key(NS, info.instance, "status"), b"")[0], ReplicaStatus)
            assert st.revision == last and st.applied == 60 and st.catch_ups == 0, st
    finally:
        for p in reversed(procs):
            code, out = stop(p)
            assert code == 0, out[-3000:]
