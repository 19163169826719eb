"""Shared fixtures: free loopback ports and hermetic Zenoh sessions (multicast off, no sleeps)."""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator
from typing import Any

import pytest

from schemas import Keys
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture
def keys(request: pytest.FixtureRequest) -> Keys:
    # a namespace per test, so that nothing leaks between tests sharing a process
    name = request.node.name.replace("[", "_").replace("]", "").replace("-", "_")[:40]
    return Keys(f"t_{name}")


@pytest.fixture
def server_session(endpoint: str) -> Iterator[Any]:
    with open_session(ZenohSettings(mode="peer", listen=(endpoint,))) as s:
        yield s


@pytest.fixture
def client_session(endpoint: str, server_session: Any) -> Iterator[Any]:
    with open_session(ZenohSettings(mode="peer", connect=(endpoint,))) as s:
        wait_linked(s, server_session)
        yield s


def wait_linked(a: Any, b: Any, timeout: float = 10.0) -> None:
    """Block until session `a` sees a liveliness token of session `b` (event-driven)."""
    key = f"_link/{b.zid()}"
    token = b.liveliness().declare_token(key)
    seen = threading.Event()
    sub = a.liveliness().declare_subscriber(key, lambda _s: seen.set(), history=True)
    try:
        if not seen.wait(timeout):
            raise TimeoutError("zenoh sessions did not connect")
    finally:
        sub.undeclare()
        token.undeclare()


def _wait_matching(entity: Any, what: str, timeout: float) -> None:
    """Block until a publisher or querier `entity` matches something, then undeclare it."""
    seen = threading.Event()

    def on_matching(status: Any) -> None:
        if status.matching:
            seen.set()

    listener = entity.declare_matching_listener(on_matching)
    try:
        if not (entity.matching_status.matching or seen.wait(timeout)):
            raise TimeoutError(f"no {what}")
    finally:
        listener.undeclare()
        entity.undeclare()


def wait_subscriber(session: Any, key: str, timeout: float = 10.0) -> None:
    """Block until a subscriber matching `key` is known to `session` (so a one-shot put reaches it)."""
    _wait_matching(session.declare_publisher(key), f"subscriber for {key}", timeout)


def wait_queryable(session: Any, key: str, timeout: float = 10.0) -> None:
    """Block until a queryable matching `key` is reachable from `session`."""
    _wait_matching(session.declare_querier(key), f"queryable for {key}", timeout)
