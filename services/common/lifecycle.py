"""Service lifecycle: open the session, declare a liveliness token, run until SIGINT/SIGTERM,
undeclare, close. An unclosed zenoh session hangs Python at exit, so nothing else opens one."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

from schemas import ErrorCode, Keys, TosmError

from .logs import get_logger, kv
from .zconfig import ZenohSettings, build_config

__all__ = ["open_session", "run_service", "instance_id", "install_stop_signals"]

log = get_logger("lifecycle")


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


def install_stop_signals(stop: threading.Event) -> None:
    def handler(signum: int, _frame: Any) -> None:
        log.info("stopping", extra=kv(signal=signal.Signals(signum).name))
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def run_service(name: str, settings: ZenohSettings, keys: Keys,
                setup: Callable[[Any, str], list[Any]], *, stop: threading.Event | None = None) -> int:
    """Open, set up (returns declared entities), serve until stopped, tear down; exit code 0."""
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        install_stop_signals(stop)
    instance = instance_id()
    with open_session(settings) as session:
        handles = setup(session, instance)
        token = session.liveliness().declare_token(keys.alive(name, instance))
        log.info("ready", extra=kv(service=name, instance=instance, zid=str(session.zid()),
                                   listen=list(settings.listen), connect=list(settings.connect)))
        stop.wait()
        token.undeclare()
        for h in reversed(handles):
            with contextlib.suppress(Exception):
                h.undeclare()
    log.info("stopped", extra=kv(service=name, instance=instance))
    return 0
