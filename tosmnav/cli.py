"""The `tosmnav` command: run services, a router, a whole site; query, plan, record and replay."""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from pathlib import Path

from schemas import TosmError
from services.common.zconfig import ConfigError
from services.knowledge.config import add_replica_flags, add_sparql_flags

from . import commands

__all__ = ["main", "build_parser"]


def _zenoh_args(p: argparse.ArgumentParser, *, default_mode: str = "peer") -> None:
    g = p.add_argument_group("zenoh")
    g.add_argument("--mode", choices=("peer", "client", "router"), default=default_mode,
                   help=f"zenoh session mode (default: {default_mode})")
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="listen here, e.g. tcp/127.0.0.1:7447 (repeatable)")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="connect to a router or peer here (repeatable; clients default to tcp/127.0.0.1:7447)")
    g.add_argument("--config", type=Path, default=None, help="a zenoh JSON5 config file (see deploy/)")
    g.add_argument("--cfg", action="append", default=[], metavar="KEY:VALUE", help="zenoh config override (JSON5)")
    g.add_argument("--multicast", action="store_true", help="enable multicast scouting (off by default)")
    g.add_argument("--namespace", default="tosm", help="key prefix (default: tosm)")
    g.add_argument("--log-level", default="info",
                   help="debug | info | warning | error: threshold of the JSON log lines on stderr (default: info)")


def task_args(p: argparse.ArgumentParser, task_default: str | None = None, *, robot_required: bool = True) -> None:
    """The task of a PlanRequest, shared by `plan`, `run` and `submit` (where the robot is optional)."""
    if robot_required:
        p.add_argument("--robot", required=True, help="the robot, e.g. kirobot1 (see `tosmnav robots`)")
    else:
        p.add_argument("--robot", default="", help="a robot of the fleet (default: the dispatcher chooses)")
    p.add_argument("--task", required=task_default is None, default=task_default,
                   choices=("guidance", "delivery", "surveillance", "patrol"),
                   help=(f"(default: {task_default}) " if task_default else "")
                   + "guidance: to --goal; delivery: --stuff from --pickup to --goal; surveillance: --places; "
                     "patrol: every leaf place of --region")
    p.add_argument("--goal", help="the place to end at (guidance, delivery)")
    p.add_argument("--stuff", help="the object to carry (delivery), e.g. stuff1")
    p.add_argument("--pickup", help="where to pick --stuff up (delivery; default: where the map has it)")
    p.add_argument("--places", default="", help="comma-separated places to inspect (surveillance)")
    p.add_argument("--region", help="the place whose leaf places to patrol, e.g. outdoor1")
    p.add_argument("--return-home", action="store_true", help="end where the robot started")
    p.add_argument("--assigned-at", type=float,
                   help="the task's time of day in hours; places closed then are left out (the paper's Rules 2-3)")


