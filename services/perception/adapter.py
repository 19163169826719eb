"""Zenoh adapter of the perception service.

Subscribes `<ns>/sensors/<robot>/rgbd` (tosm.RgbdFrame), `<ns>/sensors/<robot>/ultrasonic`
(tosm.UltrasonicScan) and `<ns>/knowledge/events` (tosm.MapChanged: the map to refresh); gets
`<ns>/knowledge/ondemand/<robot>` (the robot's places, objects and doors); puts
`<ns>/perception/objects/<robot>` (tosm.DetectedObjects), `<ns>/perception/door/<door>`
(tosm.DoorStateReport) and `<ns>/perception/blocked/<robot>` (tosm.BlockedReport); sends
tosm.MapUpdate to `<ns>/knowledge/update` (objects after each behavior, door states and blocked
places at once). Declares `<ns>/info/perception/<instance>`.

Callbacks only enqueue; one worker thread runs the cores, so a frame never waits inside zenoh.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Any

from schemas import Keys, MapChanged, MapUpdate, TosmError, decode
from schemas.sensors import RgbdFrame, UltrasonicScan, blocked_key, sensor_key
from services.common.bus import Publisher, serve_info
from services.common.client import KnowledgeClient
from services.common.logs import get_logger, kv

from .core import FrameResult, PerceptionConfig, PerceptionCore
from .detect import Detector

__all__ = ["perception_setup", "PerceptionWorker"]

log = get_logger("perception")


class PerceptionWorker:
    """One thread that owns the cores; `undeclare()` stops it (run_service calls it at shutdown)."""

    def __init__(self, session: Any, keys: Keys, robots: tuple[str, ...], make_core: Callable[[str], PerceptionCore],
                 timeout: float = 5.0) -> None:
        self.session, self.keys, self.timeout = session, keys, timeout
        self.pub = Publisher(session)
        self.knowledge = KnowledgeClient(session, keys, timeout=timeout)
        self.cores = {r: make_core(r) for r in robots}
        self.stale = {r: True for r in robots}
        self.q: queue.Queue[tuple[str, str, bytes] | None] = queue.Queue(maxsize=32)
        self._stopping = threading.Event()
        self.thread = threading.Thread(target=self._run, name="perception-worker", daemon=True)
        self.thread.start()

    def enqueue(self, kind: str, robot: str, payload: bytes) -> None:
        try:
            self.q.put_nowait((kind, robot, payload))
        except queue.Full:
            log.warning("falling behind: frame dropped", extra=kv(robot=robot, kind=kind))

    def on_event(self, payload: bytes) -> None:
        try:
            decode(payload, MapChanged)
        except TosmError:
            return
        self.knowledge.on_event_bytes(payload)
        for r in self.stale:
            self.stale[r] = True

    def _refresh(self, robot: str) -> None:
        if not self.stale[robot]:
            return
        self.cores[robot].set_database(self.knowledge.ondemand(robot))
        self.stale[robot] = False

    def _run(self) -> None:
        while True:
            item = self.q.get()
            if item is None or self._stopping.is_set():
                return
            kind, robot, payload = item
            try:
                self._refresh(robot)
                core = self.cores[robot]
                res = core.on_rgbd(decode(payload, RgbdFrame)) if kind == "rgbd" else \
                    core.on_ultrasonic(decode(payload, UltrasonicScan))
                self._publish(robot, res)
            except TosmError as exc:
                log.warning("sensor message not processed", extra=kv(robot=robot, kind=kind, code=exc.code.value,
                                                                     error=exc.message))
            except Exception as exc:  # noqa: BLE001 - the worker must outlive one bad message
                log.error("perception failed on a message", extra=kv(robot=robot, kind=kind, error=repr(exc)))

    def _publish(self, robot: str, res: FrameResult) -> None:
        for upd in res.updates:
            self._send(upd)
        if res.objects is not None:
            self.pub.put(self.keys.objects(robot), res.objects)
        for rep in res.doors:
            self.pub.put(self.keys.door(rep.door), rep)
        if res.blocked is not None:
            self.pub.put(blocked_key(self.keys.namespace, robot), res.blocked)

    def _send(self, upd: MapUpdate) -> None:
        try:
            ack = self.knowledge.update(upd)
            log.info("map updated", extra=kv(revision=ack.revision, changes=len(upd.changes), id=upd.request_id))
        except TosmError as exc:
            log.warning("map update refused", extra=kv(id=upd.request_id, code=exc.code.value, error=exc.message))
        for r in self.stale:
            self.stale[r] = True

    def undeclare(self) -> None:
        """Stop at once: frames still queued are dropped (shutdown must not wait on a full queue)."""
        self._stopping.set()
        try:
            self.q.put_nowait(None)
        except queue.Full:
            pass  # the worker sees _stopping after the message in hand
        self.thread.join(timeout=10)


def perception_setup(keys: Keys, robots: tuple[str, ...], config: PerceptionConfig | None = None,
                     detector: Callable[[], Detector] | None = None, service: str = "perception") -> Any:
    def setup(session: Any, instance: str) -> list[Any]:
        worker = PerceptionWorker(session, keys, robots, lambda r: PerceptionCore(
            r, detector=detector() if detector else None, config=config))
        out: list[Any] = [worker]
        out.append(session.declare_subscriber(keys.events, lambda s: worker.on_event(s.payload.to_bytes())))
        for r in robots:
            for kind in ("rgbd", "ultrasonic"):
                out.append(session.declare_subscriber(
                    sensor_key(keys.namespace, r, kind),
                    lambda s, r=r, kind=kind: worker.enqueue(kind, r, s.payload.to_bytes())))

        out.append(serve_info(session, keys, service, instance))
        return out

    return setup
