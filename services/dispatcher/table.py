"""The dispatcher's task table: one entry per task, its state history, and the events it puts.

Idempotent submission: a client id maps to one task; the same id with the same task returns that
task, with a different task it is refused (a client bug, not a retry). `Entry.stored()` is what a
durable store keeps of a task (`tosm.StoredFleetTask`), `TaskTable.load` takes it back.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from schemas.errors import ErrorCode, TosmError
from schemas.fleet import (
    FleetEvent,
    FleetTask,
    FleetTaskState,
    StateChange,
    StoredFleetTask,
    SubmitReply,
    SubmitRequest,
)

__all__ = ["Entry", "TaskTable", "TERMINAL", "Effects"]

TERMINAL = frozenset({FleetTaskState.SUCCEEDED, FleetTaskState.FAILED, FleetTaskState.CANCELLED})


@dataclass
class Effects:
    """What the adapter must do after a core call: put events, start tasks on robots, cancel them."""

    events: list[FleetEvent] = field(default_factory=list)
    starts: list[tuple[str, str]] = field(default_factory=list)  # (robot, task_id): send its PlanRequest
    cancels: list[tuple[str, str]] = field(default_factory=list)  # (robot, task_id)

    def extend(self, other: Effects) -> Effects:
        self.events += other.events
        self.starts += other.starts
        self.cancels += other.cancels
        return self


@dataclass
class Entry:
    task_id: str
    request: SubmitRequest
    state: FleetTaskState
    submitted_at: float
    robot: str = ""
    updated_at: float = 0.0
    estimate_start: float | None = None
    estimate_finish: float | None = None
    from_place: str = ""
    end_place: str = ""
    reason: str = ""
    attempts: int = 0
    excluded: set[str] = field(default_factory=set)  # robots that failed or refused it
    history: list[StateChange] = field(default_factory=list)
    reply: SubmitReply | None = None
    seq: int = 0
    cancelling: bool = False

    number: int = 0  # order of submission

    def record(self) -> FleetTask:
        return FleetTask(task_id=self.task_id, request=self.request, state=self.state, robot=self.robot,
                         submitted_at=self.submitted_at, updated_at=self.updated_at,
                         estimate_start=self.estimate_start, estimate_finish=self.estimate_finish,
                         reason=self.reason, attempts=self.attempts, history=tuple(self.history))

    def mark(self) -> tuple[object, ...]:
        """What `stored()` holds, cheaply: equal marks, equal stored records (the history and the
        excluded robots only grow; the request never changes)."""
        return (self.state, self.robot, self.updated_at, self.estimate_start, self.estimate_finish, self.from_place,
                self.end_place, self.reason, self.attempts, len(self.excluded), len(self.history), self.reply,
                self.seq, self.cancelling)

    def stored(self) -> StoredFleetTask:
        return StoredFleetTask(number=self.number, task=self.record(), reply=self.reply,
                               excluded=tuple(sorted(self.excluded)), from_place=self.from_place,
                               end_place=self.end_place, seq=self.seq, cancelling=self.cancelling)

    @staticmethod
    def from_stored(s: StoredFleetTask) -> Entry:
        t = s.task
        return Entry(task_id=t.task_id, request=t.request, state=t.state, submitted_at=t.submitted_at, robot=t.robot,
                     updated_at=t.updated_at, estimate_start=t.estimate_start, estimate_finish=t.estimate_finish,
                     from_place=s.from_place, end_place=s.end_place, reason=t.reason, attempts=t.attempts,
                     excluded=set(s.excluded), history=list(t.history), reply=s.reply, seq=s.seq,
                     cancelling=s.cancelling, number=s.number)


class TaskTable:
    def __init__(self, prefix: str = "t") -> None:
        self.prefix = prefix
        self.entries: dict[str, Entry] = {}
        self._by_client: dict[str, str] = {}
        self._count = 0

    def known(self, request: SubmitRequest) -> Entry | None:
        """The task a client id already names (None: a new task). Same id, other task: refused."""
        if not request.id:
            return None
        tid = self._by_client.get(request.id)
        if tid is None:
            return None
        entry = self.entries[tid]
        if entry.request != request:
            raise TosmError(f"id {request.id!r} names task {tid}, a different task; use a new id for a new task",
                            ErrorCode.BAD_REQUEST)
        return entry

    def add(self, request: SubmitRequest, now: float) -> Entry:
        return self.insert(self.draft(request, now))

    def draft(self, request: SubmitRequest, now: float) -> Entry:
        """The entry the next task would be, not in the table yet (`insert` it, under the same lock
        hold: the id is the next one)."""
        n = self._count + 1
        return Entry(task_id=f"{self.prefix}-{n}", request=request, state=FleetTaskState.QUEUED,
                     submitted_at=now, updated_at=now, number=n)

    def insert(self, entry: Entry) -> Entry:
        if self.entries.get(entry.task_id) is entry:
            return entry
        if entry.number != self._count + 1 or entry.task_id in self.entries:
            raise TosmError(f"draft {entry.task_id} is out of date (the table is at {self.prefix}-{self._count})",
                            ErrorCode.INTERNAL)
        self._count = entry.number
        self.entries[entry.task_id] = entry
        if entry.request.id:
            self._by_client[entry.request.id] = entry.task_id
        return entry

    def load(self, stored: Iterable[StoredFleetTask]) -> list[Entry]:
        """The tasks of a previous run, in the order they were submitted (new ids continue after them)."""
        out = [Entry.from_stored(s) for s in sorted(stored, key=lambda s: s.number)]
        for e in out:
            self.entries[e.task_id] = e
            if e.request.id:
                self._by_client[e.request.id] = e.task_id
            self._count = max(self._count, e.number)
        return out

    def get(self, task_id: str) -> Entry:
        entry = self.entries.get(task_id)
        if entry is None:
            raise TosmError(f"no fleet task {task_id!r} (see {self.prefix}-<n> ids in submit replies)",
                            ErrorCode.NOT_FOUND)
        return entry

    def move(self, entry: Entry, state: FleetTaskState, now: float, *, robot: str | None = None,
             reason: str = "", previous: str = "") -> FleetEvent:
        """Change a task's state (or re-announce it with new estimates) and return its event."""
        if robot is not None:
            entry.robot = robot
        entry.state = state
        entry.updated_at = now
        entry.reason = reason
        last = entry.history[-1] if entry.history else None
        if last is None or (last.state, last.robot, last.reason) != (state, entry.robot, reason):
            entry.history.append(StateChange(state=state, at=now, robot=entry.robot, reason=reason))
        entry.seq += 1
        return FleetEvent(task_id=entry.task_id, seq=entry.seq, state=state, at=now, robot=entry.robot,
                          previous_robot=previous, reason=reason, estimate_start=entry.estimate_start,
                          estimate_finish=entry.estimate_finish, final=state in TERMINAL)

    def select(self, task_ids: Iterable[str] = (), states: Iterable[FleetTaskState] = (),
               robot: str = "") -> list[Entry]:
        ids, sts = set(task_ids), set(states)
        return [e for e in self.entries.values()
                if (not ids or e.task_id in ids) and (not sts or e.state in sts) and (not robot or e.robot == robot)]
