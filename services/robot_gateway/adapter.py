"""Zenoh adapter of the robot gateway.

Declares the queryables `<ns>/robot/*/task` (tosm.PlanRequest -> tosm.TaskReply),
`<ns>/robot/*/cancel` (tosm.CancelRequest -> tosm.TaskReply), `<ns>/world/events`
(tosm.WorldEvent -> tosm.WorldAck) and `<ns>/info/gateway/<instance>` (liveliness: `<ns>/alive/gateway/*`); subscribes
`<ns>/world/events` (puts of tosm.WorldEvent) and `<ns>/knowledge/events`; puts
`<ns>/robot/<robot>/state` (tosm.RobotState) and `<ns>/robot/<robot>/events` (tosm.TaskEvent).
It gets `<ns>/knowledge/ondemand/<robot>`, `<ns>/knowledge/update` and `<ns>/planner/plan/<robot>` (the robot's planner replica;
`<ns>/planner/plan` when none declares it), and,
when the dispatcher's reservation service answers, `<ns>/fleet/resources`, `<ns>/fleet/reserve` and
`<ns>/fleet/release` (subscribing `<ns>/fleet/reservations/*` for the grants).
At start, and when a world event places a robot, it tells the map (`<ns>/knowledge/update`,
ROBOT_LOCATED) where each robot stands when that is not the map's isLocatedAt, so plans made
before the robot's next task start there.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from schemas import (
    ChangeKind,
    ErrorCode,
    Keys,
    MapChange,
    MapUpdate,
    PlanReply,
    PlanRequest,
    ServiceInfo,
    TosmError,
    UpdateAck,
    decode,
)
from schemas.robot import WorldAck, WorldEvent, WorldEventKind
from services.common.bus import Publisher, serve, serve_info
from services.common.client import KnowledgeClient, request_plan
from services.common.logs import get_logger, kv
from services.domain.replan import RegionNodes

from .config import GatewayConfig
from .driver import load_fleet
from .handlers import GatewayHandlers, world_key
from .pacing import Pacer
from .reservation_client import ReservationClient
from .sim.robot import SimConfig
from .sim.scenario import SimScenario, load_scenario
from .tasks import TaskRunner

__all__ = ["gateway_setup"]

log = get_logger("robot_gateway")


def _load(cfg: GatewayConfig, source: KnowledgeClient, stop: threading.Event) -> Any:
    """The on-demand databases of the fleet's robots, waiting for the knowledge service to come up."""
    deadline = time.monotonic() + cfg.startup_timeout
    while True:
        try:
            robots = cfg.robots or source.robots()
            return [source(r, None) for r in robots]
        except TosmError as exc:
            if exc.code not in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT) or time.monotonic() > deadline:
                raise
            log.info("waiting for the knowledge service", extra=kv(error=exc.message))
            if stop.wait(0.5):
                raise


class _Closer:
    def __init__(self, runner: TaskRunner) -> None:
        self.runner = runner

    def undeclare(self) -> None:
        left = self.runner.shutdown()
        if left:
            log.warning("tasks still running at shutdown", extra=kv(robots=left))


def _report_places(fleet: Any, dbs: Any, update: Any, instance: str) -> None:
    """Tell the map where the robots stand when that is not its isLocatedAt: every plan made before a
    robot's first task (the dispatcher's costs, which plan from the map's place while it has no state
    of the robot) would otherwise start from the wrong place, and, on a site of several buildings, pick
    a robot that cannot reach the task from where it really is."""
    changes = tuple(MapChange(kind=ChangeKind.ROBOT_LOCATED, subject=db.robot, place=place)
                    for db in dbs if db.robot in fleet.drivers
                    and (place := fleet.drivers[db.robot].state().place) and place != db.located_at)
    if not changes:
        return
    try:
        ack = update(MapUpdate(changes=changes, source=f"robot_gateway/{instance}", request_id=f"{instance}-start"))
        log.info("robots located", extra=kv(robots=[c.subject for c in changes], revision=ack.revision))
    except TosmError as exc:  # the map keeps the old places until each robot's first task reports its own
        log.warning("could not report where the robots stand", extra=kv(error=exc.message))


