"""The `tosmnav` command: run services, a router, a whole site; query, plan, record and replay."""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from schemas import TosmError

from . import commands

__all__ = ["main", "build_parser"]


def _zenoh_args(p: argparse.ArgumentParser, *, default_mode: str = "peer") -> None:
    g = p.add_argument_group("zenoh")
    g.add_argument("--mode", choices=("peer", "client", "router"), default=default_mode)
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", help="e.g. tcp/127.0.0.1:7447")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    g.add_argument("--config", type=Path, default=None, help="a zenoh JSON5 config file (see deploy/)")
    g.add_argument("--cfg", action="append", default=[], metavar="KEY:VALUE", help="zenoh config override (JSON5)")
    g.add_argument("--multicast", action="store_true", help="enable multicast scouting (off by default)")
    g.add_argument("--namespace", default="tosm", help="key prefix (default: tosm)")
    g.add_argument("--log-level", default="info")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="tosmnav", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("knowledge", help="run the knowledge service")
    _zenoh_args(p)
    p.add_argument("--site", default="paper", help="paper | skku | x10 | x100 | gen:... | FILE.ttl")
    p.add_argument("--store", type=Path, default=None, help="persist the map in this directory (RocksDB)")

    p = sub.add_parser("planner", help="run the planner service")
    _zenoh_args(p)

    p = sub.add_parser("router", help="run a zenoh router (no zenohd needed)")
    _zenoh_args(p, default_mode="router")

    p = sub.add_parser("up", help="run the whole site on this machine, one process per service")
    _zenoh_args(p)
    p.add_argument("--site", default="paper")
    p.add_argument("--store", type=Path, default=None)
    p.add_argument("--services", default="knowledge,planner", help="comma-separated services to start")
    p.add_argument("--layout", type=Path, default=None,
                   help="instead: run this machine's processes of a layout file (deploy/README.md), as `tosmnav site`")
    p.add_argument("--host", default=None, help="with --layout: the layout's host name (default: this hostname)")

    p = sub.add_parser("status", help="list live services")
    _zenoh_args(p, default_mode="client")
    p.add_argument("--timeout", type=float, default=2.0)

    p = sub.add_parser("sparql", help="send a SPARQL query and print the JSON reply")
    _zenoh_args(p, default_mode="client")
    p.add_argument("query", help="query text, or @FILE")
    p.add_argument("--timeout", type=float, default=10.0)

    p = sub.add_parser("plan", help="request a plan (or write its PDDL with --emit-pddl)")
    _zenoh_args(p, default_mode="client")
    p.add_argument("--robot", required=True)
    p.add_argument("--task", required=True, choices=("guidance", "delivery", "surveillance", "patrol"))
    p.add_argument("--goal")
    p.add_argument("--stuff")
    p.add_argument("--pickup")
    p.add_argument("--places", default="", help="comma-separated")
    p.add_argument("--region")
    p.add_argument("--return-home", action="store_true")
    p.add_argument("--start")
    p.add_argument("--assigned-at", type=float)
    p.add_argument("--backend", default="tosm")
    p.add_argument("--emit-pddl", type=Path, metavar="DIR", help="write domain and problem here, no bus needed")
    p.add_argument("--site", default="paper", help="with --emit-pddl: the site to plan on")
    p.add_argument("--timeout", type=float, default=30.0)

    p = sub.add_parser("record", help="record all traffic under the namespace to MCAP")
    _zenoh_args(p, default_mode="client")
    p.add_argument("file", type=Path)
    p.add_argument("--duration", type=float, default=None, help="seconds (default: until interrupted)")

    p = sub.add_parser("replay", help="re-publish a recording, or --check it against the cores")
    _zenoh_args(p, default_mode="client")
    p.add_argument("file", type=Path)
    p.add_argument("--check", action="store_true", help="feed recorded requests to fresh cores and diff")
    p.add_argument("--speed", type=float, default=1.0)
    p.add_argument("--fast", action="store_true", help="as fast as possible")

    p = sub.add_parser("tables", help="print Table 4 and Table 5 beside the paper's figures")
    p.add_argument("--site", default="paper")

    p = sub.add_parser("scenarios", help="plan the paper's scenarios and print them beside the paper")
    p.add_argument("--only", default="", help="comma-separated scenario names")

    p = sub.add_parser("demo", help="the main job: the paper's scenarios across processes, recorded")
    p.add_argument("--out", type=Path, default=Path("out"))
    p.add_argument("--port", type=int, default=0, help="router port (default: a free one)")
    for name in EXTENSIONS:
        importlib.import_module(name).register(sub, _zenoh_args)
    return ap


# Command modules: each has `register(subparsers, zenoh_args)` and sets `func` on its parsers.
EXTENSIONS: tuple[str, ...] = ("tosmnav.cmd_render", "tosmnav.cmd_gateway", "tosmnav.cmd_deploy", "tosmnav.cmd_perception",
                               "tosmnav.cmd_fleet")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if getattr(args, "func", None) is not None:
            from services.common.logs import setup_logging

            setup_logging(getattr(args, "log_level", "info"), args.command)
            return int(args.func(args))
        return commands.dispatch(args)
    except TosmError as exc:
        print(f"tosmnav {args.command}: {exc.code.value}: {exc.message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
