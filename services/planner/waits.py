"""Expected waits at shared places (`PlanRequest.waits`) as extra cost of the behaviors entering them.

A movement behavior enters the places it passes (doorways, the elevator car) and the place it
ends in; those are reserved together before it starts (`services.domain.shared`), so their waits
overlap and the behavior costs its duration plus the *largest* wait among them. Behaviors in a
row that share one reservation (a stretch through a single-robot place) each add theirs: the
planner's wait is then an upper bound of the reservation's. Dijkstra stays exact on these
non-negative costs, so a plan the engine calls optimal is optimal for duration + waits.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from services.domain.shared import MOVING, passed_by

__all__ = ["Waits", "check_waits", "relevant", "entered", "behavior_wait", "plan_wait"]

Waits = Mapping[str, float]
_MOVING = frozenset(MOVING)


def check_waits(waits: object) -> str | None:
    """Why `PlanRequest.waits` is not (place, seconds) pairs with finite seconds >= 0 and each place
    once, or None when it is."""
    if not isinstance(waits, tuple):
        return f"waits must be a tuple of (place, seconds) pairs, got {type(waits).__name__}"
    seen: set[str] = set()
    for i, pair in enumerate(waits):
        if not isinstance(pair, tuple) or len(pair) != 2 or not isinstance(pair[0], str) or not pair[0]:
            return f"waits[{i}] must be a (place, seconds) pair with a place name, got {pair!r}"
        place, secs = pair
        if isinstance(secs, bool) or not isinstance(secs, (int, float)) or not math.isfinite(secs) or secs < 0:
            return f"waits[{i}]: the wait at {place} must be a finite number of seconds >= 0, got {secs!r}"
        if place in seen:
            return f"waits[{i}]: {place} is listed twice"
        seen.add(place)
    return None


def relevant(waits: Sequence[tuple[str, float]], places: Mapping[str, str]) -> tuple[tuple[str, float], ...]:
    """The positive waits at places of a problem (`places`: its objects and their kinds), sorted: the
    waits that can change its plan, and the key of its weighted graph."""
    return tuple(sorted((p, float(w)) for p, w in waits if w > 0 and p in places))


def entered(behavior: Sequence[str]) -> tuple[str, ...]:
    """The places a movement behavior enters: those it passes and the one it ends in."""
    if not behavior or behavior[0] not in MOVING or len(behavior) < 4:
        return ()
    return (*passed_by(behavior), behavior[3])


def behavior_wait(behavior: Sequence[str], waits: Waits) -> float:
    """The expected wait before `behavior`: the largest wait of the places it enters (0 for none).
    A movement behavior's arguments after robot and from are what it enters (`entered`, in another
    order): read in place, as the graph asks this for every behavior it offers."""
    if len(behavior) < 4 or behavior[0] not in _MOVING:
        return 0.0
    w = 0.0
    for p in behavior[3:]:
        x = waits.get(p)
        if x is not None and x > w:
            w = x
    return w


def plan_wait(behaviors: Sequence[Sequence[str]], waits: Waits) -> float:
    """The expected waits a plan incurs (what the engine added to its duration)."""
    return sum(behavior_wait(b, waits) for b in behaviors) if waits else 0.0
