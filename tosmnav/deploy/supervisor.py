"""Run one machine's part of a layout: one child process per entry, restarted when it fails
(`restart = "on-failure"`, the default: a crash or kill -9 brings it back with the same arguments,
so the knowledge service reopens its `--store`), stopped by SIGINT and by pid.

Under systemd, either run the whole host (`tosmnav-site.service`) or one unit per process
(`tosmnav@<name>.service`, `tosmnav site --only <name>`); both run `tosmnav site`.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

from services.common.logs import get_logger, kv

from ..processes import spawn, stop_processes
from .layout import ProcessSpec, Restart

__all__ = ["Supervisor", "Child"]

log = get_logger("site")

BACKOFF = (0.5, 1.0, 2.0, 5.0, 10.0)  # seconds before the n-th consecutive restart


class Child:
    def __init__(self, spec: ProcessSpec) -> None:
        self.spec = spec
        self.proc: subprocess.Popen[bytes] | None = None
        self.starts = 0
        self.failures = 0  # consecutive
        self.next_start = 0.0
        self.log: IO[bytes] | None = None


class Supervisor:
    def __init__(self, specs: Sequence[ProcessSpec], *, python: str = sys.executable, log_dir: Path | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 on_event: Callable[[str, ProcessSpec, dict[str, Any]], None] | None = None) -> None:
        self.children = [Child(s) for s in specs]
        self.python = python
        self.log_dir = log_dir
        self.clock = clock
        self.on_event = on_event or (lambda _e, _s, _d: None)

    def _start(self, c: Child) -> None:
        out: Any = None  # inherit: under systemd the journal gets every child's JSON log lines
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            c.log = open(self.log_dir / f"{c.spec.name}.log", "ab")  # noqa: SIM115 - lives with the child
            out = c.log
        c.proc = spawn(*c.spec.argv(), out=out, python=self.python)
        c.starts += 1
        log.info("started", extra=kv(process=c.spec.name, pid=c.proc.pid, starts=c.starts))
        self.on_event("started", c.spec, {"pid": c.proc.pid, "starts": c.starts})

    def start(self) -> None:
        for c in self.children:
            self._start(c)

    def poll(self) -> bool:
        """Start what is due, restart what failed; False when nothing is left to run."""
        now = self.clock()
        done: list[Child] = []
        for c in self.children:
            if c.proc is None:
                if now >= c.next_start:
                    self._start(c)
                continue
            code = c.proc.poll()
            if code is None:
                if c.failures and now - c.next_start > 30.0:
                    c.failures = 0  # up for a while: the next failure starts the backoff afresh
                continue
            log.warning("exited", extra=kv(process=c.spec.name, pid=c.proc.pid, code=code))
            self.on_event("exited", c.spec, {"pid": c.proc.pid, "code": code})
            c.proc = None
            if code != 0 and c.spec.restart is Restart.ON_FAILURE:
                c.next_start = now + BACKOFF[min(c.failures, len(BACKOFF) - 1)]
                c.failures += 1
            else:
                done.append(c)  # a clean exit, or restart = "no"
        for c in done:
            self.children.remove(c)
        return bool(self.children)

    def run(self, stop: threading.Event, period: float = 0.2) -> None:
        self.start()
        while not stop.wait(period):
            if not self.poll():
                break

    def stop(self, timeout: float = 15.0) -> dict[str, int]:
        """SIGINT the services, then the routers they talk through; SIGKILL what does not exit."""
        live = [c for c in self.children if c.proc is not None]
        groups = ([(c.spec.name, c.proc) for c in live if c.proc is not None and c.spec.service != "router"],
                  [(c.spec.name, c.proc) for c in live if c.proc is not None and c.spec.service == "router"])
        codes = stop_processes(groups, timeout)
        for c in live:
            if c.log is not None:
                c.log.close()
        return codes
