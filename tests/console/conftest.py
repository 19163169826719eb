"""One site of processes on loopback for the console's tests (router, knowledge, planner, a
simulated fleet, the dispatcher), with two consoles: an open one (with a Foxglove server) and one
with tokens. One for the package (tests/console), stopped when its tests are done: starting a site
costs seconds of CPU; each test leaves the map as it found it, or changes only what no other test
reads."""

from __future__ import annotations

import dataclasses
import secrets
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from schemas import Keys
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings, free_port
from tosmnav.commands import SiteProcesses, wait_for_services

SERVICES = ["knowledge", "planner", "gateway", "dispatcher", "console"]


@dataclasses.dataclass(frozen=True)
class Site:
    endpoint: str
    keys: Keys
    url: str  # the open console
    auth_url: str  # the console with tokens
    tokens: dict[str, str]  # role -> token
    foxglove_port: int
    session: Any
    logs: Path


def _wait_consoles(session: Any, keys: Keys, count: int, check: Callable[[], object], timeout: float = 120.0) -> None:
    """Until `count` consoles have liveliness tokens (each binds its port before it declares one)."""
    seen: set[str] = set()
    cond = threading.Condition()

    def on_token(sample: Any) -> None:
        with cond:
            seen.add(str(sample.key_expr))
            cond.notify_all()

    sub = session.liveliness().declare_subscriber(keys.alive("console", "*"), on_token, history=True)
    try:
        deadline = time.monotonic() + timeout
        with cond:
            while len(seen) < count:
                check()
                assert time.monotonic() < deadline, f"{len(seen)} of {count} consoles up after {timeout} s"
                cond.wait(0.5)
    finally:
        sub.undeclare()


@pytest.fixture(scope="package")  # stopped when the console's tests are done, not at the end of the run
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Site]:
    logs = tmp_path_factory.mktemp("console-site")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    keys = Keys("t_console")
    http, http_auth, fox = free_port(), free_port(), free_port()
    tokens = {role: secrets.token_urlsafe(18) for role in ("reader", "operator", "admin")}
    auth = [a for role, tok in tokens.items() for a in ("--auth", f"{role}:{tok}")]
    extra = {"gateway": ["--speedup", "40", "--camera-hz", "0"], "dispatcher": ["--speedup", "40"],
             "console": ["--http", f"127.0.0.1:{http}", "--foxglove", str(fox)]}
    procs = SiteProcesses(endpoint, SERVICES, namespace=keys.namespace, log_dir=logs, extra_args=extra)
    procs.start()
    procs.spawn("console-auth", "console", "--mode", "peer", "--connect", endpoint, "--namespace", keys.namespace,
                "--http", f"127.0.0.1:{http_auth}", *auth)
    try:
        with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as session:
            wait_for_services(session, keys, SERVICES, 240.0, procs.check_alive)
            _wait_consoles(session, keys, 2, procs.check_alive)
            yield Site(endpoint, keys, f"http://127.0.0.1:{http}", f"http://127.0.0.1:{http_auth}", tokens, fox,
                       session, logs)
    finally:
        codes = procs.stop()
        assert not any(codes.values()), codes