def gateway_setup(keys: Keys, cfg: GatewayConfig, service: str = "gateway",
                  stop: threading.Event | None = None, *, region_nodes: RegionNodes) -> Any:
    """`region_nodes`: how the planner lists a region's nodes (a region patrol's re-plan needs it;
    `tosmnav gateway` passes `services.planner.tasks.region_nodes`)."""
    def setup(session: Any, instance: str) -> list[Any]:
        pub = Publisher(session)
        source = KnowledgeClient(session, keys, timeout=cfg.timeout)
        out: list[Any] = []
        scenario = load_scenario(cfg.scenario) if cfg.scenario is not None else SimScenario()
        speed = cfg.speedup
        sim = SimConfig(tick=cfg.tick, elevator_loss=scenario.elevator_loss,
                        pace=Pacer(speed) if speed > 0 else None)
        dbs = _load(cfg, source, stop or threading.Event())
        # drivers of real robots talk over the bus; the simulator is told how strict its shared places are
        # (unpaced, speed-up 0, the robots' threads do not run in simulated order, so the simulator cannot
        # tell which robot entered a shared place first: it does not enforce them then)
        exclusive = cfg.exclusive if speed > 0 else "off"
        if exclusive != cfg.exclusive:
            log.info("unpaced simulation: shared places are not enforced by the simulator")
        bus: dict[str, Any] = {"exclusive": exclusive} if cfg.driver == "sim" else {"session": session,
                                                                                "driver_config": cfg.driver_config}
        fleet = load_fleet(cfg.driver, databases=dbs, seed=cfg.seed if cfg.seed is not None else scenario.seed,
                           start_hour=scenario.start_hour, config=sim, placements=scenario.placements,
                           events=scenario.events, **bus)

        def update(u: MapUpdate) -> UpdateAck:
            return source.update(u)

        _report_places(fleet, dbs, update, instance)

        def plan(r: PlanRequest) -> PlanReply:
            return request_plan(session, keys, r, cfg.timeout)

        rigs: dict[str, Any] = {}

        def on_state(s: Any) -> None:
            pub.put(keys.robot(s.robot, "state"), s)
            world = getattr(fleet, "world", None)
            if cfg.camera_hz <= 0 or world is None:
                return
            from schemas.sensors import sensor_key

            from .sim.camera import SensorRig

            rig = rigs.setdefault(s.robot, SensorRig(s.robot, cfg.camera_hz, cfg.seed or 0))
            if not rig.due(s):
                return
            try:
                frame, ping = rig.frames(s, source(s.robot, None), world)
            except (TosmError, ValueError) as exc:
                log.warning("no sensor frame", extra=kv(robot=s.robot, error=str(exc)))
                return
            pub.put(sensor_key(keys.namespace, s.robot, "rgbd"), frame)
            pub.put(sensor_key(keys.namespace, s.robot, "ultrasonic"), ping)

        reservations = ReservationClient(session, keys, timeout=cfg.timeout) if cfg.reservations else None
        if reservations is None:
            log.info("reservations are off: robots do not reserve shared places")
        else:
            out.append(reservations)
        runner = TaskRunner(fleet, plan=plan, update=update, ondemand=lambda r: source(r, None),
                            region_nodes=region_nodes,
                            emit=lambda e: pub.put(keys.robot(e.robot, "events"), e),
                            on_state=on_state, max_replans=cfg.max_replans, reservations=reservations,
                            reservation_timeout=cfg.reservation_timeout)
        def placed(ev: WorldEvent, ack: WorldAck) -> None:
            """A robot put somewhere else by a world event: the map and the robot's state say so."""
            d = fleet.drivers.get(ev.subject)
            if ack.applied and ev.kind is WorldEventKind.ROBOT_PLACED and d is not None:
                try:
                    _report_places(fleet, [source(ev.subject, None)], update, instance)
                except TosmError as exc:  # the robot's next task reports its place itself
                    log.warning("could not report a placed robot", extra=kv(robot=ev.subject, error=exc.message))
                pub.put(keys.robot(d.robot, "state"), d.state())

        handlers = GatewayHandlers(runner, fleet, keys, on_world=placed)

        def on_world(sample: Any) -> None:
            try:
                ev = decode(sample.payload.to_bytes(), WorldEvent)
                ack = fleet.world_event(ev)
                placed(ev, ack)
            except TosmError as exc:
                log.warning("bad world event", extra=kv(error=exc.message))
                return
            if not ack.applied:
                log.warning("world event refused", extra=kv(reason=ack.reason))

        out.append(session.declare_subscriber(world_key(keys), on_world))
        out += [serve(session, keys, key, fn, service=service, instance=instance)
                for key, fn in handlers.routes().items()]

        out.append(serve_info(session, keys, service, instance, lambda: ServiceInfo(
            service=service, instance=instance, site=",".join(sorted(fleet.drivers)))))
        for d in fleet.drivers.values():
            pub.put(keys.robot(d.robot, "state"), d.state())
        log.info("fleet ready", extra=kv(driver=cfg.driver, robots=sorted(fleet.drivers), speedup=speed))
        out.append(_Closer(runner))  # undeclared first: running tasks are cancelled before the keys go
        return out

    return setup
