"""A retried write gets its original ack: in the core, from the store after a restart, and after a
kill -9 of the knowledge process between its commit and its reply."""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import textwrap
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from schemas import (
    ChangeKind,
    ErrorCode,
    ErrorReply,
    Keys,
    MapChange,
    MapUpdate,
    TosmError,
    UpdateAck,
    decode,
    encode,
)
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from services.knowledge.core import KnowledgeCore
from services.knowledge.sites import resolve_site
from tests.conftest import free_port
from tests.system.procs import spawn, stop, wait_alive

KEYS = Keys("tosm")
P = "PREFIX tosm: <https://w3id.org/tosmnav/tosm#>\n"
BOXES = P + "SELECT ?b WHERE { ?b a tosm:Box ; tosm:isInsideOf tosm:road1 }"


@cache
def _site() -> str:
    return resolve_site("paper").turtle


def _box(name: str, rid: str) -> MapUpdate:
    return MapUpdate(changes=(MapChange(kind=ChangeKind.OBJECT_ADDED, subject=name, object_class="Box",
                                        place="road1", x=0.5, y=0.0, z=0.0),), source="test", request_id=rid)


def test_a_retry_gets_the_original_ack_and_no_new_revision() -> None:
    core = KnowledgeCore(_site(), site_name="paper")
    first, event = core.apply_once(_box("box1", "batch-1"))
    assert event is not None and first.revision == 1 and first.request_id == "batch-1"
    again, event2 = core.apply_once(_box("box1", "batch-1"))
    assert again == first and event2 is None and core.revision == 1
    with pytest.raises(TosmError) as exc:  # the same id for other content is no retry
        core.apply_once(_box("box2", "batch-1"))
    assert exc.value.code is ErrorCode.BAD_REQUEST and "used for a different request" in exc.value.message
    other, _ = core.apply_once(_box("box2", "batch-2"))
    assert other.revision == 2
    plain, _ = core.apply_once(_box("box3", ""))  # without an id nothing is remembered
    assert plain.revision == 3


def test_a_retried_sparql_update_with_a_request_id() -> None:
    core = KnowledgeCore(_site(), site_name="paper")
    text = P + 'INSERT DATA { tosm:box9 a tosm:Box ; tosm:isInsideOf tosm:road1 }'
    ack, event = core.sparql_update(text, request_id="sp-1")
    assert event is not None and ack.revision == 1
    assert core.sparql_update(text, request_id="sp-1") == (ack, None) and core.revision == 1


def test_acks_are_kept_with_the_store_and_bounded(tmp_path: Path) -> None:
    store = tmp_path / "s"
    core = KnowledgeCore(_site(), site_name="paper", store_path=store)
    acks = [core.apply_once(_box(f"box{i}", f"b-{i}"))[0] for i in range(3)]
    del core
    reopened = KnowledgeCore(_site(), site_name="paper", store_path=store)
    assert reopened.apply_once(_box("box1", "b-1")) == (acks[1], None) and reopened.revision == 3
    from services.knowledge.acks import AckMemory

    mem = AckMemory(size=2)
    for a in acks:
        add, remove = mem.plan(a, "d")
        mem.remember(add, remove)
    assert mem.recall("b-0", "d") is None and mem.recall("b-2", "d") == acks[2]


_CRASHING = textwrap.dedent("""
    # The knowledge service, except that it is killed (SIGKILL) right after its first commit: the
    # change is in the store, the ack was never sent.
    import os, signal, sys, threading
    from pathlib import Path
    from schemas import Keys
    from services.common.lifecycle import run_service
    from services.common.zconfig import ZenohSettings
    from services.knowledge.adapter import knowledge_setup
    from services.knowledge.core import KnowledgeCore
    from services.knowledge.sites import resolve_site

    ep, store = sys.argv[1], Path(sys.argv[2])
    core = KnowledgeCore(resolve_site("paper").turtle, site_name="paper", store_path=store)
    keys = Keys("tosm")
    inner = knowledge_setup(core, keys)

    def setup(session, instance):
        out = inner(session, instance)
        follow = core.on_commit
        def commit_then_die(c):
            follow(c)
            os.kill(os.getpid(), signal.SIGKILL)
        core.on_commit = commit_then_die
        return out

    run_service("knowledge", ZenohSettings(listen=(ep,)), keys, setup)
""")


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _exits(pid: int, timeout: float) -> bool:
    """Wait for a process that is not our child to end (a pidfd becomes readable when it does)."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return True
    try:
        return bool(select.select([fd], [], [], timeout)[0])
    finally:
        os.close(fd)


def _get(s: Any, key: str, payload: bytes, timeout: float = 20.0) -> list[Any]:
    return list(s.get(key, payload=payload, timeout=timeout))


def test_a_retry_after_kill_9_between_commit_and_ack(tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    store = tmp_path / "store"
    crashing = subprocess.Popen([sys.executable, "-c", _CRASHING, ep, str(store)], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT)
    batch = _box("box7", "lost-ack-1")
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_alive(s, KEYS, "knowledge", proc=crashing)
            readers = _children(crashing.pid)
            assert len(readers) == 2
            replies = _get(s, KEYS.update, encode(batch), timeout=10)
            assert crashing.wait(30) == -9
            assert all(r.ok is None for r in replies)  # no ack reached the client
            assert all(_exits(pid, 15) for pid in readers)  # the readers do not outlive the service
    finally:
        if crashing.poll() is None:
            crashing.kill()
        crashing.communicate()
    proc = spawn("knowledge", "--listen", ep, "--site", "paper", "--store", str(store))
    try:
        with open_session(ZenohSettings(mode="peer", connect=(ep,))) as s:
            wait_alive(s, KEYS, "knowledge", proc=proc)
            (r,) = _get(s, KEYS.update, encode(batch))
            assert r.ok is not None, decode(r.err.payload.to_bytes(), ErrorReply)
            ack = decode(r.ok.payload.to_bytes(), UpdateAck)
            assert ack.revision == 1 and ack.request_id == "lost-ack-1" and ack.applied == 1
            (r,) = _get(s, KEYS.update, encode(batch))  # and again: still the same
            assert decode(r.ok.payload.to_bytes(), UpdateAck) == ack
            (q,) = _get(s, KEYS.sparql, BOXES.encode())
            got = [b["b"]["value"].rsplit("#", 1)[1] for b in json.loads(q.ok.payload.to_bytes())["results"]["bindings"]]
            assert got.count("box7") == 1
            (nxt,) = _get(s, KEYS.update, encode(_box("box8", "after-1")))
            assert decode(nxt.ok.payload.to_bytes(), UpdateAck).revision == 2
    finally:
        code, out = stop(proc)
    assert code == 0, out[-2000:]
