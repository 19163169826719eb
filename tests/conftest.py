"""Shared fixtures: free loopback ports and hermetic Zenoh sessions (multicast off, no sleeps)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from schemas import Keys
from services.common.lifecycle import open_session
from services.common.matching import wait_linked, wait_queryable, wait_subscriber
from services.common.zconfig import ZenohSettings, free_port

# re-exported: the tests import these from here
__all__ = ["free_port", "wait_linked", "wait_queryable", "wait_subscriber"]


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
