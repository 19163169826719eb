"""The benches' view of a process from /proc: CPU of a process tree, and waiting until it is idle."""

from __future__ import annotations

import subprocess
import sys

from bench.procmem import tree_cpu_seconds, wait_idle

BUSY_THEN_IDLE = "import time\nt = time.monotonic()\nwhile time.monotonic() - t < 1.2: pass\ntime.sleep(60)\n"
BUSY = "while True: pass\n"
PARENT_OF_BUSY = ("import subprocess, sys, time\nsubprocess.Popen([sys.executable, '-c', 'while True: pass'])\n"
                  "time.sleep(60)\n")


def _run(code: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-c", code])


def _stop(p: subprocess.Popen[bytes]) -> None:
    from bench.procmem import descendants

    kids = descendants(p.pid)
    p.kill()
    p.wait(timeout=10)
    for k in kids:
        subprocess.run(["kill", "-9", str(k)], check=False)


def test_wait_idle_waits_for_the_busy_part_then_returns_the_seconds_waited() -> None:
    p = _run(BUSY_THEN_IDLE)
    try:
        waited = wait_idle(p.pid, window_s=0.3, timeout_s=30.0)
        assert waited is not None and waited >= 0.9
        assert tree_cpu_seconds(p.pid) >= 0.5
    finally:
        _stop(p)


def test_a_busy_child_keeps_its_parent_busy_until_the_timeout() -> None:
    p = _run(PARENT_OF_BUSY)
    try:
        assert wait_idle(p.pid, window_s=0.3, timeout_s=1.5) is None
    finally:
        _stop(p)
    q = _run(BUSY)
    try:
        assert wait_idle(q.pid, window_s=0.3, timeout_s=1.0) is None
    finally:
        _stop(q)
