"""The robot driver protocol, and the registry of drivers.

Every driver (the simulator, the ROS 2 driver in ros2.py) takes the action planner's
commands one at a time and answers with an `ActionResult` — success, or failure with a reason
kind a re-planner can act on (blocked, door_closed, elevator_unreachable, timeout, cancelled).
Expected failures are results; a command the driver does not know raises `UnknownAction`.

A fleet is what a gateway runs: named drivers plus a way to change the world (simulators only).
Drivers are found by name in `DRIVERS` (module:factory, imported lazily):

    fleet = load_fleet("sim", databases=dbs, seed=7)          # -> Fleet
    DRIVERS["ros2"] = "services.robot_gateway.ros2:build_fleet"  # how a driver plugs in
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

from schemas.messages import ActionStep
from schemas.robot import ActionResult, RobotState, WorldAck, WorldEvent

from .errors import DriverUnavailable

__all__ = ["Driver", "Fleet", "Progress", "DRIVERS", "load_fleet"]

Progress = Callable[[RobotState], None]


@runtime_checkable
class Driver(Protocol):
    """One robot. `execute` blocks until the action ends (in the driver's time) and never raises
    for an outcome of the world; `cancel` may be called from another thread and makes the running
    (or next) action end with FailureReason.CANCELLED."""

    robot: str
    name: str  # the driver kind, e.g. "sim"

    def execute(self, action: ActionStep, on_progress: Progress | None = None) -> ActionResult: ...

    def cancel(self) -> None: ...

    def clear_cancel(self) -> None: ...

    def state(self) -> RobotState: ...


@runtime_checkable
class Fleet(Protocol):
    @property
    def drivers(self) -> Mapping[str, Driver]: ...

    def world_event(self, event: WorldEvent) -> WorldAck: ...

    def place_robot(self, robot: str, place: str) -> str:
        """Put an idle robot at a place if the driver can (simulators); "" or why not."""
        ...


DRIVERS: dict[str, str] = {
    "sim": "services.robot_gateway.sim.fleet:build_sim_fleet",
    "ros2": "services.robot_gateway.ros2:build_fleet",  # robots over rmw_zenoh (docs/ros2.md)
}


def load_fleet(name: str, **kwargs: Any) -> Fleet:
    spec = DRIVERS.get(name)
    if spec is None:
        raise DriverUnavailable(f"unknown driver {name!r}; known: {', '.join(sorted(DRIVERS))}")
    module, _, attr = spec.partition(":")
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise DriverUnavailable(f"the {name} driver is not available ({exc.name} is not installed); "
                                "the simulator is `--driver sim`") from None
    factory = getattr(mod, attr, None)
    if factory is None:
        raise DriverUnavailable(f"the {name} driver module {module} has no fleet factory {attr}() yet")
    fleet: Fleet = factory(**kwargs)
    return fleet
