"""The one way tosmnav starts its own processes: `python -m tosmnav <command> ...` children on this
machine, stopped by pid (SIGINT, then SIGKILL after a timeout; services before the routers they
talk through), and waited for on their liveliness tokens, never by sleeping.

`tosmnav up` and the demos (`SiteProcesses`), the deploy supervisor (`tosmnav site`), the
benchmarks' loopback sites and the system tests all start and stop processes through here.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from schemas import ErrorCode, Keys, TosmError
from services.common.logs import get_logger, kv

__all__ = ["spawn", "interrupt", "reap", "stop_processes", "ProcessGroup", "ServicesNotUp", "wait_for_services"]

log = get_logger("procs")

Output = IO[bytes] | int | None  # a file, subprocess.PIPE / DEVNULL, or None: inherit
STACK_DUMP_WAIT = 2.0  # seconds given to a stuck child to print its stacks before SIGKILL


def spawn(*argv: str, out: Output = None, err: Output | str = "out",
          python: str = sys.executable) -> subprocess.Popen[bytes]:
    """Start `tosmnav <argv>` with stdout to `out` and stderr to `err` (by default where stdout
    goes; with PIPE, one merged pipe)."""
    if err == "out":
        err = subprocess.STDOUT if out == subprocess.PIPE else out
    assert not isinstance(err, str)
    # unbuffered: a child's last lines reach its log even when it has to be killed
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([python, "-m", "tosmnav", *argv], stdout=out, stderr=err, env=env)


def interrupt(proc: subprocess.Popen[bytes]) -> None:
    """SIGINT, the signal every tosmnav command stops cleanly on (exit 0)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)


def reap(proc: subprocess.Popen[bytes], timeout: float, name: str = "") -> tuple[int, bytes]:
    """Wait for `proc` to exit (reading its pipe, if it has one), SIGKILL it after `timeout`;
    its exit code and what it wrote to the pipe."""
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        log.warning("did not stop on SIGINT; its threads' stacks are in its output; killing",
                    extra=kv(process=name or str(proc.args), pid=proc.pid))
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGUSR1)  # a service prints every thread's stack (services.common.lifecycle)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(STACK_DUMP_WAIT)
        proc.kill()
        out, _ = proc.communicate()
    return proc.returncode, out or b""


def stop_processes(groups: Iterable[Sequence[tuple[str, subprocess.Popen[bytes]]]],
                   timeout: float = 15.0) -> dict[str, int]:
    """Stop each group in turn: SIGINT all of it, then reap each; the exit codes by name."""
    codes: dict[str, int] = {}
    for group in groups:
        for _name, proc in group:
            interrupt(proc)
        for name, proc in group:
            codes[name] = reap(proc, timeout, name)[0]
    return codes


class ProcessGroup:
    """Named tosmnav children, each writing to `<log_dir>/<name>.log` (or, without a log directory,
    to a temporary file read back when it dies, or nowhere with `keep_output=False`)."""

    def __init__(self, *, log_dir: Path | None = None, keep_output: bool = True, python: str = sys.executable) -> None:
        self.log_dir = log_dir
        self.keep_output = keep_output
        self.python = python
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.outputs: dict[str, IO[bytes]] = {}

    def spawn(self, name: str, *argv: str) -> subprocess.Popen[bytes]:
        """Start `tosmnav <argv>` as `name` (a second child of one name is `name2`, and so on)."""
        taken, n = name, 1
        while name in self.procs:
            n += 1
            name = f"{taken}{n}"
        out: Output
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out = self.outputs[name] = open(self.log_dir / f"{name}.log", "w+b")  # noqa: SIM115 - lives with the child
        elif self.keep_output:
            out = self.outputs[name] = tempfile.TemporaryFile()  # noqa: SIM115 - read back when the child dies
        else:
            out = subprocess.DEVNULL
        proc = self.procs[name] = spawn(*argv, out=out, python=self.python)
        return proc

    def output_tail(self, name: str, lines: int = 5) -> str:
        """The last lines a child wrote (its error, when it died), each after the child's name."""
        out = self.outputs.get(name)
        if out is None:
            return ""
        size = os.fstat(out.fileno()).st_size
        start = max(0, size - 16384)
        # pread: the child shares this file's offset, which a seek here would move under it
        tail = os.pread(out.fileno(), size - start, start).decode(errors="replace").splitlines()[-lines:]
        return "\n".join(f"  {name}: {ln}" for ln in tail if ln.strip())

    def check_alive(self) -> list[str]:
        """The children's names, sorted; TosmError (UNAVAILABLE) naming the first that exited, with
        the last lines it wrote."""
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                tail = self.output_tail(name)
                raise TosmError(f"{name} exited with code {proc.returncode}" + (f":\n{tail}" if tail else ""),
                                ErrorCode.UNAVAILABLE)
        return sorted(self.procs)

    def stop(self, timeout: float = 15.0, last: Callable[[str], bool] = lambda n: n == "router") -> dict[str, int]:
        """SIGINT the services, then the routers they talk through (`last`); SIGKILL what does not exit."""
        named = list(self.procs.items())
        codes = stop_processes(([(n, p) for n, p in named if not last(n)], [(n, p) for n, p in named if last(n)]),
                               timeout)
        for out in self.outputs.values():
            out.close()
        return codes

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


class ServicesNotUp(TosmError, TimeoutError):
    """Some service had no liveliness token before the deadline."""

    code = ErrorCode.TIMEOUT


def wait_for_services(session: Any, keys: Keys, services: Sequence[str] | Mapping[str, int], timeout: float,
                      check: Callable[[], object] | None = None) -> list[str]:
    """Wait on liveliness until each named service has a live token (a mapping says how many
    instances of each); `check` runs between waits (to fail at once when a child died). The
    services seen, sorted; ServicesNotUp after `timeout` seconds."""
    import zenoh

    want = dict(services) if isinstance(services, Mapping) else dict.fromkeys(services, 1)
    deadline = time.monotonic() + timeout
    alive: dict[str, set[str]] = {}
    ready = threading.Event()
    lock = threading.Lock()

    def on_token(sample: Any) -> None:
        parts = str(sample.key_expr).split("/")
        if len(parts) < 3:
            return
        with lock:
            instances = alive.setdefault(parts[-2], set())
            if sample.kind == zenoh.SampleKind.PUT:
                instances.add(parts[-1])
            else:
                instances.discard(parts[-1])
            if all(len(alive.get(s, ())) >= n for s, n in want.items()):
                ready.set()

    sub = session.liveliness().declare_subscriber(keys.alive_all, on_token, history=True)
    try:
        while not ready.wait(0.2):
            if check is not None:
                check()
            if time.monotonic() > deadline:
                with lock:
                    missing = sorted(s for s, n in want.items() if len(alive.get(s, ())) < n)
                raise ServicesNotUp(f"services not up after {timeout:.0f} s: {', '.join(missing)}")
    finally:
        sub.undeclare()
    with lock:
        return sorted(s for s, instances in alive.items() if instances)
