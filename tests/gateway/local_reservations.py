"""The reservation service in-process, as the executive's `Reservations` (tests without a bus)."""

from __future__ import annotations

import threading
from collections.abc import Callable, Collection, Sequence

from schemas.fleet import ReleaseRequest, ReservationEvent, ReserveRequest, ReserveStatus
from services.dispatcher.sharing import ResourceService
from services.robot_gateway.reserve import Grant, WaitNote


class LocalReservations:
    def __init__(self, service: ResourceService) -> None:
        self.svc = service
        self.cond = threading.Condition()
        self.events: list[ReservationEvent] = []

    def put(self, evs: list[ReservationEvent]) -> None:
        with self.cond:
            self.events += evs
            self.cond.notify_all()

    def shared(self) -> Collection[str]:
        return set(self.svc.shared)

    def acquire(self, robot: str, resources: Sequence[str], *, expected: float, timeout: float, task_id: str,
                on_wait: Callable[[WaitNote], None], cancelled: threading.Event) -> Grant:
        rep, evs = self.svc.reserve(ReserveRequest(robot=robot, resources=tuple(resources), expected=expected,
                                                   timeout=timeout, task_id=task_id))
        self.put(evs)
        if rep.status is ReserveStatus.GRANTED:
            return Grant(status=rep.status, resources=rep.resources)
        on_wait(WaitNote(resources=rep.resources, reason=rep.reason, ahead=rep.ahead, expected_wait=rep.expected_wait))

        def ended() -> ReservationEvent | None:
            return next((e for e in self.events if e.robot == robot and e.ticket == rep.ticket
                         and e.status is not ReserveStatus.WAITING), None)

        while True:
            with self.cond:
                self.cond.wait_for(lambda: cancelled.is_set() or ended() is not None, 0.02)
                ev = ended()
            if ev is not None:
                out = ev.status is ReserveStatus.TIMED_OUT
                ahead = self.svc.expected_wait(resources)[0] if out else 0.0
                held = tuple(sorted(h.resource for h in ev.holders)) if out else ()
                return Grant(status=ev.status, resources=ev.resources, waited=ev.waited, reason=ev.reason,
                             expected_wait=ahead, busy=held)
            if cancelled.is_set():
                self.release(robot, resources)
                return Grant(status=ReserveStatus.WITHDRAWN, resources=rep.resources, reason="cancelled")
            self.put(self.svc.expire())

    def release(self, robot: str, resources: Sequence[str] = ()) -> None:
        _rep, evs = self.svc.release(ReleaseRequest(robot=robot, resources=tuple(resources)))
        self.put(evs)
