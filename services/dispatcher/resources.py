"""Which places are shared resources, and which chain of them each stretch of a plan passes.

The rule (elevator cars, doorways narrower than two robots, places marked `tosm:singleRobot`) is
`services.domain.shared`, which the executive and the simulator read too. A chain is what the
robot passes between two stops in free space; the reservation table grants it all at once
(`reservations.py`). `chains` gives, for each such stretch, the index of its first behavior.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from schemas.messages import OnDemandDatabase, PlanReply
from services.domain.shared import segments, shared_places

__all__ = ["shared_resources", "chains"]


def shared_resources(databases: Iterable[OnDemandDatabase]) -> dict[str, str]:
    """resource -> why it is shared, over the places of the fleet's on-demand databases."""
    return shared_places(databases)


def chains(plan: PlanReply, resources: Mapping[str, str]) -> list[tuple[int, frozenset[str]]]:
    """(first behavior index, the resources it passes) for each stretch of the plan that passes any."""
    return [(s.first, s.resources) for s in segments(plan.behaviors, resources)]
