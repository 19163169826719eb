"""Service lifecycle: open the session, declare a liveliness token, run until SIGINT/SIGTERM,
then shut down in order within a bound: withdraw the token (no new work is sent to us), undeclare
what setup declared in reverse (workers stop and are joined with timeouts), close the session.

Three things made shutdown slow or stuck on a loaded machine.
- A process-directed SIGINT may be taken by any thread, and zenoh runs many; Python runs its
  handler only in the main thread, and only when that thread wakes, so a main thread asleep in
  `Event.wait()` without a timeout could sleep through the signal for good.
- A Python handler runs between two bytecodes of the main thread, wherever that thread is. One
  that called `stop.set()` deadlocked, now and then, the main thread it interrupted inside
  `stop.wait()`: `Event.wait` holds the event's own (non-reentrant) lock for a few bytecodes per
  slice, and `set()` takes it. The process then hung with nothing logged until a SIGKILL. So the
  Python handlers do nothing: the signal's C handler writes its number to a wakeup pipe
  (`signal.set_wakeup_fd`), and a thread of ours reads the pipe, logs and sets the stop events
  in ordinary thread context.
- A stuck teardown (a callback that never returns, a worker that ignores its stop) must not hold
  the process: a watchdog that needs no GIL dumps every thread's stack and exits 1 when the budget
  is spent, so the cause is in the log instead of a SIGKILL from whoever waited.
What is left, the interpreter's teardown, is skipped (`end_process`). `kill -USR1 <pid>` prints
every thread's stack of a running service (faulthandler, no GIL needed), for a service that
looks stuck.
"""

from __future__ import annotations

import contextlib
import faulthandler
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, NoReturn

from schemas import ErrorCode, Keys, TosmError

from .logs import get_logger, kv
from .zconfig import ZenohSettings, build_config

__all__ = ["open_session", "run_service", "instance_id", "install_stop_signals", "wait_for_stop",
           "ShutdownWatchdog", "end_process", "STOP_POLL", "SHUTDOWN_BUDGET", "STORE_SHUTDOWN_BUDGET"]

log = get_logger("lifecycle")

STOP_POLL = 0.2  # seconds between the main thread's looks at the stop flag
SHUTDOWN_BUDGET = 4.0  # seconds from the stop signal to a closed session, on a loaded machine too
STORE_SHUTDOWN_BUDGET = 12.0  # the same for a knowledge service that writes its store's files at a stop


def instance_id() -> str:
    return f"{os.uname().nodename.split('.')[0]}-{os.getpid()}".replace("/", "-")


@contextlib.contextmanager
def open_session(settings: ZenohSettings) -> Iterator[Any]:
    import zenoh

    try:
        session = zenoh.open(build_config(settings))
    except zenoh.ZError as exc:
        ends = ", ".join(settings.connect) or "(no connect endpoint)"
        raise TosmError(f"cannot open a zenoh {settings.mode} session to {ends}: {exc}. Is the router or "
                        "site running there (tosmnav up), and is the endpoint right?", ErrorCode.UNAVAILABLE) from None
    try:
        yield session
    finally:
        session.close()


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _StopSignals:
    """The wakeup pipe, the thread that reads it, and the events a stop signal sets."""

    def __init__(self) -> None:
        self.events: list[threading.Event] = []
        self._lock = threading.Lock()
        self._write_fd = -1

    def install(self, stop: threading.Event) -> None:
        with self._lock:
            if stop not in self.events:
                self.events.append(stop)
            if self._write_fd < 0:
                read_fd, self._write_fd = os.pipe()
                os.set_blocking(self._write_fd, False)
                threading.Thread(target=self._watch, args=(read_fd,), daemon=True, name="stop-signals").start()
        signal.set_wakeup_fd(self._write_fd, warn_on_full_buffer=False)
        for sig in STOP_SIGNALS:
            signal.signal(sig, _noted_by_the_pipe)
        with contextlib.suppress(RuntimeError, ValueError, OSError):  # stderr without a file descriptor (a test's capture)
            faulthandler.register(signal.SIGUSR1, file=sys.stderr, all_threads=True)

    def _watch(self, read_fd: int) -> None:
        while True:
            try:
                data = os.read(read_fd, 64)
            except InterruptedError:
                continue
            for signum in data:
                if signum in STOP_SIGNALS:
                    log.info("stopping", extra=kv(signal=signal.Signals(signum).name))
                    with self._lock:
                        events = list(self.events)
                    for ev in events:
                        ev.set()


