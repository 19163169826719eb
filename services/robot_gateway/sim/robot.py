"""The simulated robot: a `Driver` that executes the action planner's commands in simulated time.

Motion follows the robot's kinematics (`kinematics.py`) between place centroids of the map, at
the action's `max_speed` (capped by the robot's velocity). Every `tick` simulated seconds the
robot senses: a blocked place within `sense_range` of its way stops it (BLOCKED); a cancel stops
it (CANCELLED). Doors are sensed by `check_door`; wireless elevator calls can go unanswered
(the world's communication state, plus a seeded per-call loss). Nothing here reads a wall clock:
`pace(dt)` is the only link to real time (the adapter sleeps dt / speed-up; tests pass nothing).

Places that take one robot at a time are claimed in the world as the robot starts moving into
them and given back when it arrives somewhere else: a move into one that another robot is in
fails (OCCUPIED), unless the world only counts such violations (`World.exclusive`).
"""

from __future__ import annotations

import random
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from schemas.messages import ActionStep, ChangeKind, DoorState, MapChange
from schemas.robot import ActionResult, ActionStatus, FailureReason, RobotState
from schemas.sensors import Pose
from services.domain.geometry import distance_to_polygon

from ..driver import Progress
from ..errors import DriverError, UnknownAction
from .kinematics import Kinematics, Segment, duration_of, plan_motion, plan_spin, pose_at
from .world import PlaceGeo, World

__all__ = ["SimConfig", "SimRobot", "DURATIONS"]

# Fixed durations of the actions that do not move the robot (simulated seconds).
DURATIONS = {"get_stuff": 10.0, "give_stuff": 10.0, "detect_people": 45.0, "look": 2.0, "check_door": 1.0,
             "wait_until_opened": 3.0, "press": 3.0, "radio": 2.0, "radio_retry": 5.0, "doors": 4.0}
FLOOR_SPEED = 1.0  # m/s of an elevator car


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    tick: float = 1.0  # simulated seconds between senses and progress reports
    sense_range: float = 2.0  # metres ahead at which a blocked place is seen
    elevator_loss: float = 0.0  # probability that one wireless elevator call is lost
    call_attempts: int = 3
    action_timeout: float = 1800.0  # simulated seconds one action may take
    pace: Callable[[float], None] | None = None  # called with each simulated step (real-time pacing)


class _Stop(Exception):
    def __init__(self, reason: FailureReason, subject: str, message: str) -> None:
        super().__init__(message)
        self.reason, self.subject, self.message = reason, subject, message


