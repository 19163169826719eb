"""Waiting on the bus without sleeping: until two sessions see each other, or until a key has a
subscriber or a queryable (Zenoh matching status). For tests, benchmarks and launchers."""

from __future__ import annotations

import threading
from typing import Any

__all__ = ["wait_linked", "wait_subscriber", "wait_queryable"]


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
