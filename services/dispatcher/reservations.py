"""Shared resources (elevator cars, narrow doorways, single-robot places) reserved by one robot at a time.

A robot asks for a *chain*: the resources it passes without stopping in free space between them
(a doorway and the elevator behind it, say). Rules:

1. A chain is granted all at once or not at all, and a robot asks only while it holds nothing
   (it waits in free space, never inside a resource). It gives each resource back as it leaves it.
2. Requests are served in ticket order (by rank: a ticket's number, or the place it kept, rule 3):
   a waiting request is granted when every resource of its chain is free and no earlier waiting
   request wants one of them.
3. A request that waits past its timeout is withdrawn, with the reason (who holds what, since
   when, how many wait ahead), so that the robot can re-plan (another elevator, say). If the
   re-plan still needs one of those resources and the robot asks again within `reask_grace`
   seconds of its timeout, the new request (a new ticket) keeps the old one's place in the queue
   (its rank) and when it first asked: a robot that waited is not sent behind the robots that came
   after it each time its wait runs out (at a busy elevator that was every time, and the same robot
   timed out again).

Deadlock freedom, by construction. A deadlock needs a cycle of robots each holding a resource
while waiting for another (hold and wait). Rule 1 removes hold-and-wait: a waiting robot holds
nothing, and a holding robot waits for nothing, so it leaves its resources in finite time (its
own motion, bounded by the timeout of the executive). Rule 2 makes the queue itself cycle-free:
the earliest waiting request only waits for holders, who all release; once they have, no earlier
request stands in its way, so it is granted; by induction on tickets every request is granted or
times out, and no later request overtakes an earlier one on a shared resource (fairness).
(Per-resource FIFO queues without rule 2 can deadlock: {X, Y} first on X and {Y, X} first on Y.)

`expected_wait` says how long a chain would wait now: the latest expected release among its
holders and the chains queued before it on the same resources, so that a plan can prefer a free
elevator. Pure: the clock is injected.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

__all__ = ["ReservationTable", "Ticket", "Hold"]


@dataclass(frozen=True)
class Hold:
    robot: str
    resource: str
    since: float
    until: float  # expected release


@dataclass
class Ticket:
    number: int
    robot: str
    resources: frozenset[str]
    asked: float
    expected: float  # seconds it expects to hold the chain
    deadline: float  # when it gives up waiting
    granted_at: float | None = None
    withdrawn: str = ""  # why it stopped waiting (timeout)
    reason: str = ""  # why it waits, or "granted"
    rank: int = 0  # its place in the queue: its number, or the place of the ticket it asked again for (rule 3)

    def __post_init__(self) -> None:
        if not self.rank:
            self.rank = self.number


@dataclass
class ReservationTable:
    clock: Callable[[], float]
    holds: dict[str, Hold] = field(default_factory=dict)  # resource -> its holder
    waiting: list[Ticket] = field(default_factory=list)  # in rank order (rule 2)
    reask_grace: float = 120.0  # seconds after a timeout in which asking again keeps the ticket's place
    _next: int = 0
    _timed_out: dict[str, Ticket] = field(default_factory=dict)  # robot -> its last ticket that timed out

    def held_by(self, robot: str) -> list[str]:
        return sorted(r for r, h in self.holds.items() if h.robot == robot)

    def request(self, robot: str, resources: Iterable[str], *, expected: float, timeout: float) -> Ticket:
        """Ask for a chain. Granted now, or waiting (its `reason` says for whom)."""
        chain = frozenset(resources)
        if not chain:
            raise ValueError("a reservation needs at least one resource")
        if self.held_by(robot):
            raise ValueError(f"{robot} still holds {', '.join(self.held_by(robot))}: release before asking again")
        if any(t.robot == robot for t in self.waiting):
            raise ValueError(f"{robot} is already waiting for a reservation")
        now = self.clock()
        self._next += 1
        prior = self._timed_out.pop(robot, None)
        if prior is not None and prior.resources & chain and now - prior.deadline <= self.reask_grace:
            # asked again after its timeout, for some of the same: its old place in the queue
            t = Ticket(number=self._next, robot=robot, resources=chain, asked=prior.asked, expected=expected,
                       deadline=now + timeout, rank=prior.rank)
            bisect.insort(self.waiting, t, key=_rank)
        else:
            t = Ticket(number=self._next, robot=robot, resources=chain, asked=now, expected=expected,
                       deadline=now + timeout)
            self.waiting.append(t)  # the highest rank yet
        self._grant(now)
        if t.granted_at is None:
            t.reason = self._why(t)
        return t

    def release(self, robot: str, resources: Iterable[str] | None = None) -> list[Ticket]:
        """Give back some (default: all) of a robot's resources; the tickets granted as a result."""
        names = set(self.held_by(robot)) if resources is None else set(resources)
        for r in names:
            h = self.holds.get(r)
            if h is None or h.robot != robot:
                raise ValueError(f"{robot} does not hold {r}")
            del self.holds[r]
        return self._grant(self.clock())

    def expire(self) -> list[Ticket]:
        """Withdraw the requests that waited past their timeout (each with why); then grant what can be."""
        now = self.clock()
        out = []
        for t in list(self.waiting):
            if now >= t.deadline:
                t.withdrawn = f"waited {now - t.asked:.0f} s, past its timeout: {self._why(t)}"
                self.waiting.remove(t)
                self._timed_out[t.robot] = t
                out.append(t)
        self._grant(now)
        return out

    def forget(self, robot: str) -> None:
        """The robot left (or stopped waiting): asking later is asking anew."""
        self._timed_out.pop(robot, None)

    def expected_wait(self, resources: Iterable[str]) -> tuple[float, str]:
        """How long a chain asked now would wait, and why (0 and "" when it is free)."""
        now = self.clock()
        chain = set(resources)
        free_at = {r: self.holds[r].until if r in self.holds else now for r in chain}
        why = [f"{r} held by {self.holds[r].robot} until about {self.holds[r].until:.0f} s" for r in sorted(chain)
               if r in self.holds]
        for t in self.waiting:  # queued before it: each takes its chain after its own wait
            if t.resources & chain:
                start = max([now, *(free_at.get(r, now) for r in t.resources)])
                for r in t.resources & chain:
                    free_at[r] = max(free_at[r], start + t.expected)
                why.append(f"{t.robot} queued for {', '.join(sorted(t.resources & chain))}")
        wait = max(0.0, max(free_at.values(), default=now) - now)
        return wait, "; ".join(why)

    def _grant(self, now: float) -> list[Ticket]:
        granted = []
        claimed: set[str] = set()  # resources wanted by earlier waiting requests
        for t in list(self.waiting):
            if not (t.resources & claimed) and all(r not in self.holds for r in t.resources):
                for r in t.resources:
                    self.holds[r] = Hold(robot=t.robot, resource=r, since=now, until=now + t.expected)
                t.granted_at, t.reason = now, "granted"
                self.waiting.remove(t)
                granted.append(t)
            claimed |= t.resources if t.granted_at is None else set()
        for t in self.waiting:
            t.reason = self._why(t)
        return granted

    def _why(self, t: Ticket) -> str:
        parts = [f"{r} held by {self.holds[r].robot} since {self.holds[r].since:.0f} s" for r in sorted(t.resources)
                 if r in self.holds]
        ahead = [w for w in self.waiting if w.rank < t.rank and w.resources & t.resources]
        if ahead:
            parts.append(f"{len(ahead)} request(s) ahead for the same resources ({', '.join(w.robot for w in ahead)})")
        return "; ".join(parts) or "free"


def _rank(t: Ticket) -> int:
    return t.rank
