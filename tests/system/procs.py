"""Start tosmnav processes for system tests and stop them by pid (SIGINT, then SIGKILL), through
tosmnav.processes like every other starter; the output comes back through a pipe."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from schemas import Keys
from tosmnav import processes
from tosmnav.soak import cpu_burners

__all__ = ["spawn", "stop", "wait_alive", "service", "cpu_burners"]


def spawn(*argv: str) -> subprocess.Popen[bytes]:
    return processes.spawn(*argv, out=subprocess.PIPE)


def stop(proc: subprocess.Popen[bytes], timeout: float = 20.0) -> tuple[int, str]:
    processes.interrupt(proc)
    code, out = processes.reap(proc, timeout)
    return code, out.decode(errors="replace")


def wait_alive(session: Any, keys: Keys, service: str, timeout: float = 60.0,
               proc: subprocess.Popen[bytes] | None = None) -> None:
    """Until `service` has a liveliness token; RuntimeError with its output if `proc` exits first."""

    def check() -> None:
        if proc is not None and proc.poll() is not None:
            out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
            raise RuntimeError(f"{service} exited with {proc.returncode}:\n{out[-3000:]}")

    processes.wait_for_services(session, keys, [service], timeout, check)


@contextmanager
def service(*argv: str) -> Iterator[subprocess.Popen[bytes]]:
    proc = spawn(*argv)
    try:
        yield proc
    finally:
        stop(proc)
