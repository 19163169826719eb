"""The reservation service of the fleet: `fleet/reserve`, `fleet/release`, `fleet/resources`.

A thin layer over the `ReservationTable` (deadlock-free by construction, see reservations.py):
it keeps to the site's shared places (`services.domain.shared`), turns tickets into replies and
`ReservationEvent`s (every wait with who holds what, since when and how many are ahead), makes a
repeated ask of a waiting robot a poll of its ticket, withdraws requests past their timeout and
the requests and holds of a robot lost from the bus. Pure: the clock is injected; the adapter
serves it and puts the events on `<ns>/fleet/reservations/<robot>`.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from schemas.errors import ErrorCode, TosmError
from schemas.fleet import (
    Holder,
    ReleaseReply,
    ReleaseRequest,
    ReservationEvent,
    ReserveReply,
    ReserveRequest,
    ReserveStatus,
    ResourcesReply,
    SharedResource,
)
from schemas.messages import PlanReply, PlanRequest, PlanStatus

from .costs import CheckedPlanner, Planned
from .reservations import ReservationTable, Ticket
from .resources import chains

__all__ = ["ResourceService", "BadReservation", "Stats", "planning_with_waits", "Mark"]

#: how a shared place is held and queued for: (holder, since, until) or None, and the waiting tickets
Mark = tuple[tuple[str, float, float] | None, tuple[int, ...]]


class BadReservation(TosmError, ValueError):
    code = ErrorCode.BAD_REQUEST


@dataclass
class Stats:
    """What the service did: the waits per resource (seconds), the timeouts, the grants."""

    granted: int = 0
    waited: dict[str, list[float]] = field(default_factory=dict)  # resource -> each granted wait
    timed_out: int = 0
    unexplained: int = 0  # waits without a reason (must stay 0)


class ResourceService:
    def __init__(self, shared: Mapping[str, str], clock: Callable[[], float]) -> None:
        self.shared = dict(shared)
        self.clock = clock
        self.table = ReservationTable(clock=clock)
        self.lock = threading.Lock()
        self.stats = Stats()
        self._tickets: dict[str, Ticket] = {}  # robot -> its waiting ticket
        self._ended: dict[int, ReservationEvent] = {}  # ticket -> how it ended (answers polls; recent ones)

    # ------------------------------------------------------------------ queries
    def reserve(self, req: ReserveRequest) -> tuple[ReserveReply, list[ReservationEvent]]:
        for name, x in (("expected", req.expected), ("timeout", req.timeout)):
            if not math.isfinite(x) or x < 0:
                raise BadReservation(f"{name} must be a finite number of seconds >= 0, got {x}")
        if not req.robot:
            raise BadReservation("a reservation needs the robot's name")
        chain = frozenset(r for r in req.resources if r in self.shared)
        with self.lock:
            events = self._expire()
            now = self.clock()
            if not chain:
                return ReserveReply(robot=req.robot, status=ReserveStatus.GRANTED, asked_at=now, granted_at=now,
                                    reason="none of these places is shared: nothing to reserve"), events
            held = set(self.table.held_by(req.robot))
            if chain <= held:  # asked again after its grant (a lost reply): it has them
                return self._reply(req.robot, ReserveStatus.GRANTED, sorted(chain), 0, now, now, "granted"), events
            t = self._tickets.get(req.robot)
            if req.ticket and (t is None or t.number != req.ticket):  # a poll of a ticket no longer waiting
                end = self._ended.get(req.ticket)
                if end is None or end.robot != req.robot:
                    return ReserveReply(robot=req.robot, status=ReserveStatus.WITHDRAWN, ticket=req.ticket,
                                        asked_at=now, reason=f"ticket {req.ticket} of {req.robot} is not queued "
                                                             "(never asked, or forgotten): ask anew"), events
                return ReserveReply(robot=req.robot, status=end.status, resources=end.resources, ticket=end.ticket,
                                    asked_at=round(end.at - end.waited, 3),
                                    granted_at=end.at if end.status is ReserveStatus.GRANTED else None,
                                    reason=end.reason), events
            if t is not None and t.resources != chain:
                raise BadReservation(f"{req.robot} is waiting for {', '.join(sorted(t.resources))}: release it "
                                     "before asking for another chain")
            if t is None:
                if held:
                    raise BadReservation(f"{req.robot} still holds {', '.join(sorted(held))}: release before asking "
                                         "again (a robot waits holding nothing)")
                t = self.table.request(req.robot, chain, expected=req.expected, timeout=req.timeout)
                if t.granted_at is None:
                    self._tickets[req.robot] = t
                    events.append(self._event(t, ReserveStatus.WAITING))
                else:
                    self._granted(t)
                    events.append(self._event(t, ReserveStatus.GRANTED))
                events += self._sweep()
            status = ReserveStatus.GRANTED if t.granted_at is not None else ReserveStatus.WAITING
            return self._reply(req.robot, status, sorted(t.resources), t.number, t.asked, t.granted_at,
                               t.reason), events

    def release(self, req: ReleaseRequest) -> tuple[ReleaseReply, list[ReservationEvent]]:
        with self.lock:
            events = self._expire()
            withdrawn = False
            t = self._tickets.pop(req.robot, None)
            if t is not None and t.granted_at is None and (not req.resources or t.resources & set(req.resources)):
                self.table.waiting.remove(t)
                self.table.forget(req.robot)
                t.withdrawn = f"{req.robot} stopped waiting"
                events.append(self._event(t, ReserveStatus.WITHDRAWN))
                withdrawn = True
            elif t is not None:
                self._tickets[req.robot] = t
            held = self.table.held_by(req.robot)
            names = held if not req.resources else sorted(set(req.resources) & set(held))
            granted = self.table.release(req.robot, names) if names else self.table.release(req.robot, [])
            now = self.clock()
            if names:
                events.append(ReservationEvent(robot=req.robot, ticket=0, status=ReserveStatus.GRANTED, at=now,
                                               resources=tuple(names), released=True, reason="released"))
            events += self._grants(granted)
            return ReleaseReply(robot=req.robot, released=tuple(names), withdrawn=withdrawn,
                                granted=tuple(g.robot for g in granted)), events

    def resources(self) -> ResourcesReply:
        with self.lock:
            self._expire()
            out = []
            for name, why in sorted(self.shared.items()):
                h = self.table.holds.get(name)
                n = sum(1 for t in self.table.waiting if name in t.resources)
                out.append(SharedResource(name=name, why=why, holder=h.robot if h else "",
                                          since=h.since if h else None, waiting=n))
            return ResourcesReply(resources=tuple(out), now=self.clock())

    def expected_wait(self, resources: Iterable[str]) -> tuple[float, str]:
        chain = [r for r in resources if r in self.shared]
        if not chain:
            return 0.0, ""
        with self.lock:
            return self.table.expected_wait(chain)

    def waits(self) -> tuple[tuple[str, float], ...]:
        """(shared place, expected wait in s) of every place held or queued for, as a plan request's
        `waits`: the planner weighs them, so a plan may take a free elevator instead of a busy one.
        Rounded up to the second, so that the planner's weighted graphs are reused within a second."""
        with self.lock:
            return self._waits()

    def snapshot(self) -> tuple[tuple[tuple[str, float], ...], dict[str, Mark]]:
        """The waits and, taken with them, the mark of every busy shared place (`unchanged` compares)."""
        with self.lock:
            return self._waits(), self._marks()

    def unchanged(self, marks: Mapping[str, Mark], places: Iterable[str]) -> bool:
        """Whether these places are held and queued for as they were when `marks` was taken (the
        same holder and hold, the same tickets waiting); the passing of time alone changes nothing."""
        want = set(places)
        with self.lock:
            now = self._marks(want)
        return all(now.get(p) == marks.get(p) for p in want)

    def wait_of(self, places: Iterable[str]) -> dict[str, float]:
        """The expected wait of each of these places alone, now (0 when free)."""
        with self.lock:
            return {p: self.table.expected_wait([p])[0] for p in places}

    def _waits(self) -> tuple[tuple[str, float], ...]:
        busy = set(self.table.holds).union(*(t.resources for t in self.table.waiting)) & self.shared.keys()
        out = []
        for place in sorted(busy):
            wait, _why = self.table.expected_wait([place])
            if wait > 0:
                out.append((place, float(math.ceil(wait - 1e-9))))
        return tuple(out)

    def _marks(self, places: Iterable[str] | None = None) -> dict[str, Mark]:
        want = None if places is None else set(places)
        out: dict[str, Mark] = {}
        for r, h in self.table.holds.items():
            if want is None or r in want:
                out[r] = ((h.robot, h.since, h.until), ())
        for t in self.table.waiting:
            for r in t.resources:
                if want is None or r in want:
                    hold, tickets = out.get(r, (None, ()))
                    out[r] = (hold, (*tickets, t.number))
        return out

    # ------------------------------------------------------------------ time and loss
    def expire(self) -> list[ReservationEvent]:
        with self.lock:
            return self._expire()

    def robot_lost(self, robot: str, why: str) -> list[ReservationEvent]:
        """A robot left the bus: its waiting request is withdrawn and what it holds is given back."""
        with self.lock:
            events = []
            self.table.forget(robot)
            t = self._tickets.pop(robot, None)
            if t is not None and t in self.table.waiting:
                self.table.waiting.remove(t)
                t.withdrawn = why
                events.append(self._event(t, ReserveStatus.WITHDRAWN, reason=why))
            held = self.table.held_by(robot)
            if held:
                events.append(ReservationEvent(robot=robot, ticket=0, status=ReserveStatus.GRANTED, at=self.clock(),
                                               resources=tuple(held), released=True, reason=f"released: {why}"))
            return events + self._grants(self.table.release(robot, held) if held else [])

    # ------------------------------------------------------------------ internals
    def _expire(self) -> list[ReservationEvent]:
        events = []
        for t in self.table.expire():
            self._tickets.pop(t.robot, None)
            self.stats.timed_out += 1
            events.append(self._event(t, ReserveStatus.TIMED_OUT, reason=t.withdrawn))
        return events + self._sweep()

    def _sweep(self) -> list[ReservationEvent]:
        """Tickets the table granted on its own (when an expiry freed the queue)."""
        return self._grants([t for t in list(self._tickets.values()) if t.granted_at is not None])

    def _grants(self, tickets: Iterable[Ticket]) -> list[ReservationEvent]:
        out = []
        for t in tickets:
            self._tickets.pop(t.robot, None)
            self._granted(t)
            out.append(self._event(t, ReserveStatus.GRANTED))
        return out

    def _granted(self, t: Ticket) -> None:
        self.stats.granted += 1
        waited = (t.granted_at or t.asked) - t.asked
        for r in t.resources:
            self.stats.waited.setdefault(r, []).append(waited)

    def _holders(self, resources: Iterable[str]) -> tuple[Holder, ...]:
        return tuple(Holder(resource=r, robot=h.robot, since=h.since, until=h.until) for r in sorted(resources)
                     if (h := self.table.holds.get(r)) is not None)

    def _ahead(self, t: Ticket) -> int:
        return sum(1 for w in self.table.waiting if w.rank < t.rank and w.resources & t.resources)

    def _event(self, t: Ticket, status: ReserveStatus, reason: str = "") -> ReservationEvent:
        now = self.clock()
        why = reason or t.reason
        if status is ReserveStatus.WAITING and (not why or why == "free"):
            self.stats.unexplained += 1
        ev = ReservationEvent(robot=t.robot, ticket=t.number, status=status, at=now, resources=tuple(sorted(t.resources)),
                              reason=why, waited=round(now - t.asked, 3),
                              holders=self._holders(t.resources) if status is not ReserveStatus.GRANTED else (),
                              ahead=self._ahead(t) if status is ReserveStatus.WAITING else 0)
        if status is not ReserveStatus.WAITING:
            self._ended[t.number] = ev
            if len(self._ended) > 4096:  # keep the recent ones: a poll comes within seconds
                del self._ended[min(self._ended)]
        return ev

    def _reply(self, robot: str, status: ReserveStatus, resources: list[str], ticket: int, asked: float,
               granted: float | None, reason: str) -> ReserveReply:
        wait = 0.0
        ahead = 0
        t = self._tickets.get(robot)
        if status is ReserveStatus.WAITING and t is not None:
            now = self.clock()
            before = [w for w in self.table.waiting if w.rank < t.rank and w.resources & t.resources]
            ahead = len(before)
            held = [h.until for r in resources if (h := self.table.holds.get(r)) is not None]
            wait = max(0.0, max(held, default=now) - now) + sum(w.expected for w in before)
        return ReserveReply(robot=robot, status=status, resources=tuple(resources), ticket=ticket, asked_at=asked,
                            granted_at=granted, reason=reason, holders=self._holders(resources), ahead=ahead,
                            expected_wait=round(wait, 3))


