"""The gateway's `Driver` for a ROS 2 robot: moves become Nav2 NavigateToPose goals, doors and
elevators become Open-RMF requests (rmf.py), Nav2's feedback reaches the executive as robot
states, and a move that ends early (a re-plan, a cancel, a timeout) cancels its goal."""

from __future__ import annotations

import dataclasses
import itertools
import math
import threading
import time
from collections.abc import Callable
from typing import Any

from schemas.robot import ActionResult, ActionStatus, FailureReason, RobotState, WorldAck
from services.common.logs import get_logger, kv

from ..errors import UnknownAction
from . import rmf
from .config import Ros2Config, Ros2Error, Ros2Site, load_site
from .link import GoalHandle, GoalStatus, Ros2Link
from .msgs import StampedPose

__all__ = ["Ros2Robot", "Ros2Fleet", "build_fleet", "PASSIVE_ACTIONS", "MOVES"]

log = get_logger("robot_gateway.ros2")

# Actions with no standard ROS 2 interface: reported done without actuating, and said so.
PASSIVE_ACTIONS = frozenset({"get_stuff", "give_stuff", "rotate", "detect_people", "look"})
MOVES = frozenset({"move_to", "enter_elevator", "leave_elevator", "find_elevator"})


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Spot:
    x: float
    y: float
    z: float
    floor: int | None
    boundary: tuple[tuple[float, float], ...]
    leaf: bool


