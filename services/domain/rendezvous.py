"""Rendezvous (highest-random-weight) hashing: which live member owns a key (a planner replica a
robot, a knowledge read replica a robot's reads).

Every replica computes the same answer from the same set of live replica ids (their liveliness
tokens), so no coordinator is needed. A robot's owner is the replica whose hash with the robot
is highest: removing a replica moves only the robots it owned, adding one moves only the robots
it now wins (about 1/N of them), and every robot has exactly one owner while any replica lives.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable

__all__ = ["weight", "owner", "assign", "owned_by"]


def weight(replica: str, robot: str) -> int:
    """A stable 64-bit weight of the pair (the same on every host and Python run: not `hash()`)."""
    digest = hashlib.blake2b(f"{replica}\x00{robot}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big")


def owner(robot: str, replicas: Iterable[str]) -> str | None:
    """The replica owning `robot`, or None when there is no replica; ties break on the id."""
    best: tuple[int, str] | None = None
    for r in replicas:
        cand = (weight(r, robot), r)
        if best is None or cand > best:
            best = cand
    return None if best is None else best[1]


def assign(robots: Iterable[str], replicas: Iterable[str]) -> dict[str, str]:
    """Each robot's owner (empty when there is no replica)."""
    members = tuple(sorted(set(replicas)))
    if not members:
        return {}
    return {robot: owner(robot, members) or "" for robot in robots}


def owned_by(me: str, robots: Iterable[str], replicas: Iterable[str]) -> frozenset[str]:
    """The robots `me` owns among `robots` when `replicas` (with `me` among them) are live."""
    members = set(replicas) | {me}
    return frozenset(r for r, o in assign(robots, members).items() if o == me)