def planning_with_waits(plan: Callable[[PlanRequest], PlanReply], sharing: ResourceService) -> CheckedPlanner:
    """The dispatcher's planner: each request asks with the expected wait of every busy shared place
    (`ResourceService.waits`, unless the request brings its own), so the plan may take a free car
    instead of a busy one; the reply's duration then adds the expected waits of the stretches the
    chosen plan reserves (the reservation table's view of that plan, what a task's cost needs).

    The plan holds while the places that matter to it are as when it was asked for: those its route
    reserves are held and queued for as they were (its cost has their waits), and none of the busy
    places it was weighed with and did not take came free sooner than expected (the route it avoided
    may be the better one now; a wait shrinking only by the time passed changes nothing, within the
    second the waits are rounded to). A place that became busy off its route only makes the routes
    it did not take dearer."""

    def planned(req: PlanRequest) -> Planned:
        if not sharing.shared:
            return Planned(plan(req))
        t0 = sharing.clock()
        waits, marks = sharing.snapshot()
        rep = plan(req if req.waits else dataclasses.replace(req, waits=waits))
        if rep.status is PlanStatus.ERROR or not rep.behaviors:
            return Planned(rep)
        route = chains(rep, sharing.shared)
        taken = {p for _i, c in route for p in c}
        avoided = {} if req.waits else {p: w for p, w in waits if p not in taken}
        wait = sum(sharing.expected_wait(c)[0] for _i, c in route)
        out = dataclasses.replace(rep, duration=round(rep.duration + wait, 3)) if wait > 0 else rep

        def holds() -> bool:
            if not sharing.unchanged(marks, taken):
                return False
            if not avoided:
                return True
            passed = sharing.clock() - t0
            now = sharing.wait_of(avoided)
            return all(now[p] >= w - passed - 1.0 for p, w in avoided.items())

        return Planned(out, holds=holds)

    return planned
