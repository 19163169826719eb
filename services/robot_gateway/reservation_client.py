"""The gateway's client of the reservation service (`<ns>/fleet/reserve`, `release`, `resources`).

Asks, then waits for the grant on `<ns>/fleet/reservations/<robot>` (tosm.ReservationEvent),
asking again for its ticket every `poll` wall seconds in case an event was lost: the service
answers a repeated ask with the ticket's place in the queue (a new explanation when it changed),
never a second ticket. When no reservation service answers, the robots move without
reservations, as a robot alone does; that is logged when it starts and when it ends.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable, Collection, Sequence
from typing import Any

from schemas import Keys, TosmError, decode
from schemas.errors import ErrorCode
from schemas.fleet import (
    ReleaseReply,
    ReleaseRequest,
    ReservationEvent,
    ReserveReply,
    ReserveRequest,
    ReserveStatus,
    ResourcesReply,
    fleet_key,
)
from services.common.client import request, request_bytes
from services.common.logs import get_logger, kv

from .reserve import Grant, WaitNote

__all__ = ["ReservationClient"]

log = get_logger("robot_gateway")


class ReservationClient:
    def __init__(self, session: Any, keys: Keys, *, timeout: float = 10.0, poll: float = 1.0) -> None:
        self.session, self.keys, self.timeout, self.poll = session, keys, timeout, poll
        self._cond = threading.Condition()
        self._events: dict[tuple[str, int], ReservationEvent] = {}  # (robot, ticket) -> its last event
        self._alone: bool | None = None  # True: no service answered last time (logged on each change)
        ns = keys.namespace
        self.sub = session.declare_subscriber(fleet_key(ns, "reservations/*"), self._on_event)

    def undeclare(self) -> None:
        self.sub.undeclare()

    def _on_event(self, sample: Any) -> None:
        try:
            e = decode(bytes(sample.payload.to_bytes()), ReservationEvent)
        except TosmError:
            return
        if e.ticket == 0:
            return
        with self._cond:
            self._events[(e.robot, e.ticket)] = e
            self._cond.notify_all()

    def _service(self, up: bool, why: str = "") -> None:
        if self._alone is not (not up):
            if up:
                log.info("reservation service found: robots reserve shared places before entering")
            else:
                log.warning("no reservation service on the bus: robots move without reservations",
                            extra=kv(key=fleet_key(self.keys.namespace, "reserve"), error=why))
        self._alone = not up

    def shared(self) -> Collection[str]:
        try:
            body, _enc = request_bytes(self.session, fleet_key(self.keys.namespace, "resources"), b"", "",
                                       self.timeout)
        except TosmError as exc:
            if exc.code not in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT):
                raise
            self._service(False, exc.message)
            return ()
        self._service(True)
        return {r.name for r in decode(body, ResourcesReply).resources}

    def _ask(self, req: ReserveRequest) -> ReserveReply | None:
        try:
            rep = request(self.session, fleet_key(self.keys.namespace, "reserve"), req, ReserveReply, self.timeout)
        except TosmError as exc:
            if exc.code not in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT):
                raise
            self._service(False, exc.message)
            return None
        self._service(True)
        return rep

    def acquire(self, robot: str, resources: Sequence[str], *, expected: float, timeout: float, task_id: str,
                on_wait: Callable[[WaitNote], None], cancelled: threading.Event) -> Grant:
        names = tuple(resources)
        req = ReserveRequest(robot=robot, resources=names, expected=expected, timeout=timeout, task_id=task_id)
        rep = self._ask(req)
        if rep is None:
            return Grant(status=None, resources=names, reason="no reservation service answers "
                                                              f"{fleet_key(self.keys.namespace, 'reserve')}")
        said, ahead = "", 0.0  # the last explanation, and the last estimate of the wait still ahead
        busy: tuple[str, ...] = ()  # the resources others held then
        while rep.status is ReserveStatus.WAITING:
            ahead, busy = rep.expected_wait, tuple(sorted({h.resource for h in rep.holders}))
            if rep.reason != said:
                said = rep.reason
                on_wait(WaitNote(resources=rep.resources, reason=rep.reason, ahead=rep.ahead,
                                 expected_wait=rep.expected_wait))
            key = (robot, rep.ticket)
            with self._cond:
                self._cond.wait_for(functools.partial(self._over, key, cancelled), self.poll)
                ev = self._events.get(key)
            if cancelled.is_set():
                self.release(robot, names)
                return Grant(status=ReserveStatus.WITHDRAWN, resources=rep.resources, reason="the task was cancelled")
            if ev is not None and ev.status is not ReserveStatus.WAITING:
                return self._ended(ev, rep, ahead, busy)
            again = self._ask(ReserveRequest(robot=robot, resources=names, expected=expected, timeout=timeout,
                                             task_id=task_id, ticket=rep.ticket))
            if again is None:  # the service went away while the robot waited: it goes on alone
                return Grant(status=None, resources=names, reason="the reservation service left while waiting")
            rep = again
        if rep.status is ReserveStatus.GRANTED:
            waited = (rep.granted_at or rep.asked_at) - rep.asked_at
            return Grant(status=rep.status, resources=rep.resources, waited=round(waited, 3), reason=rep.reason)
        out = rep.status is ReserveStatus.TIMED_OUT
        return Grant(status=rep.status, resources=rep.resources or names, reason=rep.reason,
                     expected_wait=ahead if out else 0.0, busy=busy if out else ())

    def _over(self, key: tuple[str, int], cancelled: threading.Event) -> bool:
        e = self._events.get(key)
        return cancelled.is_set() or (e is not None and e.status is not ReserveStatus.WAITING)

    def _ended(self, ev: ReservationEvent, rep: ReserveReply, ahead: float, busy: tuple[str, ...]) -> Grant:
        with self._cond:
            self._events.pop((ev.robot, ev.ticket), None)
        out = ev.status is ReserveStatus.TIMED_OUT
        return Grant(status=ev.status, resources=ev.resources or rep.resources, waited=ev.waited, reason=ev.reason,
                     expected_wait=ahead if out else 0.0,
                     busy=(tuple(sorted({h.resource for h in ev.holders})) or busy) if out else ())

    def release(self, robot: str, resources: Sequence[str] = ()) -> None:
        try:
            request(self.session, fleet_key(self.keys.namespace, "release"),
                    ReleaseRequest(robot=robot, resources=tuple(resources)), ReleaseReply, self.timeout)
        except TosmError as exc:
            if exc.code not in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT):
                raise
            self._service(False, exc.message)
