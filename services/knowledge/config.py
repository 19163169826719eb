"""The knowledge service's SPARQL flags (`tosmnav knowledge --sparql-...`), kept beside the limits
they set so that the command line stays one line in tosmnav/cli.py."""

from __future__ import annotations

import argparse

from .sparql_limits import SparqlLimits

__all__ = ["add_sparql_flags", "add_replica_flags", "sparql_settings"]

_D = SparqlLimits()


def add_sparql_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("SPARQL limits (the site operator's: readers can only ask for less)")
    g.add_argument("--sparql-timeout", type=float, default=_D.timeout_s, metavar="S",
                   help=f"time limit of one query (default {_D.timeout_s:g}); an asker may lower it with ?timeout=S")
    g.add_argument("--sparql-update-timeout", type=float, default=_D.update_timeout_s, metavar="S",
                   help=f"time limit of one SPARQL update (default {_D.update_timeout_s:g})")
    g.add_argument("--sparql-max-bytes", type=int, default=_D.max_bytes, metavar="N",
                   help=f"largest query or update text (default {_D.max_bytes})")
    g.add_argument("--sparql-max-depth", type=int, default=_D.max_depth, metavar="N",
                   help=f"deepest nesting of {{}}, () and [] (default {_D.max_depth})")
    g.add_argument("--sparql-max-tokens", type=int, default=_D.max_tokens, metavar="N",
                   help=f"most tokens in one text (default {_D.max_tokens})")
    g.add_argument("--sparql-max-result-bytes", type=int, default=_D.max_result_bytes, metavar="N",
                   help=f"largest serialised result (default {_D.max_result_bytes})")
    g.add_argument("--sparql-readers", type=int, default=2, metavar="N",
                   help="reader processes that answer queries beside the writer (default 2)")
    g.add_argument("--sparql-allow-service", action="append", default=[], metavar="IRI",
                   help="an endpoint SERVICE may call (exact, or a prefix ending in / or #); SERVICE is off without it")
    g.add_argument("--sparql-allow-load", action="append", default=[], metavar="IRI",
                   help="a source LOAD may fetch (exact, or a prefix ending in / or #); LOAD is off without it")


def add_replica_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("read replica (the map comes from the primary: --site and --store do not apply)")
    g.add_argument("--replica", action="store_true",
                   help="run a read replica of the namespace's knowledge service (the primary): it loads the "
                        "primary's map, follows its MapChanged deltas and answers reads on "
                        "<ns>/knowledge/replica/<instance>/...; writes are refused")
    g.add_argument("--replica-wait", type=float, default=1.0, metavar="S",
                   help="how long a read with min_revision waits for the replica to get there before it goes "
                        "to the primary (default 1)")
    g.add_argument("--replica-check", type=float, default=2.0, metavar="S",
                   help="with no delta for this long, ask the primary's revision and catch up if behind (default 2)")


def sparql_settings(args: argparse.Namespace) -> tuple[SparqlLimits, int]:
    """The limits and the number of reader processes the flags ask for (ValueError if out of range)."""
    if args.sparql_readers < 1:
        raise ValueError(f"--sparql-readers must be at least 1, not {args.sparql_readers}")
    try:
        return _limits(args), args.sparql_readers
    except ValueError as exc:  # name the flag, not the field
        text = str(exc)
        for field, flag in _FLAGS.items():
            text = text.replace(f"SPARQL limit {field} ", f"{flag} ")
        raise ValueError(text) from None


_FLAGS = {"max_bytes": "--sparql-max-bytes", "max_depth": "--sparql-max-depth", "max_tokens": "--sparql-max-tokens",
          "timeout_s": "--sparql-timeout", "max_result_bytes": "--sparql-max-result-bytes",
          "update_timeout_s": "--sparql-update-timeout"}


def _limits(args: argparse.Namespace) -> SparqlLimits:
    return SparqlLimits(max_bytes=args.sparql_max_bytes, max_depth=args.sparql_max_depth,
                        max_tokens=args.sparql_max_tokens, timeout_s=args.sparql_timeout,
                        max_result_bytes=args.sparql_max_result_bytes, update_timeout_s=args.sparql_update_timeout,
                        allow_service=tuple(args.sparql_allow_service), allow_load=tuple(args.sparql_allow_load))