def _noted_by_the_pipe(_signum: int, _frame: Any) -> None:
    """The Python half of a stop signal: nothing. Its C half has written the signal's number to
    the wakeup pipe, which `_StopSignals._watch` reads (see the module's docstring for why a
    handler must not set an event itself)."""


_STOP_SIGNALS = _StopSignals()


def install_stop_signals(stop: threading.Event) -> None:
    """SIGINT and SIGTERM set `stop` (from a thread of ours, never inside a signal handler);
    SIGUSR1 prints every thread's stack. Call it from the main thread."""
    _STOP_SIGNALS.install(stop)


def wait_for_stop(stop: threading.Event, timeout: float | None = None) -> bool:
    """`stop.wait(timeout)` in slices of STOP_POLL (a bound on how long any wait of the main
    thread lasts, whoever sets the event); True when stopped."""
    deadline = None if timeout is None else time.monotonic() + timeout
    while True:
        left = STOP_POLL if deadline is None else min(STOP_POLL, deadline - time.monotonic())
        if left <= 0:
            return stop.is_set()
        if stop.wait(left):
            return True


class ShutdownWatchdog:
    """A GIL-free timer over a teardown: past `budget` seconds it prints every thread's stack to
    stderr and ends the process with exit code 1."""

    def __init__(self, name: str, budget: float | None = SHUTDOWN_BUDGET) -> None:
        self.name, self.budget = name, budget  # None: time the teardown only (a service in a thread)
        self._t0: float | None = None

    def arm(self) -> None:
        self._t0 = time.monotonic()
        if self.budget is not None:
            faulthandler.dump_traceback_later(self.budget, exit=True, file=sys.stderr)

    def disarm(self) -> None:
        if self._t0 is None:
            return
        if self.budget is not None:
            faulthandler.cancel_dump_traceback_later()
        log.info("stopped", extra=kv(service=self.name, shutdown_ms=round((time.monotonic() - self._t0) * 1e3, 1)))
        self._t0 = None


def end_process(code: int) -> NoReturn:
    """End a service's process once its session is closed, without the interpreter's teardown.

    Freeing numpy, OpenCV, SciPy and pyoxigraph module by module took 1-3 s on a loaded 2-core
    machine, more than the rest of the shutdown, and does nothing a service needs: its sessions
    are closed, its store flushed, its logs are flushed here."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def _undeclare(handle: Any, name: str) -> None:
    try:
        handle.undeclare()
    except Exception as exc:  # noqa: BLE001 - one handle that fails must not keep the rest declared
        log.warning("undeclare failed", extra=kv(service=name, handle=type(handle).__name__, error=repr(exc)))


def run_service(name: str, settings: ZenohSettings, keys: Keys,
                setup: Callable[[Any, str], list[Any]], *, stop: threading.Event | None = None,
                budget: float = SHUTDOWN_BUDGET) -> int:
    """Open, set up (returns declared entities, undeclared in reverse), serve until stopped, tear
    down within `budget` seconds; exit code 0."""
    stop = stop or threading.Event()
    own_process = threading.current_thread() is threading.main_thread()
    if own_process:
        install_stop_signals(stop)
    instance = instance_id()
    watchdog = ShutdownWatchdog(name, budget if own_process else None)
    try:
        with open_session(settings) as session:
            handles = setup(session, instance)
            token = session.liveliness().declare_token(keys.alive(name, instance))
            log.info("ready", extra=kv(service=name, instance=instance, zid=str(session.zid()),
                                       listen=list(settings.listen), connect=list(settings.connect)))
            wait_for_stop(stop)
            watchdog.arm()  # its bound covers the undeclares and the session's close
            _undeclare(token, name)
            for h in reversed(handles):
                _undeclare(h, name)
    finally:
        watchdog.disarm()
    return 0
