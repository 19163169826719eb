"""Our door and elevator actions as Open-RMF door and lift requests (pure decisions).

An RMF door adapter opens a door on a DoorRequest (MODE_OPEN) and reports DoorState; a lift
adapter takes LiftRequests for a session (AGV mode: doors held open whenever the cabin stops)
and reports LiftState. The mapping:

| action | request | done when |
|---|---|---|
| `check_door d` | DoorRequest(d, OPEN) | DoorState(d) is OPEN |
| (the next move ends) | DoorRequest(d, CLOSED) | (released, not waited for) |
| `wait_until_opened ev`, `call_elevator ev`, `push_button ev` | LiftRequest(ev, AGV, here's level, OPEN) | LiftState(ev): our session, at that level, doors open |
| `select_floor ev f`, `push_button ev f` | LiftRequest(ev, AGV, level of f, OPEN) | (sent) |
| `wait_until_arrived ev f` | (none) | LiftState(ev): our session, at f's level, doors open, stopped |
| (`leave_elevator` ends) | LiftRequest(ev, END_SESSION) | (released) |
"""

from __future__ import annotations

import dataclasses

from .config import RmfConfig
from .msgs import DoorStateMsg, LiftStateMsg

__all__ = ["DoorMode", "LiftRequestType", "LiftDoor", "LiftMotion", "DoorGoal", "LiftGoal", "door_open", "lift_ready",
           "DOOR_ACTIONS", "LIFT_CALLS", "LIFT_ACTIONS"]


class DoorMode:
    CLOSED, MOVING, OPEN, OFFLINE, UNKNOWN = 0, 1, 2, 3, 4


class LiftRequestType:
    END_SESSION, AGV_MODE, HUMAN_MODE = 0, 1, 2


class LiftDoor:
    CLOSED, MOVING, OPEN = 0, 1, 2


class LiftMotion:
    STOPPED, UP, DOWN, UNKNOWN = 0, 1, 2, 3


DOOR_ACTIONS = frozenset({"check_door"})
LIFT_CALLS = frozenset({"wait_until_opened", "call_elevator"})
LIFT_ACTIONS = LIFT_CALLS | {"select_floor", "wait_until_arrived", "push_button"}


@dataclasses.dataclass(frozen=True, kw_only=True)
class DoorGoal:
    door: str  # RMF's name


@dataclasses.dataclass(frozen=True, kw_only=True)
class LiftGoal:
    lift: str  # RMF's name
    level: str  # RMF level name
    send: bool  # send a request (else only wait)
    stopped: bool  # wait until the cabin has stopped there too


def door_open(state: DoorStateMsg | None) -> bool:
    return state is not None and state.mode == DoorMode.OPEN


def lift_ready(state: LiftStateMsg | None, goal: LiftGoal, session: str) -> bool:
    """The lift holds our session at the goal's level with its doors open (and stopped, if asked)."""
    return (state is not None and state.session_id == session and state.current_floor == goal.level
            and state.door_state == LiftDoor.OPEN and (not goal.stopped or state.motion_state == LiftMotion.STOPPED))


def lift_goal(rmf: RmfConfig, action: str, args: tuple[str, ...], here_floor: int | None) -> LiftGoal:
    """What an elevator action asks of the lift: its own floor for a call, the argument's for a ride."""
    lift = rmf.lift(args[0])
    if action in ("select_floor", "wait_until_arrived") or (action == "push_button" and len(args) > 1):
        return LiftGoal(lift=lift, level=rmf.level(args[1]), send=action != "wait_until_arrived",
                        stopped=action == "wait_until_arrived")
    return LiftGoal(lift=lift, level=rmf.level(here_floor), send=True, stopped=False)
