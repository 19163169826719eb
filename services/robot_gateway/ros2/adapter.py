"""The few Zenoh calls the ROS 2 link needs beyond a plain session's duck-typed methods:
rmw_zenoh's transient-local subscriptions are zenoh-ext advanced subscribers that query the
advanced publishers' caches (so a late joiner gets the last `amcl_pose` and action status), and
service requests are queries sent to complete queryables only."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import zenoh
import zenoh.ext

__all__ = ["history_subscriber", "service_call"]


def history_subscriber(session: Any, key: str, callback: Callable[[Any], None], depth: int) -> Any:
    """A subscriber that also gets the `depth` last samples of publishers already there (and of
    those that appear later), as rmw_zenoh's TRANSIENT_LOCAL subscriptions do."""
    return zenoh.ext.declare_advanced_subscriber(
        session, key, callback,
        history=zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=depth),
        subscriber_detection=True)


def service_call(session: Any, key: str, payload: bytes, attachment: bytes, timeout: float,
                 on_reply: Callable[[bytes | None, bytes | None, str], None]) -> None:
    """Send one request; `on_reply(payload, attachment, error)` is called for each reply (a
    server's error reply gives payload None and the error text), never after `timeout`."""

    def handler(reply: Any) -> None:
        if reply.ok is not None:
            s = reply.ok
            on_reply(s.payload.to_bytes(), s.attachment.to_bytes() if s.attachment is not None else None, "")
        else:
            on_reply(None, None, reply.err.payload.to_string())

    session.get(key, handler, payload=payload, attachment=attachment, target=zenoh.QueryTarget.ALL_COMPLETE,
                timeout=timeout, encoding=zenoh.Encoding("application/cdr"))
