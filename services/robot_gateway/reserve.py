"""The executive's side of the shared places: reserve a stretch before entering it, give it back after.

A plan is cut into stretches between stops in free space (`services.domain.shared.segments`);
before the first behavior of a stretch the robot asks for all of its shared places at once and
waits where it stands (a leaf place, never inside a shared one); after the last behavior it gives
them back. Every wait is a `waiting` TaskEvent with the reservation service's explanation (who
holds what since when, how many are ahead), every grant `reserved`, every release `released`.

`Reservations` is injected: the gateway's bus client (`reservation_client.py`) or an in-process
service in tests. With none (`None`), or when no reservation service answers, the robot goes on
without reservations, as a robot alone on a site does; the bus client logs that once.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from schemas.fleet import ReserveStatus
from schemas.messages import BehaviorPlan
from schemas.robot import EventStatus, TaskEventKind
from services.domain.shared import Segment, segments

__all__ = ["Grant", "Reservations", "Keeper", "WaitNote"]


@dataclass(frozen=True)
class Grant:
    """How an ask ended: GRANTED, TIMED_OUT or WITHDRAWN; None: no reservation service answered."""

    status: ReserveStatus | None
    resources: tuple[str, ...] = ()
    waited: float = 0.0  # seconds on the service's clock between the ask and the grant
    reason: str = ""
    expected_wait: float = 0.0  # TIMED_OUT: the service's last estimate of the wait still ahead (0: none)
    busy: tuple[str, ...] = ()  # TIMED_OUT: the resources held by others, that wait is for (): all of them)


@dataclass(frozen=True)
class WaitNote:
    """A wait, as the service explains it (who holds what since when, how many ahead)."""

    resources: tuple[str, ...]
    reason: str
    ahead: int = 0
    expected_wait: float = 0.0


class Reservations(Protocol):
    def shared(self) -> Collection[str]:
        """The site's shared places (empty: no reservation service, nothing to reserve)."""
        ...

    def acquire(self, robot: str, resources: Sequence[str], *, expected: float, timeout: float, task_id: str,
                on_wait: Callable[[WaitNote], None], cancelled: threading.Event) -> Grant: ...

    def release(self, robot: str, resources: Sequence[str] = ()) -> None: ...


Emit = Callable[..., None]  # (kind, status, reason=, subject=, behavior_index=) -> puts a TaskEvent


@dataclass
class Keeper:
    """One task's reservations, stretch by stretch of the plan being run."""

    reservations: Reservations | None
    robot: str
    task_id: str
    emit: Emit
    idle: Callable[[float], None]  # let the robot's simulated time pass by a wait
    cancelled: threading.Event
    timeout: float = 600.0
    held: tuple[str, ...] = ()
    _first: dict[int, Segment] = field(default_factory=dict)
    _last: dict[int, Segment] = field(default_factory=dict)

    def plan(self, plan: Sequence[BehaviorPlan]) -> None:
        shared = self.reservations.shared() if self.reservations is not None else ()
        segs = segments([bp.behavior for bp in plan], shared) if shared else []
        self._first = {s.first: s for s in segs}
        self._last = {s.last: s for s in segs}
        self._durations = [bp.duration for bp in plan]

    def before(self, i: int) -> Grant | None:
        """Reserve the stretch that starts at behavior i (None: nothing to reserve there)."""
        seg = self._first.get(i)
        if seg is None or self.reservations is None:
            return None
        names = tuple(sorted(seg.resources))
        expected = sum(self._durations[seg.first:seg.last + 1]) + 30.0

        def on_wait(note: WaitNote) -> None:
            self.emit(TaskEventKind.WAITING, None, behavior_index=i, subject=", ".join(note.resources),
                      reason=f"waiting in free space for {', '.join(note.resources)}: {note.reason}"
                             f" ({note.ahead} ahead, about {note.expected_wait:.0f} s)")

        g = self.reservations.acquire(self.robot, names, expected=expected, timeout=self.timeout,
                                      task_id=self.task_id, on_wait=on_wait, cancelled=self.cancelled)
        if g.status is ReserveStatus.GRANTED:
            self.held = g.resources
            if g.waited > 0:
                self.idle(g.waited)
            self.emit(TaskEventKind.RESERVED, EventStatus.GRANTED, behavior_index=i,
                      subject=", ".join(g.resources), reason=f"granted after {g.waited:.1f} s" if g.waited else
                      "granted at once")
        elif g.status is None:
            self.emit(TaskEventKind.RESERVED, EventStatus.UNRESERVED, behavior_index=i, subject=", ".join(names),
                      reason=g.reason or "no reservation service answers: going on without a reservation")
        else:
            self.emit(TaskEventKind.WAITING, EventStatus.TIMED_OUT, behavior_index=i, subject=", ".join(names),
                      reason=g.reason)
        return g

    def after(self, i: int) -> None:
        """Behavior i is done: give back the stretch that ends with it."""
        if i in self._last and self.held:
            self.release()

    def release(self) -> None:
        if self.reservations is None or not self.held:
            return
        names, self.held = self.held, ()
        self.reservations.release(self.robot, names)
        self.emit(TaskEventKind.RELEASED, None, subject=", ".join(names), reason="left them")
