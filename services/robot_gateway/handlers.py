"""Request -> Reply functions of the robot gateway (bus-free; the adapter and replay call them)."""

from __future__ import annotations

from collections.abc import Callable

from schemas import ErrorCode, Keys, PlanRequest, TosmError, decode, encode
from schemas.keys import valid_chunk
from schemas.robot import CancelRequest, RobotState, WorldAck, WorldEvent
from services.common.bus import Reply, Request, msgpack_encoding

from .driver import Fleet
from .tasks import TaskRunner

__all__ = ["GatewayHandlers", "world_key"]


def world_key(keys: Keys) -> str:
    return f"{keys.namespace}/world/events"


def _reply(msg: object) -> Reply:
    return Reply(ok=True, payload=encode(msg), encoding=msgpack_encoding(msg.TYPE))  # type: ignore[arg-type,attr-defined]


class GatewayHandlers:
    def __init__(self, runner: TaskRunner, fleet: Fleet, keys: Keys,
                 on_world: Callable[[WorldEvent, WorldAck], None] = lambda _e, _a: None) -> None:
        self.on_world = on_world  # told of every world event and how it ended (a placed robot: the map hears)
        self.runner = runner
        self.fleet = fleet
        self.keys = keys

    def routes(self) -> dict[str, Callable[[Request], Reply]]:
        """The task, cancel and world keys, and each driven robot's state key: its state is put as it
        changes, and a query of the key (or of `<ns>/robot/*/state`) gets the latest, so that a
        dispatcher or console that comes up after the last put knows where the robots stand."""
        out: dict[str, Callable[[Request], Reply]] = {
            self.keys.robot("*", "task"): self.task, self.keys.robot("*", "cancel"): self.cancel,
            world_key(self.keys): self.world}
        out.update({self.keys.robot(r, "state"): self.state for r in sorted(self.fleet.drivers)})
        return out

    def _robot(self, req: Request, leaf: str) -> str:
        prefix, suffix = f"{self.keys.namespace}/robot/", f"/{leaf}"
        robot = req.key[len(prefix):-len(suffix)] if req.key.startswith(prefix) and req.key.endswith(suffix) else ""
        if not valid_chunk(robot):
            raise TosmError(f"ask {self.keys.robot('<robot>', leaf)} with one robot name", ErrorCode.BAD_REQUEST)
        return robot

    def state(self, req: Request) -> Reply:
        robot = self._robot(req, "state")
        driver = self.fleet.drivers.get(robot)
        if driver is None:
            raise TosmError(f"this gateway drives no robot {robot!r}", ErrorCode.NOT_FOUND)
        return Reply(ok=True, payload=encode(driver.state()), encoding=msgpack_encoding(RobotState.TYPE),
                     key=req.key)

    def task(self, req: Request) -> Reply:
        robot = self._robot(req, "task")
        request = decode(req.payload, PlanRequest)
        if request.robot != robot:
            raise TosmError(f"the request is for {request.robot!r} but was sent to {robot!r}'s task key",
                            ErrorCode.BAD_REQUEST)
        return _reply(self.runner.start(request))

    def cancel(self, req: Request) -> Reply:
        robot = self._robot(req, "cancel")
        creq = decode(req.payload, CancelRequest) if req.payload else CancelRequest(robot=robot)
        if creq.robot != robot:
            raise TosmError(f"cancel for {creq.robot!r} sent to {robot!r}'s cancel key", ErrorCode.BAD_REQUEST)
        return _reply(self.runner.cancel(creq))

    def world(self, req: Request) -> Reply:
        ev = decode(req.payload, WorldEvent)
        ack = self.fleet.world_event(ev)
        self.on_world(ev, ack)
        return _reply(ack)
