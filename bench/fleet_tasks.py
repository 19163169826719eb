"""Seeded random fleet tasks of all four kinds over a site's leaf places: the batches of the fleet
benchmark and of the dispatcher's tests (one generator, so that both draw the same kind of work)."""

from __future__ import annotations

import random
from collections.abc import Sequence

from schemas import TaskKind
from schemas.fleet import SubmitRequest
from services.knowledge.core import KnowledgeCore

__all__ = ["random_tasks", "task_places"]

#: where a task does not end: passages and cars, not places to stand in
NOT_STOPS = ("Doorway", "PassengerElevator", "FreightElevator", "Elevator")


def task_places(kc: KnowledgeCore, robots: Sequence[str] | None = None, *, in_area: bool = False) -> list[str]:
    """The leaf places of `robots` (default: all) that are not passages; with `in_area`, only
    those inside a robot's working area (not merely reachable)."""
    out: set[str] = set()
    for r in robots if robots is not None else kc.robots():
        db = kc.ondemand(r)
        out |= {p.name for p in db.places if p.is_leaf and (not in_area or p.name in db.can_working_at)
                and not any(c in NOT_STOPS for c in p.classes)}
    return sorted(out)


def random_tasks(leaves: Sequence[str], rng: random.Random, n: int, *,
                 patrols_return: bool = False) -> list[SubmitRequest]:
    """`n` tasks without robots: a guidance or a delivery of stuff1 to a random place, or a patrol or
    surveillance of two; `return_home` by a coin (or, with `patrols_return`, for patrols only)."""
    out = []
    for _ in range(n):
        k = rng.choice(list(TaskKind))
        if k is TaskKind.GUIDANCE:
            out.append(SubmitRequest(task=k, goal=rng.choice(leaves)))
        elif k is TaskKind.DELIVERY:
            out.append(SubmitRequest(task=k, goal=rng.choice(leaves), stuff="stuff1"))
        else:
            home = k is TaskKind.PATROL if patrols_return else rng.random() < 0.5
            out.append(SubmitRequest(task=k, places=tuple(rng.sample(list(leaves), 2)), return_home=home))
    return out
