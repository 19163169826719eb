"""Every service stops on SIGINT with exit 0 within 5 s while CPU burners starve the machine, with
work in flight: a robot executing a delivery, its camera frames reaching perception."""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from schemas import Keys, PlanRequest, TaskKind, decode, encode
from schemas.robot import TaskEvent, TaskReply
from services.common.bus import msgpack_encoding
from services.common.lifecycle import open_session
from services.common.zconfig import ZenohSettings
from tests.conftest import free_port
from tests.system.procs import cpu_burners, wait_alive
from tosmnav import processes

BOUND = 5.0
SERVICES = ("knowledge", "planner", "gateway", "perception")


def _start_delivery(session: Any, keys: Keys) -> threading.Event:
    """Start a delivery on nrlab04_1; the event is set once its first behavior is under way."""
    moving = threading.Event()

    def on_event(sample: Any) -> None:
        if decode(sample.payload.to_bytes(), TaskEvent).kind.value == "behavior_started":
            moving.set()

    session.declare_subscriber(keys.robot("nrlab04_1", "events"), on_event)
    req = PlanRequest(robot="nrlab04_1", task=TaskKind.DELIVERY, stuff="stuff1", goal="road17",
                      start="corridor32", pickup="corridor32", request_id="shutdown-test")
    replies = list(session.get(keys.robot("nrlab04_1", "task"), payload=encode(req),
                               encoding=zenoh.Encoding(msgpack_encoding(req.TYPE)), timeout=60.0))
    assert replies and replies[0].ok is not None, "the gateway did not take the task"
    assert decode(replies[0].ok.payload.to_bytes(), TaskReply).accepted
    return moving


def _spawn(logs: Path, name: str, *argv: str) -> subprocess.Popen[bytes]:
    """Output to a file, not a pipe: a full pipe nobody reads would stall the service itself."""
    with open(logs / f"{name}.log", "wb") as out:
        return processes.spawn(*argv, out=out)


def _stop_within(procs: dict[str, subprocess.Popen[bytes]]) -> dict[str, tuple[int, float]]:
    """SIGINT them all at once (as `tosmnav up` and the demo do); exit code and seconds to exit."""
    t0 = time.monotonic()
    for p in procs.values():
        p.send_signal(signal.SIGINT)
    out: dict[str, tuple[int, float]] = {}
    for name, p in procs.items():
        try:
            code = p.wait(max(0.1, 3 * BOUND - (time.monotonic() - t0)))
        except subprocess.TimeoutExpired:
            p.kill()
            code = p.wait()
        out[name] = (code, time.monotonic() - t0)
    return out


def test_every_service_stops_within_5_s_beside_cpu_burners(tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    keys = Keys()
    peer = ["--mode", "peer", "--connect", ep]
    with cpu_burners(2):
        router = _spawn(tmp_path, "router", "router", "--listen", ep)
        procs = {
            "knowledge": _spawn(tmp_path, "knowledge", "knowledge", *peer),
            "planner": _spawn(tmp_path, "planner", "planner", *peer),
            "gateway": _spawn(tmp_path, "gateway", "gateway", *peer, "--speedup", "20", "--camera-hz", "1"),
            "perception": _spawn(tmp_path, "perception", "perception", *peer, "--robots", "nrlab04_1"),
        }
        try:
            with open_session(ZenohSettings(connect=(ep,))) as s:
                for name in SERVICES:
                    wait_alive(s, keys, name, timeout=180, proc=procs[name])
                moving = _start_delivery(s, keys)
                assert moving.wait(60), "the delivery did not get under way"
            stopped = _stop_within(procs)
            router_stopped = _stop_within({"router": router})
        finally:
            for p in [router, *procs.values()]:
                if p.poll() is None:
                    p.kill()
                    p.wait()
    for name, (code, took) in {**stopped, **router_stopped}.items():
        text = (tmp_path / f"{name}.log").read_text(errors="replace")
        assert code == 0, f"{name} exited {code} after {took:.1f} s:\n{text[-3000:]}"
        assert took < BOUND, f"{name} took {took:.1f} s to stop:\n{text[-3000:]}"
        assert '"msg": "stopped"' in text, f"{name} did not log its shutdown:\n{text[-2000:]}"
