"""Zenoh adapter of the knowledge service.

Declares: `<ns>/knowledge/sparql`, `<ns>/knowledge/sparql-update`, `<ns>/knowledge/update`,
`<ns>/knowledge/ondemand/*` (queryables), `<ns>/info/knowledge/<instance>` (queryable),
puts `<ns>/knowledge/events`, and the liveliness token `<ns>/alive/knowledge/<instance>`.
"""

from __future__ import annotations

import threading
from typing import Any

from schemas import Keys, ServiceInfo
from services.common.bus import Publisher, serve, serve_info

from .core import KnowledgeCore
from .handlers import KnowledgeHandlers

__all__ = ["knowledge_setup"]


def knowledge_setup(core: KnowledgeCore, keys: Keys, service: str = "knowledge") -> Any:
    def setup(session: Any, instance: str) -> list[Any]:
        pub = Publisher(session)
        handlers = KnowledgeHandlers(core, keys, on_change=lambda e: pub.put(keys.events, e))
        serial = threading.Lock()  # one request at a time: the tap order is the order the map changed in
        out = [serve(session, keys, key, fn, service=service, instance=instance, lock=serial)
               for key, fn in handlers.routes().items()]

        out.append(serve_info(session, keys, service, instance, lambda: ServiceInfo(
            service=service, instance=instance, site=core.site_name, revision=core.revision)))
        return out

    return setup
