"""Start tosmnav processes for system tests and stop them by pid (SIGINT, then SIGKILL)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import zenoh

from schemas import Keys
from tosmnav.soak import cpu_burners

__all__ = ["spawn", "stop", "wait_alive", "service", "cpu_burners"]


def spawn(*argv: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "tosmnav", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)


def stop(proc: subprocess.Popen[bytes], timeout: float = 20.0) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return proc.returncode, out.decode(errors="replace")


def wait_alive(session: Any, keys: Keys, service: str, timeout: float = 60.0,
               proc: subprocess.Popen[bytes] | None = None) -> None:
    seen = threading.Event()

    def on_token(s: Any) -> None:
        if s.kind == zenoh.SampleKind.PUT:
            seen.set()

    sub = session.liveliness().declare_subscriber(f"{keys.namespace}/alive/{service}/*", on_token, history=True)
    try:
        waited = 0.0
        while not seen.wait(0.25):
            waited += 0.25
            if proc is not None and proc.poll() is not None:
                out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
                raise RuntimeError(f"{service} exited with {proc.returncode}:\n{out[-3000:]}")
            if waited > timeout:
                raise TimeoutError(f"{service} not alive after {timeout} s")
    finally:
        sub.undeclare()


@contextmanager
def service(*argv: str) -> Iterator[subprocess.Popen[bytes]]:
    proc = spawn(*argv)
    try:
        yield proc
    finally:
        stop(proc)
