"""Which places of a site take one robot at a time, and which of them each stretch of a plan passes.

Shared: every elevator car, every doorway narrower than two robots of the fleet side by side (its
`entranceSize` below the sum of the two widest `footPrintSize`), and every leaf place marked
`tosm:singleRobot`. The dispatcher reserves them (`services/dispatcher/reservations.py`), the
executive asks before entering, and the simulator refuses a second robot in one; all three read
the same rule here so that they agree on what is shared.

A *segment* is the stretch of a plan between two stops in free space: one behavior usually (the
doorway of `goto_place_through_doorway`, the doorways and the car of `move_floor_using_elevator`),
several when a behavior ends in a single-robot place (the robot stands in it, so the segment goes
on until a moving behavior leaves it). A segment's resources are reserved all at once before its
first behavior and given back after its last.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass

from schemas.messages import OnDemandDatabase

__all__ = ["shared_places", "Segment", "segments", "passed_by", "MOVING"]

MOVING = ("goto_place", "goto_place_through_doorway", "goto_place_through_doorways", "move_floor_using_elevator")


def _is(classes: Iterable[str], suffix: str) -> bool:
    return any(c.endswith(suffix) for c in classes)


def shared_places(databases: Iterable[OnDemandDatabase]) -> dict[str, str]:
    """place -> why it takes one robot at a time, over the places of the fleet's on-demand databases."""
    dbs = list(databases)
    widths = sorted((db.footprint for db in dbs if db.footprint is not None), reverse=True)
    two = sum(widths[:2]) if len(widths) >= 2 else None
    out: dict[str, str] = {}
    for db in dbs:
        for p in db.places:
            if not p.is_leaf or p.name in out:
                continue
            if _is(p.classes, "Elevator"):
                out[p.name] = "an elevator car takes one robot"
            elif p.single_robot:
                out[p.name] = "the map marks it single-robot (tosm:singleRobot)"
            elif _is(p.classes, "Doorway") and two is not None and p.entrance_size is not None \
                    and p.entrance_size < two:
                out[p.name] = f"its entrance ({p.entrance_size:g} m) is narrower than two robots ({two:g} m)"
    return out


def passed_by(behavior: Sequence[str]) -> tuple[str, ...]:
    """The places a behavior passes between its `from` and its `to` (doorways, the car)."""
    if not behavior:
        return ()
    name = behavior[0]
    if name == "goto_place_through_doorway" and len(behavior) >= 5:
        return (behavior[4],)
    if name == "goto_place_through_doorways" and len(behavior) >= 6:
        return (behavior[4], behavior[5])
    if name == "move_floor_using_elevator" and len(behavior) >= 7:
        return (behavior[4], behavior[5], behavior[6])
    return ()


@dataclass(frozen=True)
class Segment:
    first: int  # index of the behavior before which the resources are reserved
    last: int  # index of the behavior after which they are given back
    resources: frozenset[str]


def segments(behaviors: Sequence[Sequence[str]], shared: Collection[str]) -> list[Segment]:
    """The stretches of a plan that pass shared places, each with the places it passes (a robot that
    starts a plan in a shared place is in it already: only what it enters is reserved)."""
    out: list[Segment] = []
    cur: tuple[int, set[str]] | None = None
    for i, b in enumerate(behaviors):
        moving = bool(b) and b[0] in MOVING and len(b) > 3
        if not moving:
            continue  # a robot standing in a shared place keeps it through what it does there
        here = {p for p in passed_by(b) if p in shared}
        dest = b[3]
        if dest in shared:
            here.add(dest)
        if cur is None:
            if here:
                cur = (i, here)
        else:
            cur[1].update(here)
        if cur is not None and dest not in shared:
            out.append(Segment(cur[0], i, frozenset(cur[1])))
            cur = None
    if cur is not None:
        out.append(Segment(cur[0], len(behaviors) - 1, frozenset(cur[1])))
    return out
