"""Quiet: the moment a writer has been idle, on an injected clock."""

from __future__ import annotations

import threading
import time

from services.knowledge.quiet import Quiet


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_quiet_after_the_last_work_ended_long_enough_ago() -> None:
    clock = _Clock()
    q = Quiet(clock)
    clock.t += 1.0
    assert q.wait_quiet(0.0, 10.0)


def test_quiet_counts_from_the_call_not_from_work_long_ago() -> None:
    q = Quiet()  # real clock: idle since construction, but the waiter still waits its quiet time
    t0 = time.monotonic()
    assert q.wait_quiet(0.1, 10.0)
    assert time.monotonic() - t0 >= 0.1


def test_not_quiet_while_work_runs_until_the_latest() -> None:
    q = Quiet()  # real clock: busy the whole time, the waiter gives up at its latest
    q.busy()
    assert not q.wait_quiet(0.01, 0.2)


def test_a_waiter_wakes_when_the_work_ends_and_the_quiet_has_lasted() -> None:
    q = Quiet()  # real clock: the waiter must be woken by done(), then wait out the quiet time
    q.busy()
    got: list[bool] = []
    t = threading.Thread(target=lambda: got.append(q.wait_quiet(0.05, 30.0)))
    t.start()
    q.done()
    t.join(10.0)
    assert got == [True]