class SimRobot:
    name = "sim"

    def __init__(self, robot: str, kin: Kinematics, world: World, *, place: str, rng: random.Random,
                 config: SimConfig = SimConfig()) -> None:
        self.robot = robot
        self.kin = kin
        self.world = world
        self.rng = rng
        self.cfg = config
        self._cancel = threading.Event()
        self._lock = threading.Lock()
        self.t = 0.0
        self.elevator: str | None = None
        self._busy = False
        self._claimed: set[str] = set()  # shared places this robot is in (or entering)
        why = self._place_at(place)
        if why:
            raise DriverError(why)

    # ------------------------------------------------------------------ protocol
    def cancel(self) -> None:
        self._cancel.set()

    def clear_cancel(self) -> None:
        self._cancel.clear()

    def state(self) -> RobotState:
        with self._lock:
            x, y, z, yaw = self._pose
            place = self._place
        p = self.world.site.places.get(place)
        return RobotState(robot=self.robot, x=round(x, 4), y=round(y, 4), z=round(z, 4), yaw=round(yaw, 6),
                          place=place, floor=p.floor if p else None, sim_time=round(self.t, 4), driver=self.name)

    @property
    def busy(self) -> bool:
        return self._busy

    def place_robot(self, place: str) -> str:
        if self._busy:
            return f"{self.robot} is executing a task; it can be placed only when idle"
        if place not in self.world.site.places:
            return f"{place} is not a leaf place of the simulated map"
        return self._place_at(place)

    def idle(self, seconds: float) -> None:
        """Let simulated time pass where the robot stands (a wait its executive measured elsewhere,
        e.g. for a reservation); not paced, as the wait already took its real time."""
        if seconds > 0:
            self.t += seconds

    def execute(self, action: ActionStep, on_progress: Progress | None = None) -> ActionResult:
        fn = _ACTIONS.get(action.name)
        if fn is None:
            raise UnknownAction(f"the simulator does not know the action {action.name!r} "
                                f"(known: {', '.join(sorted(_ACTIONS))})")
        t0 = self.t
        self._busy = True
        self._progress = on_progress
        try:
            obs: tuple[MapChange, ...] = fn(self, action) or ()  # type: ignore[assignment]
        except _Stop as stop:
            self._settle()
            self._keep_only(self._place, *((self.elevator,) if self.elevator else ()))
            return ActionResult(action=action.name, args=action.args, status=ActionStatus.FAILED, reason=stop.reason,
                                subject=stop.subject, message=stop.message, started=round(t0, 4),
                                ended=round(self.t, 4), place=self._place, observations=getattr(stop, "obs", ()))
        finally:
            self._busy = False
            self._progress = None
        return ActionResult(action=action.name, args=action.args, started=round(t0, 4), ended=round(self.t, 4),
                            place=self._place, observations=tuple(obs))

    # ------------------------------------------------------------------ mechanics
    def _place_at(self, place: str) -> str:
        p = self.world.site.place(place)
        why = self.world.enter(self.robot, place, self.t)
        if why:
            return why
        with self._lock:
            self._pose = (p.x, p.y, p.z, getattr(self, "_pose", (0, 0, 0, 0.0))[3])
            self._place = place
        self._claimed.add(place)
        self._keep_only(place)
        return ""

    def _claim(self, place: str) -> None:
        """About to move into `place`: take it, or stop (OCCUPIED) when another robot is in it."""
        if place in self._claimed:
            return
        why = self.world.enter(self.robot, place, self.t)
        if why:
            raise _Stop(FailureReason.OCCUPIED, place, why)
        if place in self.world.site.shared:
            self._claimed.add(place)

    def _keep_only(self, *places: str) -> None:
        """Arrived: give back the shared places the robot has left."""
        for p in list(self._claimed):
            if p not in places:
                self.world.leave(self.robot, p)
                self._claimed.discard(p)

    def _set(self, pose: Pose, place: str | None = None) -> None:
        with self._lock:
            self._pose = (pose.x, pose.y, self._pose[2], pose.yaw)
            if place is not None:
                self._place = place

    def _settle(self) -> None:
        """After a stop: which leaf place the robot stands in."""
        x, y, z, _ = self._pose
        self._place = self.world.site.leaf_at(x, y, z, hint=self._place) or self._place

    def _tick(self, dt: float) -> None:
        self.t += dt
        if self.cfg.pace is not None and dt > 0:
            self.cfg.pace(dt)
        if self._cancel.is_set():
            raise _Stop(FailureReason.CANCELLED, "", f"{self.robot} was cancelled at t={self.t:.1f} s")
        if self._progress is not None:
            self._progress(self.state())

    def _wait(self, seconds: float) -> None:
        left = seconds
        while left > 1e-9:
            dt = min(self.cfg.tick, left)
            self._tick(dt)
            left -= dt
        if seconds <= 0 and self._cancel.is_set():
            raise _Stop(FailureReason.CANCELLED, "", f"{self.robot} was cancelled")

    def _drive(self, segments: Sequence[Segment], dest: PlaceGeo | None, target: str) -> None:
        if self._cancel.is_set():
            raise _Stop(FailureReason.CANCELLED, "", f"{self.robot} was cancelled before moving to {target}")
        total = duration_of(segments)
        done = 0.0
        while True:
            pose = pose_at(segments, done) if segments else Pose(x=self._pose[0], y=self._pose[1], yaw=self._pose[3])
            self._set(pose)
            if dest is not None and self.world.blocked(dest.name, self.t) and \
                    distance_to_polygon(dest.boundary, pose.x, pose.y) <= self.cfg.sense_range:
                raise _Stop(FailureReason.BLOCKED, dest.name,
                            f"{dest.name} is blocked: {self.robot} saw it at t={self.t:.1f} s and stopped")
            if done >= total - 1e-9:
                return
            if done >= self.cfg.action_timeout:
                raise _Stop(FailureReason.TIMEOUT, target, f"{self.robot} did not reach {target} within "
                                                           f"{self.cfg.action_timeout:.0f} s")
            dt = min(self.cfg.tick, total - done)
            done += dt
            self._tick(dt)

    def _move(self, dest: PlaceGeo, speed: float | None, *, keep: tuple[str, ...] = ()) -> None:
        if dest.name != self._place:
            self._claim(dest.name)
        x, y, _z, yaw = self._pose
        self._drive(plan_motion(self.kin, Pose(x=x, y=y, yaw=yaw), dest.x, dest.y, speed), dest, dest.name)
        with self._lock:
            self._pose = (dest.x, dest.y, dest.z, self._pose[3])
            self._place = dest.name
        self._keep_only(dest.name, *keep)

    def _radio(self, ev: str, what: str) -> None:
        for attempt in range(self.cfg.call_attempts):
            self._wait(DURATIONS["radio"])
            lost = self.rng.random() < self.cfg.elevator_loss
            if self.world.elevator_comm(ev, self.t) and not lost:
                return
            if attempt + 1 < self.cfg.call_attempts:
                self._wait(DURATIONS["radio_retry"])
        raise _Stop(FailureReason.ELEVATOR_UNREACHABLE, ev, f"{ev} did not answer the wireless {what} "
                                                            f"after {self.cfg.call_attempts} tries")

    def _stop_of(self, ev: str, **kw: object) -> PlaceGeo:
        dw = self.world.site.elevator_stop(ev, **kw)  # type: ignore[arg-type]
        if dw is None:
            raise DriverError(f"the map has no doorway of {ev} {kw}")
        return dw

    # ------------------------------------------------------------------ actions
    def a_move_to(self, a: ActionStep) -> None:
        self._move(self.world.site.place(_arg(a, 0)), a.max_speed)

    def a_check_door(self, a: ActionStep) -> tuple[MapChange, ...]:
        door = _arg(a, 0)
        if door not in self.world.site.doors:
            raise DriverError(f"{door} is not a door of the simulated map")
        self._wait(DURATIONS["check_door"])
        state = self.world.door_state(door, self.t)
        obs = (MapChange(kind=ChangeKind.DOOR_STATE, subject=door, state=DoorState(state),
                         confidence=0.9 if a.sensor == "ultrasonic" else 0.95),)
        if state == "closed":
            stop = _Stop(FailureReason.DOOR_CLOSED, door, f"{door} is closed (seen by {a.sensor or 'depth'} "
                                                          f"at t={self.t:.1f} s, {self.world.hour(self.t):.2f} h)")
            stop.obs = obs  # type: ignore[attr-defined]
            raise stop
        return obs

    def a_find_elevator(self, a: ActionStep) -> None:
        self._move(self._stop_of(_arg(a, 0), z=self._pose[2]), a.max_speed)

    def a_wait_until_opened(self, a: ActionStep) -> None:
        self._wait(DURATIONS["wait_until_opened"])

    def a_call_elevator(self, a: ActionStep) -> None:
        self._radio(_arg(a, 0), "call")
        self._wait(self.rng.uniform(5.0, 20.0))  # the car comes

    def a_push_button(self, a: ActionStep) -> None:
        self._wait(DURATIONS["press"])
        if len(a.args) == 1:
            self._wait(self.rng.uniform(5.0, 20.0))

    def a_enter_elevator(self, a: ActionStep) -> None:
        ev = self.world.site.place(_arg(a, 0))
        self._claim(ev.name)
        x, y, _z, yaw = self._pose
        self._drive(plan_motion(self.kin, Pose(x=x, y=y, yaw=yaw), ev.x, ev.y, a.max_speed), None, ev.name)
        self._set(Pose(x=ev.x, y=ev.y, yaw=self._pose[3]), ev.name)
        self.elevator = ev.name
        self._keep_only(ev.name)

    def a_select_floor(self, a: ActionStep) -> None:
        self._radio(_arg(a, 0), "floor selection")

    def a_wait_until_arrived(self, a: ActionStep) -> None:
        ev, floor = _arg(a, 0), _arg(a, 1)
        stop = self._stop_of(ev, floor=int(floor)) if floor.lstrip("-").isdigit() else None
        dz = abs(stop.z - self._pose[2]) if stop is not None else 4.0
        self._wait(DURATIONS["doors"] + dz / FLOOR_SPEED)
        if stop is not None:
            with self._lock:
                self._pose = (self._pose[0], self._pose[1], stop.z, self._pose[3])

    def a_leave_elevator(self, a: ActionStep) -> None:
        to = self.world.site.place(_arg(a, 0))
        ev = self.elevator or self._place
        dw = self._stop_of(ev, towards=to.name)
        with self._lock:
            self._pose = (self._pose[0], self._pose[1], dw.z, self._pose[3])
        self._move(dw, a.max_speed)
        self.elevator = None
        self._move(to, a.max_speed)

    def a_wait(self, a: ActionStep) -> None:
        self._wait(DURATIONS[a.name])

    def a_rotate(self, a: ActionStep) -> None:
        x, y, _z, yaw = self._pose
        self._drive(plan_spin(self.kin, Pose(x=x, y=y, yaw=yaw)), None, _arg(a, 0) if a.args else "")
        self._set(Pose(x=x, y=y, yaw=yaw))


def _arg(a: ActionStep, i: int) -> str:
    if len(a.args) <= i:
        raise DriverError(f"{a.name} needs at least {i + 1} argument(s), got {a.args}")
    return a.args[i]


_ACTIONS: dict[str, Callable[[SimRobot, ActionStep], object]] = {
    "move_to": SimRobot.a_move_to, "check_door": SimRobot.a_check_door, "find_elevator": SimRobot.a_find_elevator,
    "wait_until_opened": SimRobot.a_wait_until_opened, "call_elevator": SimRobot.a_call_elevator,
    "push_button": SimRobot.a_push_button, "enter_elevator": SimRobot.a_enter_elevator,
    "select_floor": SimRobot.a_select_floor, "wait_until_arrived": SimRobot.a_wait_until_arrived,
    "leave_elevator": SimRobot.a_leave_elevator, "rotate": SimRobot.a_rotate,
    **{n: SimRobot.a_wait for n in ("get_stuff", "give_stuff", "detect_people", "look")},
}
