"""`tosmnav robots` and `tosmnav places --robot R`: what a site holds, asked of its knowledge service."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["register", "cmd_robots", "cmd_places", "ROBOTS_QUERY"]

ROBOTS_QUERY = """PREFIX tosm: <https://w3id.org/tosmnav/tosm#>
PREFIX owl: <http://www.w3.org/2002/07/owl#>
SELECT ?robot (GROUP_CONCAT(DISTINCT ?k; separator=",") AS ?kind) (SAMPLE(?p) AS ?at) WHERE {
  GRAPH ?g { ?robot a tosm:Robot }
  GRAPH <urn:tosmnav:graph:asserted> { ?robot a ?kind0 FILTER(?kind0 != owl:NamedIndividual) }
  BIND(STRAFTER(STR(?kind0), "#") AS ?k)
  OPTIONAL { GRAPH <urn:tosmnav:graph:asserted> { ?robot tosm:isLocatedAt ?p } }
} GROUP BY ?robot ORDER BY ?robot"""


def register(sub: Any, zenoh_args: Callable[..., None]) -> None:
    p = sub.add_parser("robots", help="list the site's robots with their kind and place",
                       description="List the robots the knowledge service knows, with their kind (the "
                                   "asserted class) and where the map has them.")
    zenoh_args(p, default_mode="client")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the knowledge service")
    p.set_defaults(func=cmd_robots)

    p = sub.add_parser("places", help="list the places a robot may work at (from its on-demand database)",
                       description="List the leaf places a robot may work at (canWorkingAt, inferred by the "
                                   "paper's Rule 1), with their class and floor, from the robot's on-demand "
                                   "database.")
    zenoh_args(p, default_mode="client")
    p.add_argument("--robot", required=True, help="the robot, e.g. kirobot1 (see `tosmnav robots`)")
    p.add_argument("--all", action="store_true", help="every place in the robot's database, not only leaf places")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the knowledge service")
    p.set_defaults(func=cmd_places)


def cmd_robots(args: argparse.Namespace) -> int:
    from schemas import Keys
    from services.common.lifecycle import open_session
    from tosmnav.commands import _client_settings, _fail, _get_one

    keys = Keys(args.namespace)
    with open_session(_client_settings(args)) as session:
        ok, payload, _enc = _get_one(session, keys.sparql, ROBOTS_QUERY.encode(), "application/sparql-query",
                                     args.timeout, keys)
    if not ok:
        return int(_fail(payload))
    rows = [{k: v["value"] for k, v in b.items()} for b in json.loads(payload)["results"]["bindings"]]
    if not rows:
        print("the map has no robots")
        return 1
    table = [(r["robot"].rsplit("#", 1)[-1], r.get("kind", ""), r.get("at", "").rsplit("#", 1)[-1]) for r in rows]
    _print(("robot", "kind", "at"), table)
    return 0


def cmd_places(args: argparse.Namespace) -> int:
    from schemas import Keys, OnDemandDatabase, OnDemandRequest, decode, encode
    from services.common.bus import msgpack_encoding
    from services.common.lifecycle import open_session
    from tosmnav.commands import _client_settings, _fail, _get_one

    keys = Keys(args.namespace)
    req = OnDemandRequest(robot=args.robot)
    with open_session(_client_settings(args)) as session:
        ok, payload, _enc = _get_one(session, keys.ondemand(args.robot), encode(req),
                                     msgpack_encoding(req.TYPE), args.timeout, keys)
    if not ok:
        return int(_fail(payload))
    db = decode(payload, OnDemandDatabase)
    working = set(db.can_working_at)
    shown = [p for p in db.places if args.all or p.name in working]
    _print(("place", "class", "floor", "inside"),
           [(p.name, ",".join(p.classes), "" if p.floor is None else str(p.floor), ",".join(p.inside))
            for p in sorted(shown, key=lambda p: p.name)])
    print(f"{db.robot} ({', '.join(db.robot_classes)}) may work at {len(working)} places; map revision {db.revision}")
    return 0


def _print(header: tuple[str, ...], rows: Sequence[tuple[str, ...]]) -> None:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, tuple("-" * w for w in widths), *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
