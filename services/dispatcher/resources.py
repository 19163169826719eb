"""Which places are shared resources, and which chain of them each behavior of a plan passes.

Shared: every elevator car, and every doorway narrower than two robots of the fleet side by side
(its entrance below the sum of the two widest footprints). A behavior's chain is what the robot
passes between two leaf places, where it stands in free space: the doorway of
`goto_place_through_doorway`, the doorways and the car of `move_floor_using_elevator`. These are
the chains the reservation table grants all at once (`reservations.py`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from schemas.messages import OnDemandDatabase, PlanReply

__all__ = ["shared_resources", "chains"]


def _is(classes: Iterable[str], suffix: str) -> bool:
    return any(c.endswith(suffix) for c in classes)


def shared_resources(databases: Iterable[OnDemandDatabase]) -> dict[str, str]:
    """resource -> why it is shared, over the places of the fleet's on-demand databases."""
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
            elif _is(p.classes, "Doorway") and two is not None and p.entrance_size is not None \
                    and p.entrance_size < two:
                out[p.name] = f"its entrance ({p.entrance_size:g} m) is narrower than two robots ({two:g} m)"
    return out


def chains(plan: PlanReply, resources: Mapping[str, str]) -> list[tuple[int, frozenset[str]]]:
    """(behavior index, the resources it passes) for each behavior of the plan that passes any."""
    out = []
    for i, b in enumerate(plan.behaviors):
        if b and b[0] == "goto_place_through_doorway" and len(b) >= 5:
            passed = {b[4]}
        elif b and b[0] == "goto_place_through_doorways" and len(b) >= 6:
            passed = {b[4], b[5]}
        elif b and b[0] == "move_floor_using_elevator" and len(b) >= 7:
            passed = {b[4], b[5], b[6]}
        else:
            passed = set()
        chain = frozenset(p for p in passed if p in resources)
        if chain:
            out.append((i, chain))
    return out