class Ros2Robot:
    """One ROS 2 robot. A move ends with Nav2's result; it fails with TIMEOUT (and the goal is
    cancelled) after distance / velocity x `slowness` + `slack` seconds."""

    name = "ros2"

    def __init__(self, robot: str, link: Ros2Link, db: Any, *, slowness: float = 3.0, slack: float = 30.0,
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        self.robot, self.link, self.cfg = robot, link, link.cfg
        self.velocity = float(db.velocity or 0.5)
        self.slowness, self.slack, self.monotonic = slowness, slack, monotonic
        self.t0 = monotonic()
        self.spots = {p.name: _Spot(x=p.x, y=p.y, z=p.z or 0.0, floor=p.floor, boundary=p.boundary, leaf=p.is_leaf)
                      for p in db.places if p.x is not None and p.y is not None}
        self.connections = tuple(db.connections)
        self._place = db.located_at or ""
        self._cancel = threading.Event()
        self._goal: GoalHandle | None = None
        self._doors: list[str] = []  # RMF doors we asked open, closed again after the next move
        self._lift: str = ""  # the RMF lift whose session we hold
        self._floor: int | None = self.spots[self._place].floor if self._place in self.spots else None

    # ---------------------------------------------------------------------------- the Driver protocol
    def cancel(self) -> None:
        self._cancel.set()
        with self.link.changed:
            self.link.changed.notify_all()

    def clear_cancel(self) -> None:
        self._cancel.clear()

    def _where(self, pose: StampedPose | None) -> str:
        from services.domain.geometry import contains

        if pose is None:
            return self._place
        here = self.spots.get(self._place)
        if here is not None and here.boundary and contains(here.boundary, pose.x, pose.y):
            return self._place
        for name, s in self.spots.items():  # the leaf place on this floor that holds the pose
            if s.leaf and s.boundary and (self._floor is None or s.floor == self._floor) \
                    and contains(s.boundary, pose.x, pose.y):
                return name
        return self._place

    def _pose(self) -> StampedPose | None:
        """AMCL's pose; Nav2's feedback pose while AMCL is silent during a goal."""
        pose, g = self.link.pose(), self._goal
        if g is not None and g.feedback is not None and (pose is None or self.link.pose_age() > self.cfg.pose_wait):
            return g.feedback.pose
        return pose

    def state(self) -> RobotState:
        pose = self._pose()
        spot = self.spots.get(self._place)
        return RobotState(robot=self.robot, x=pose.x if pose else (spot.x if spot else 0.0),
                          y=pose.y if pose else (spot.y if spot else 0.0), z=spot.z if spot else 0.0,
                          yaw=pose.yaw if pose else 0.0, place=self._where(pose), floor=self._floor,
                          sim_time=round(self.monotonic() - self.t0, 3), driver=self.name)

    def execute(self, action: Any, on_progress: Any = None) -> ActionResult:
        started = round(self.monotonic() - self.t0, 3)

        def result(**kw: Any) -> ActionResult:
            return ActionResult(action=action.name, args=tuple(action.args), started=started,
                                ended=round(self.monotonic() - self.t0, 3), place=self._where(self._pose()), **kw)

        if self._cancel.is_set():
            return result(status=ActionStatus.FAILED, reason=FailureReason.CANCELLED, message="cancelled")
        if action.name in PASSIVE_ACTIONS:
            return result(message=f"{action.name}: not actuated (no standard ROS 2 interface); assumed done")
        if action.name in rmf.DOOR_ACTIONS | rmf.LIFT_ACTIONS:
            if not self.cfg.rmf.enabled:
                return result(message=f"{action.name}: not actuated (rmf.enabled is false); assumed done")
            return result(**(self._door(action) if action.name in rmf.DOOR_ACTIONS else self._lift_action(action)))
        if action.name not in MOVES:
            raise UnknownAction(f"the ROS 2 driver does not know the action {action.name!r}")
        return result(**self._move(action, on_progress))

    # ---------------------------------------------------------------------------- waiting
    def _wait(self, until: Callable[[], bool], deadline: float, tick: Callable[[], None] | None = None) -> str:
        """"done", "cancelled" or "timeout"; wakes on every change of the link. `tick` runs first on
        each wake, so what came with the end (the last feedback) is still passed on."""
        with self.link.changed:
            while True:
                if tick is not None:
                    tick()
                if until():
                    return "done"
                if self._cancel.is_set():
                    return "cancelled"
                left = deadline - self.monotonic()
                if left <= 0:
                    return "timeout"
                self.link.changed.wait(min(left, 1.0))

    def _wait_pose(self) -> tuple[bool, float]:
        """Wait (without end) for a first pose, saying every `pose_wait` s what is missing."""
        t0 = self.monotonic()
        while self.link.pose() is None:
            log.warning("waiting for the robot's pose", extra=kv(
                robot=self.robot, topic=self.link.pose_name, waited_s=round(self.monotonic() - t0, 1),
                hint="no pose yet: is AMCL running and its initial pose set (or the pose topic right)?"))
            if self._wait(lambda: self.link.pose() is not None, self.monotonic() + self.cfg.pose_wait) == "cancelled":
                return False, self.monotonic() - t0
        return True, self.monotonic() - t0

    # ---------------------------------------------------------------------------- moves
    def _target(self, action: Any) -> str | None:
        if action.name in ("move_to", "enter_elevator", "leave_elevator") and action.args:
            return str(action.args[0])
        if action.name == "find_elevator" and action.args:  # the elevator's doorway on this floor
            ev = action.args[0]
            doors = sorted(a if b == ev else b for a, b in self.connections if ev in (a, b))
            return next((d for d in doors if d in self.spots and self.spots[d].floor == self._floor), ev)
        return None

    def _end_goal(self) -> None:
        g, self._goal = self._goal, None
        if g is not None and not g.done:
            self.link.cancel_goal(g)

    def _move(self, action: Any, on_progress: Any) -> dict[str, Any]:
        target = self._target(action)
        spot = self.spots.get(target or "")
        if target is None or spot is None:
            return dict(status=ActionStatus.FAILED, reason=FailureReason.TIMEOUT, subject=target or "",
                        message=f"{target} has no position in the map; no goal sent")
        ok, waited = self._wait_pose()
        if not ok:
            return dict(status=ActionStatus.FAILED, reason=FailureReason.CANCELLED, subject=target,
                        message="cancelled while waiting for the robot's pose")
        pose = self.link.pose()
        assert pose is not None
        dist = math.hypot(spot.x - pose.x, spot.y - pose.y)
        yaw = math.atan2(spot.y - pose.y, spot.x - pose.x) if dist > 1e-6 else pose.yaw
        self._end_goal()  # a goal left from a failed move: a re-plan replaces it
        try:
            g = self.link.send_goal(spot.x, spot.y, yaw, self.cfg.frame(spot.floor))
        except Ros2Error as exc:
            return dict(status=ActionStatus.FAILED, reason=FailureReason.TIMEOUT, subject=target, message=exc.message)
        self._goal = g
        seen = [0]

        def tick() -> None:
            if on_progress is not None and g.feedbacks != seen[0]:
                seen[0] = g.feedbacks
                on_progress(self.state())

        deadline = self.monotonic() + dist / max(self.velocity, 1e-3) * self.slowness + self.slack
        how = self._wait(lambda: g.done, deadline, tick)
        note = f" (waited {waited:.1f} s for a first pose)" if waited >= 0.05 else ""
        if how == "cancelled":
            self._end_goal()
            return dict(status=ActionStatus.FAILED, reason=FailureReason.CANCELLED, subject=target,
                        message="cancelled; the Nav2 goal was cancelled")
        if how == "timeout":
            self._end_goal()
            return dict(status=ActionStatus.FAILED, reason=FailureReason.TIMEOUT, subject=target,
                        message=f"Nav2 did not reach {target} in time; the goal was cancelled{note}")
        self._goal = None
        if g.status == GoalStatus.SUCCEEDED:
            self._arrived(action, target, spot)
            return dict(message=f"reached {target} ({g.feedbacks} feedbacks){note}")
        if g.status == GoalStatus.CANCELED:
            return dict(status=ActionStatus.FAILED, reason=FailureReason.CANCELLED, subject=target,
                        message="the Nav2 goal was cancelled on the robot's side")
        return dict(status=ActionStatus.FAILED, reason=FailureReason.BLOCKED, subject=target,
                    message=f"Nav2 {GoalStatus.NAMES[g.status]} the goal to {target}"
                            + (f": {g.error_msg or 'error'} (code {g.error_code})" if g.error_msg or g.error_code
                               else ""))

    def _arrived(self, action: Any, target: str, spot: _Spot) -> None:
        self._place = target
        self._floor = spot.floor if spot.floor is not None else self._floor
        for door in self._doors:  # through: let the door close again
            self.link.request_door(door, rmf.DoorMode.CLOSED, self.robot)
        self._doors = []
        if action.name == "leave_elevator" and self._lift:
            self.link.request_lift(self._lift, self.robot, rmf.LiftRequestType.END_SESSION, "", rmf.LiftDoor.CLOSED)
            self._lift = ""

    # ---------------------------------------------------------------------------- doors and lifts
    def _door(self, action: Any) -> dict[str, Any]:
        ours = str(action.args[0])
        door = self.cfg.rmf.door(ours)
        self.link.request_door(door, rmf.DoorMode.OPEN, self.robot)
        self._doors.append(door)
        how = self._wait(lambda: rmf.door_open(self.link.doors.get(door)), self.monotonic() + self.cfg.rmf.timeout)
        if how == "done":
            return dict(message=f"RMF door {door} is open")
        if how == "cancelled":
            return dict(status=ActionStatus.FAILED, reason=FailureReason.CANCELLED, subject=ours, message="cancelled")
        st = self.link.doors.get(door)
        return dict(status=ActionStatus.FAILED, reason=FailureReason.DOOR_CLOSED, subject=ours,
                    message=f"RMF door {door} did not open within {self.cfg.rmf.timeout:.0f} s ("
                            + (f"its state is mode {st.mode})" if st else "no DoorState from its adapter)"))

    def _lift_action(self, action: Any) -> dict[str, Any]:
        ours = str(action.args[0])
        goal = rmf.lift_goal(self.cfg.rmf, action.name, tuple(action.args), self._floor)
        if goal.send:
            self.link.request_lift(goal.lift, self.robot, rmf.LiftRequestType.AGV_MODE, goal.level, rmf.LiftDoor.OPEN)
            self._lift = goal.lift
        if action.name == "select_floor" or (action.name == "push_button" and len(action.args) > 1):
            return dict(message=f"asked RMF lift {goal.lift} for {goal.level}")
        how = self._wait(lambda: rmf.lift_ready(self.link.lifts.get(goal.lift), goal, self.robot),
                         self.monotonic() + self.cfg.rmf.timeout)
        if how == "done":
            if goal.stopped:
                floor = self.cfg.rmf.floor_of(goal.level)
                self._floor = int(floor) if floor.lstrip("-").isdigit() else self._floor
            return dict(message=f"RMF lift {goal.lift} is at {goal.level} with its doors open")
        if how == "cancelled":
            return dict(status=ActionStatus.FAILED, reason=FailureReason.CANCELLED, subject=ours, message="cancelled")
        st = self.link.lifts.get(goal.lift)
        seen = (f"it is at {st.current_floor}, doors {st.door_state}, session {st.session_id!r}" if st
                else "no LiftState from its adapter")
        return dict(status=ActionStatus.FAILED, reason=FailureReason.ELEVATOR_UNREACHABLE, subject=ours,
                    message=f"RMF lift {goal.lift} was not at {goal.level} with open doors for {self.robot} "
                            f"within {self.cfg.rmf.timeout:.0f} s ({seen})")


@dataclasses.dataclass
class Ros2Fleet:
    drivers: dict[str, Ros2Robot]

    def world_event(self, event: Any) -> WorldAck:
        return WorldAck(applied=False, reason=f"{event.kind.value}: the world of a ROS 2 robot is the real one; "
                                              "world events apply to the simulator only")

    def place_robot(self, robot: str, place: str) -> str:
        return f"cannot place {robot}: a ROS 2 robot is where it is (set its initial pose in ROS)"

    def close(self) -> None:
        for d in self.drivers.values():
            d._end_goal()
            d.link.close()


def build_fleet(*, databases: Any, session: Any, configs: Any = None, site: Ros2Site | None = None,
                driver_config: str | None = None, **options: Any) -> Ros2Fleet:
    """The `ros2` entry of `driver.DRIVERS`: one Ros2Robot per database, over `session`.

    `site` (or the config file `driver_config`, read with config.load_site) or `configs` (robot -> Ros2Config) give the
    settings; a robot in neither gets namespace "/<robot>", rmw_zenoh, domain 0. Other options
    (slowness, slack, monotonic, clock, goal_ids, service_timeout) go to every robot."""
    site = site or (load_site(driver_config) if driver_config else Ros2Site())
    configs = dict(configs or {})
    ids = itertools.count(len(databases))  # node ids 0..n-1, then one entity id per token
    drivers = {}
    for i, db in enumerate(databases):
        cfg: Ros2Config = configs.get(db.robot) or site.for_robot(db.robot)
        link_kw = {k: v for k, v in options.items() if k in ("clock", "goal_ids", "service_timeout")}
        link = Ros2Link(session, cfg, node_id=i, ids=ids, **link_kw).start()
        drivers[db.robot] = Ros2Robot(db.robot, link, db, **{k: v for k, v in options.items()
                                                            if k in ("slowness", "slack", "monotonic")})
    return Ros2Fleet(drivers)