EPILOG = """examples:
  tosmnav up                                   the whole site on this machine (Ctrl-C stops)
  tosmnav status                               which services are live
  tosmnav robots                               the site's robots; then: tosmnav places --robot kirobot1
  tosmnav plan --robot kirobot1 --task guidance --goal corridor11 --start corridor32
  tosmnav run --robot kirobot1 --task guidance --goal corridor11 --start corridor32
  tosmnav demo                                 the paper's scenarios across processes, recorded and checked
  tosmnav <command> --help                     a command's flags
"""


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tosmnav")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="tosmnav", description=__doc__, epilog=EPILOG,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"tosmnav {_version()}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("knowledge", help="run the knowledge service")
    _zenoh_args(p)
    p.add_argument("--site", default="paper", help="paper | skku | x10 | x100 | gen:... | FILE.ttl")
    p.add_argument("--store", type=Path, default=None, help="persist the map in this directory (RocksDB)")
    add_sparql_flags(p)
    add_replica_flags(p)

    p = sub.add_parser("planner", help="run the planner service")
    _zenoh_args(p)

    p = sub.add_parser("router", help="run a zenoh router (no zenohd needed)")
    _zenoh_args(p, default_mode="router")

    p = sub.add_parser("up", help="run the whole site on this machine, one process per service")
    _zenoh_args(p)
    p.add_argument("--site", default="paper", help="the knowledge service's map: paper | skku | x10 | FILE.ttl ...")
    p.add_argument("--store", type=Path, default=None, help="the knowledge service persists the map here")
    p.add_argument("--services", default=",".join(commands.SITE_SERVICES),
                   help=f"comma-separated services to start (default: {','.join(commands.SITE_SERVICES)})")
    p.add_argument("--layout", type=Path, default=None,
                   help="instead: run this machine's processes of a layout file (deploy/README.md), as `tosmnav site`")
    p.add_argument("--host", default=None, help="with --layout: the layout's host name (default: this hostname)")

    p = sub.add_parser("status", help="list live services")
    _zenoh_args(p, default_mode="client")
    p.add_argument("--timeout", type=float, default=2.0, help="seconds to collect liveliness tokens")

    p = sub.add_parser("sparql", help="send a SPARQL query and print the JSON reply")
    _zenoh_args(p, default_mode="client")
    p.add_argument("query", help="query text, or @FILE")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the reply")
    p.add_argument("--replica", default="", metavar="INSTANCE",
                   help="ask this knowledge read replica (`tosmnav status` lists them) instead of the primary; "
                        "`any`: the live replicas in turn, the primary when none is live")
    p.add_argument("--min-revision", type=int, default=None, metavar="N",
                   help="with --replica: answer from revision N or later (e.g. an update's ack), waiting briefly "
                        "or forwarding to the primary")

    p = sub.add_parser("plan", help="request a plan (or write its PDDL with --emit-pddl)")
    _zenoh_args(p, default_mode="client")
    task_args(p)
    p.add_argument("--start", help="plan from this place (default: where the map has the robot)")
    p.add_argument("--backend", default="tosm",
                   help="planner back-end: tosm (ours) or a registered alternative (services/planner/backends.py)")
    p.add_argument("--emit-pddl", type=Path, metavar="DIR", help="write domain and problem here, no bus needed")
    p.add_argument("--site", default="paper", help="with --emit-pddl: the site to plan on")
    p.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for the plan")

    p = sub.add_parser("record", help="record all traffic under the namespace to MCAP")
    _zenoh_args(p, default_mode="client")
    p.add_argument("file", type=Path, help="the MCAP file to write")
    p.add_argument("--duration", type=float, default=None, help="seconds (default: until interrupted)")

    p = sub.add_parser("replay", help="re-publish a recording, or --check it against the cores")
    _zenoh_args(p, default_mode="client")
    p.add_argument("file", type=Path, help="an MCAP file written by `tosmnav record` or the demo")
    p.add_argument("--check", action="store_true", help="feed recorded requests to fresh cores and diff")
    p.add_argument("--speed", type=float, default=1.0, help="time scale of the re-publishing (2 = twice as fast)")
    p.add_argument("--fast", action="store_true", help="as fast as possible")

    p = sub.add_parser("tables", help="print Table 4 and Table 5 beside the paper's figures")
    p.add_argument("--site", default="paper", help="the site whose tables to print")

    p = sub.add_parser("scenarios", help="plan the paper's scenarios and print them beside the paper")
    p.add_argument("--only", default="", help="comma-separated scenario names")

    p = sub.add_parser("bench", help="run every benchmark and write the report (= python -m bench)")
    p.add_argument("--quick", action="store_true", help="the short mode (CI)")
    p.add_argument("--out", type=Path, default=Path("bench/report"), help="where results.json and REPORT.md go")
    p.add_argument("--only", default="", help="comma-separated benchmark modules, e.g. bench_planner")

    p = sub.add_parser("demo", help="the main job: the paper's scenarios across processes, recorded")
    p.add_argument("--out", type=Path, default=Path("out"), help="recordings and service logs go here")
    p.add_argument("--port", type=int, default=0, help="router port (default: a free one)")
    for name in EXTENSIONS:
        importlib.import_module(name).register(sub, _zenoh_args)
    return ap


# Command modules: each has `register(subparsers, zenoh_args)` and sets `func` on its parsers.
EXTENSIONS: tuple[str, ...] = ("tosmnav.cmd_render", "tosmnav.cmd_gateway", "tosmnav.cmd_deploy", "tosmnav.cmd_perception",
                               "tosmnav.cmd_site_info", "tosmnav.cmd_validate", "tosmnav.cmd_fleet",
                               "tosmnav.cmd_console", "tosmnav.cmd_info")


# Long-running services: run as their own program, they end without the interpreter's teardown.
SERVICE_COMMANDS = frozenset({"knowledge", "planner", "router", "gateway", "perception", "dispatcher", "console"})


def main(argv: list[str] | None = None, *, own_process: bool | None = None) -> int:
    """`own_process` (default: when argv comes from the command line) lets a service that stopped
    cleanly end its process at once (services.common.lifecycle.end_process)."""
    args = build_parser().parse_args(argv)
    code = _run(args)
    if (argv is None if own_process is None else own_process) and args.command in SERVICE_COMMANDS:
        from services.common.lifecycle import end_process

        end_process(code)
    return code


def _run(args: argparse.Namespace) -> int:
    """Run a command; what a person must fix ends in one line on stderr and exit code 2."""
    try:
        if getattr(args, "func", None) is not None:
            from services.common.logs import setup_logging

            setup_logging(getattr(args, "log_level", "info"), args.command)
            code = int(args.func(args))
        else:
            code = commands.dispatch(args)
        sys.stdout.flush()  # here, where a closed pipe is handled, not at exit
        return code
    except TosmError as exc:
        return _error(args, f"{exc.code.value}: {exc.message}")
    except ConfigError as exc:
        return _error(args, f"bad configuration: {exc}")
    except BrokenPipeError:
        # the reader went away (`... | head`): stop writing, as other tools do, without a word
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:
        where = f" {exc.filename}" if exc.filename else ""
        return _error(args, f"cannot use{where}: {exc.strerror or exc}")
    except KeyboardInterrupt:
        return 130


def _error(args: argparse.Namespace, text: str) -> int:
    # zenoh's errors end in the Rust source file they came from; more lines only where a child's own
    # output follows (tosmnav up)
    text = re.sub(r"\s+at \S+\.rs:\d+\.?", "", text)
    text = "\n".join(" ".join(line.split()) if i == 0 else line for i, line in enumerate(text.splitlines()))
    print(f"tosmnav {args.command}: {text}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
