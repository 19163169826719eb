"""SERVICE and LOAD reach nothing by default: a real listening socket on loopback sees no connection,
and the refusal reads the same whether a port is open or closed (no port scanning through us)."""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache

import pytest

from schemas import ErrorCode, Keys, TosmError
from services.common.bus import Request
from services.common.zconfig import free_port
from services.knowledge.core import KnowledgeCore
from services.knowledge.handlers import KnowledgeHandlers
from services.knowledge.sites import resolve_site
from services.knowledge.sparql_limits import SparqlLimits

KEYS = Keys("tosm")


@cache
def _site() -> str:
    return resolve_site("paper").turtle


class Listener:
    """A TCP socket on loopback that counts the connections it accepts and closes each at once."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]
        self.connections = 0
        self.connected = threading.Event()
        self._stop = False
        self._thread = threading.Thread(target=self._accept, daemon=True)
        self._thread.start()

    def _accept(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            if self._stop:
                conn.close()
                return
            self.connections += 1
            self.connected.set()
            conn.close()

    def close(self) -> None:
        self._stop = True
        with socket.create_connection(("127.0.0.1", self.port)):  # wake accept() so the thread ends
            pass
        self._thread.join(5)
        self.sock.close()


@contextmanager
def listener() -> Iterator[Listener]:
    lst = Listener()
    try:
        yield lst
    finally:
        lst.close()


def _closed_port() -> int:
    return free_port()  # nothing listens on it


def _message(fn, key: str, text: str) -> TosmError:
    with pytest.raises(TosmError) as exc:
        fn(Request(key=key, payload=text.encode()))
    return exc.value


def test_service_and_load_reach_no_socket_by_default() -> None:
    core = KnowledgeCore(_site(), site_name="paper")
    h = KnowledgeHandlers(core, KEYS)
    with listener() as lst:
        texts = {
            "service": (h.sparql, KEYS.sparql, "SELECT * WHERE { SERVICE <http://127.0.0.1:{port}/sparql> { ?s ?p ?o } }"),
            "silent": (h.sparql, KEYS.sparql, "SELECT * WHERE { SERVICE SILENT <http://127.0.0.1:{port}/> { ?s ?p ?o } }"),
            "in-update": (h.sparql_update, KEYS.sparql_update,
                          "INSERT { ?s ?p ?o } WHERE { SERVICE <http://127.0.0.1:{port}/> { ?s ?p ?o } }"),
            "load": (h.sparql_update, KEYS.sparql_update, "LOAD <http://127.0.0.1:{port}/x.ttl>"),
            "load-into": (h.sparql_update, KEYS.sparql_update,
                          "LOAD SILENT <http://127.0.0.1:{port}/x.ttl> INTO GRAPH <urn:g>"),
        }
        for name, (fn, key, text) in texts.items():
            closed = _closed_port()
            open_err = _message(fn, key, text.replace("{port}", str(lst.port)))
            closed_err = _message(fn, key, text.replace("{port}", str(closed)))
            assert open_err.code is closed_err.code is ErrorCode.FORBIDDEN, name
            # the same words for an open and a closed port: nothing was tried, nothing to learn
            assert open_err.message.replace(str(lst.port), "P") == closed_err.message.replace(str(closed), "P")
            for leak in ("refused", "Connection", "HTTP", "timed out", "reset"):
                assert leak not in open_err.message, open_err.message
        assert lst.connections == 0
    assert core.revision == 0


def test_an_allowed_service_does_connect() -> None:
    """The control for the test above: the same socket sees the call once the site lists the IRI."""
    core = KnowledgeCore(_site(), site_name="paper")
    with listener() as lst:
        iri = f"http://127.0.0.1:{lst.port}/sparql"
        h = KnowledgeHandlers(core, KEYS, limits=SparqlLimits(allow_service=(iri,)))
        err = _message(h.sparql, KEYS.sparql, f"SELECT * WHERE {{ SERVICE <{iri}> {{ ?s ?p ?o }} }}")
        assert lst.connected.wait(10) and lst.connections >= 1
        assert err.code is ErrorCode.UNAVAILABLE and "connection" not in err.message.lower(), err.message
