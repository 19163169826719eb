"""One revision check in flight answers for every caller that came before it started, never for one
that came after it started."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import pytest

from schemas import Keys
from services.common.revision_probe import Revision, RevisionProbe


class _Service:
    """A revision source whose checks each wait for the test to let them answer."""

    def __init__(self) -> None:
        self.revision = 0
        self.asked = 0
        self.entered = threading.Semaphore(0)
        self.release = threading.Semaphore(0)
        self.fail: Exception | BaseException | None = None

    def ask(self) -> Revision:
        self.asked += 1
        seen = self.revision  # the service's state when the check reached it
        self.entered.release()
        assert self.release.acquire(timeout=10)
        if self.fail is not None:
            raise self.fail
        return Revision(revision=seen, epoch="e1")


def _call(probe: RevisionProbe, out: list[Revision | None]) -> threading.Thread:
    t = threading.Thread(target=lambda: out.append(probe.current()), daemon=True)
    t.start()
    return t


def _wait_waiting(probe: RevisionProbe, n: int) -> None:
    """Until `n` callers wait on the probe's condition (they came while a check was running)."""
    cond = probe._cond  # noqa: SLF001 - the waiters are the state under test
    for _ in range(2000):
        with cond:
            if len(cond._waiters) >= n:  # type: ignore[attr-defined]  # noqa: SLF001
                return
        threading.Event().wait(0.005)
    raise AssertionError(f"{n} callers never waited")


def test_callers_that_came_during_a_check_share_the_next_one_and_see_what_was_acked_before_they_came() -> None:
    svc = _Service()
    probe = RevisionProbe(svc.ask)
    first: list[Revision | None] = []
    t1 = _call(probe, first)
    assert svc.entered.acquire(timeout=10)  # the first check reached the service at revision 0
    svc.revision = 1  # an update acknowledged now: the callers below came after its ack
    later: list[Revision | None] = []
    waiters = [_call(probe, later) for _ in range(5)]
    _wait_waiting(probe, 5)
    svc.release.release()  # the first check answers 0: too old for the five
    t1.join(10)
    assert first == [Revision(revision=0, epoch="e1")]
    assert svc.entered.acquire(timeout=10)  # one second check for all five
    svc.release.release()
    for t in waiters:
        t.join(10)
    assert later == [Revision(revision=1, epoch="e1")] * 5
    assert svc.asked == 2 and probe.sent == 2


def test_a_failed_check_answers_none_and_the_next_caller_checks_again() -> None:
    svc = _Service()
    probe = RevisionProbe(svc.ask)
    svc.fail = TimeoutError("no reply")
    svc.release.release()
    assert probe.current() is None
    svc.fail = None
    svc.release.release()
    assert probe.current() == Revision(revision=0, epoch="e1") and svc.asked == 2


def test_a_service_without_the_key_is_not_asked_again_until_the_backoff_ends() -> None:
    now = [0.0]
    clock: Callable[[], float] = lambda: now[0]  # noqa: E731
    svc = _Service()
    probe = RevisionProbe(svc.ask, unsupported=lambda e: isinstance(e, LookupError), backoff=10.0, clock=clock)
    svc.fail = LookupError("no queryable")
    svc.release.release()
    assert probe.current() is None and svc.asked == 1
    assert probe.current() is None and svc.asked == 1  # off: the caller asks the database itself
    now[0] = 10.5
    svc.fail = None
    svc.release.release()
    assert probe.current() == Revision(revision=0, epoch="e1") and svc.asked == 2


def test_an_interrupted_check_leaves_no_caller_waiting_for_it() -> None:
    svc = _Service()
    probe = RevisionProbe(svc.ask)
    svc.fail = KeyboardInterrupt()
    svc.release.release()
    with pytest.raises(KeyboardInterrupt):
        probe.current()
    svc.fail = None
    svc.release.release()
    assert probe.current() == Revision(revision=0, epoch="e1")
    assert probe.last_epoch() == "e1"


def test_a_caller_that_arrived_before_a_finished_check_started_is_answered_by_it_without_a_new_one() -> None:
    now = [1.0]
    clock: Callable[[], float] = lambda: now[0]  # noqa: E731
    svc = _Service()
    probe = RevisionProbe(svc.ask, clock=clock)
    svc.release.release()
    assert probe.current() == Revision(revision=0, epoch="e1") and svc.asked == 1  # a check started at 1.0
    now[0] = 2.0
    # requests that arrived before 1.0 (they waited in a queue) take that check's answer: no new check
    assert probe.current(since=0.5) == Revision(revision=0, epoch="e1")
    assert probe.current(since=0.99) == Revision(revision=0, epoch="e1") and svc.asked == 1
    # one that arrived when it started, or after, may have been sent after an ack it must see
    svc.revision = 1
    svc.release.release()
    assert probe.current(since=1.0) == Revision(revision=1, epoch="e1") and svc.asked == 2  # started at 2.0
    svc.release.release()
    assert probe.current() == Revision(revision=1, epoch="e1") and svc.asked == 3  # now: 2.0, not after it


def test_serve_gives_each_handler_the_moment_its_request_arrived(server_session: Any, client_session: Any,
                                                                 keys: Keys) -> None:
    import time
    from concurrent.futures import ThreadPoolExecutor

    from services.common.bus import Reply, Request, serve
    from services.common.client import request_bytes
    from services.common.revision_probe import ARRIVED
    from tests.conftest import wait_queryable

    seen: list[tuple[float | None, float]] = []
    gate = threading.Event()

    def handler(_req: Request) -> Reply:
        gate.wait(5.0)  # the second request waits in the executor's queue behind the first
        seen.append((ARRIVED.get(), time.monotonic()))
        return Reply(ok=True, payload=b"ok", encoding="text/plain")

    pool = ThreadPoolExecutor(max_workers=1)
    key = keys.namespace + "/probe/arrived"
    q = serve(server_session, keys, key, handler, service="t", instance="t1", executor=pool)
    try:
        wait_queryable(client_session, key)
        t0 = time.monotonic()
        asks = [threading.Thread(target=request_bytes, args=(client_session, key, b"", "", 10.0)) for _ in range(2)]
        for t in asks:
            t.start()
        time.sleep(0.3)
        gate.set()
        for t in asks:
            t.join(10.0)
    finally:
        q.undeclare()
        pool.shutdown()
    assert len(seen) == 2 and ARRIVED.get() is None  # set only around each handler call
    for arrived, handled in seen:
        assert arrived is not None and t0 <= arrived < t0 + 0.3 <= handled  # when it came, not when it ran
