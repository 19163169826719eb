"""`tosmnav console`: the operator's web page, HTTP endpoints (SPARQL 1.1 Protocol, tasks, plans,
robots, places, live events) and optionally a live Foxglove server (services/console)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from schemas import ErrorCode, TosmError

__all__ = ["register", "cmd_console", "parse_http"]


def register(sub: Any, zenoh_args: Callable[..., None]) -> None:
    p = sub.add_parser("console", help="run the operator's console: web page, HTTP API, SPARQL endpoint, Foxglove")
    zenoh_args(p)
    p.add_argument("--http", default="127.0.0.1:8080", metavar="HOST:PORT",
                   help="where the page and the API listen (default: 127.0.0.1:8080, loopback only)")
    p.add_argument("--auth", action="append", default=[], metavar="[ROLE:]TOKEN",
                   help="a bearer token (repeatable); ROLE is reader, operator or admin (default: admin). "
                        "Without any, whoever reaches the port may do everything, as on a bus without ACL")
    p.add_argument("--foxglove", type=int, default=None, metavar="PORT",
                   help="also run a Foxglove WebSocket server on this port (same host as --http)")
    p.add_argument("--tls-cert", type=Path, default=None, metavar="PEM",
                   help="serve HTTPS (and wss:// with --foxglove) with this certificate, e.g. one of `tosmnav certs`")
    p.add_argument("--tls-key", type=Path, default=None, metavar="KEY", help="the certificate's private key (PKCS#8 PEM)")
    p.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for a service's reply")
    p.add_argument("--read-replicas", action="store_true",
                   help="send SPARQL queries and map reads to the knowledge read replicas (in turn; the primary "
                        "when none is live), never older than this console's own updates; writes go to the primary")
    p.set_defaults(func=cmd_console)


def parse_http(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not host or int(port) > 65535:
        raise TosmError(f"--http {text!r}: give HOST:PORT, e.g. 127.0.0.1:8080", ErrorCode.BAD_REQUEST)
    return host.strip("[]"), int(port)


def cmd_console(args: argparse.Namespace) -> int:
    from schemas import Keys
    from services.common.lifecycle import run_service
    from services.console.adapter import ConsoleConfig, bind, console_setup
    from services.console.core import parse_auth
    from tosmnav.commands import settings_from

    host, port = parse_http(args.http)
    if (args.tls_cert is None) != (args.tls_key is None):
        raise TosmError("give --tls-cert and --tls-key together", ErrorCode.BAD_REQUEST)
    for f in (args.tls_cert, args.tls_key):
        if f is not None and not f.is_file():
            raise TosmError(f"no file {f}", ErrorCode.NOT_FOUND)
    cfg = ConsoleConfig(host=host, port=port, tokens=parse_auth(args.auth), foxglove_port=args.foxglove,
                        timeout=args.timeout, tls_cert=args.tls_cert, tls_key=args.tls_key,
                        read_replicas=args.read_replicas)
    sock = bind(host, port)
    bound = sock.getsockname()[1]
    where = f"[{host}]" if ":" in host else host
    tls = args.tls_cert is not None
    print(f"tosmnav console on http{'s' if tls else ''}://{where}:{bound}/"
          + (f" (Foxglove: ws{'s' if tls else ''}://{where}:{args.foxglove})" if args.foxglove is not None else ""),
          flush=True)
    keys = Keys(args.namespace)
    return run_service("console", settings_from(args), keys, console_setup(keys, cfg, sock))
