"""Zenoh adapter of the knowledge service.

Declares: `<ns>/knowledge/sparql`, `<ns>/knowledge/sparql-update`, `<ns>/knowledge/update`,
`<ns>/knowledge/ondemand/*` (queryables), `<ns>/info/knowledge/<instance>` (queryable),
puts `<ns>/knowledge/events`, and the liveliness token `<ns>/alive/knowledge/<instance>`.
"""

from __future__ import annotations

import threading
from typing import Any

from schemas import Keys, ServiceInfo, encode
from services.common.bus import Publisher, Reply, Request, msgpack_encoding, serve

from .core import KnowledgeCore
from .handlers import KnowledgeHandlers

__all__ = ["knowledge_setup"]


class _Flush:
    """At shutdown, after the last update, write the persistent store to disk."""

    def __init__(self, core: KnowledgeCore, serial: threading.Lock) -> None:
        self.core, self.serial = core, serial

    def undeclare(self) -> None:
        with self.serial:
            self.core.store.flush()


def knowledge_setup(core: KnowledgeCore, keys: Keys, service: str = "knowledge") -> Any:
    def setup(session: Any, instance: str) -> list[Any]:
        pub = Publisher(session)
        handlers = KnowledgeHandlers(core, keys, on_change=lambda e: pub.put(keys.events, e))
        serial = threading.Lock()  # one request at a time: the tap order is the order the map changed in
        out: list[Any] = [_Flush(core, serial)]  # undeclared last: after the queryables, the store is flushed
        out += [serve(session, keys, key, fn, service=service, instance=instance, lock=serial)
               for key, fn in handlers.routes().items()]

        def info(_req: Request) -> Reply:
            msg = ServiceInfo(service=service, instance=instance, site=core.site_name, revision=core.revision)
            return Reply(ok=True, payload=encode(msg), encoding=msgpack_encoding(msg.TYPE))

        out.append(serve(session, keys, keys.info(service, instance), info, service=service, instance=instance))
        return out

    return setup
