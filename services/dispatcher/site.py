"""What the dispatcher asks the knowledge service about the site (SPARQL), and how it reads the answers.

The robots of the site (instances of tosm:Robot, live or not, so that refusals can name them)
and the kind of every place (to tell a doorway from an elevator, and a place outside a robot's
area from one that does not exist), and where a delivery's stuff is (its pickup bounds the robots'
costs). Pure: the adapter sends the query, these parse the JSON. `changes_places` tells which map
changes make those answers (and the robots' geometries) stale.
"""

from __future__ import annotations

import json

from schemas.errors import ErrorCode, TosmError
from schemas.keys import valid_chunk
from schemas.messages import ChangeKind, MapChanged

from .obstacles import PlaceKinds

__all__ = ["ROBOTS_QUERY", "PLACES_QUERY", "robot_names", "place_kinds", "stuff_query", "stuff_place",
           "changes_places"]

_TOSM = "https://w3id.org/tosmnav/tosm#"
ROBOTS_QUERY = f"SELECT DISTINCT ?r WHERE {{ GRAPH ?g {{ ?r a <{_TOSM}Robot> }} }} ORDER BY ?r"
PLACES_QUERY = (f"PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#> SELECT DISTINCT ?p ?c WHERE "
                f"{{ GRAPH ?g {{ ?p a ?c }} . ?c rdfs:subClassOf* <{_TOSM}Place> }}")


def stuff_query(stuff: str) -> str | None:
    """Where the map has an object: the place the planner picks it up at (the first of its asserted
    isInsideOf, as the on-demand database says). None for a name that is not a name."""
    if not valid_chunk(stuff):
        return None
    return (f"SELECT ?p WHERE {{ GRAPH <urn:tosmnav:graph:asserted> {{ <{_TOSM}{stuff}> <{_TOSM}isInsideOf> ?p }} }} "
            "ORDER BY ?p LIMIT 1")


def stuff_place(body: bytes) -> str | None:
    rows = [b for b in _rows(body) if "p" in b]
    return _local(rows[0]["p"]["value"]) if rows else None


def _local(iri: str) -> str:
    return iri.rsplit("#", 1)[-1]


def _rows(body: bytes) -> list[dict[str, dict[str, str]]]:
    try:
        rows = json.loads(body)["results"]["bindings"]
    except (ValueError, KeyError, TypeError) as exc:
        raise TosmError(f"the knowledge service's SPARQL answer is not SPARQL JSON results: {exc!r}",
                        ErrorCode.INTERNAL) from None
    return list(rows)


def robot_names(body: bytes) -> tuple[str, ...]:
    return tuple(sorted({_local(b["r"]["value"]) for b in _rows(body) if "r" in b}))


def place_kinds(body: bytes) -> PlaceKinds:
    out: dict[str, set[str]] = {}
    for b in _rows(body):
        if "p" in b and "c" in b:
            out.setdefault(_local(b["p"]["value"]), set()).add(_local(b["c"]["value"]))
    return {p: tuple(sorted(c)) for p, c in out.items()}


#: changes that leave the places' kinds and every robot's geometry as they were: a robot reporting
#: where it is, and a door opened or closed (the geometry is what a robot may ever use, whatever the
#: doors, `bounds._static_usable`; the planner sees the door's state in each plan)
# what leaves the places' kinds and every robot's geometry as they were: robots reporting where
# they are, doors, and perception's objects (an object is never a place, and a geometry reads
# places, connections and the robot, not objects)
_KEEP_PLACES = frozenset({ChangeKind.ROBOT_LOCATED, ChangeKind.DOOR_STATE, ChangeKind.OBJECT_ADDED,
                          ChangeKind.OBJECT_MOVED, ChangeKind.OBJECT_REMOVED, ChangeKind.OBJECT_REIDENTIFIED})


def changes_places(event: MapChanged) -> bool:
    """Whether a map change may change the places' kinds or a robot's geometry (areas, widths,
    elevators, blocked places). Robots reporting where they are, doors opening and closing and
    perception's objects coming, moving and going (most changes of a busy fleet) do not: asking the places and every robot's geometry again
    after each of them made every submit of a moving fleet pay a SPARQL query and a round trip
    and a geometry per robot (the campus run: 100 robots on the 10x site, about 20 s a submit
    while the simulated robots opened doors). An update without its list of changes (a SPARQL
    update) may have changed anything."""
    return not event.changes or any(c.kind not in _KEEP_PLACES for c in event.changes)
