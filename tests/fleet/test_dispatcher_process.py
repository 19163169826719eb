"""`tosmnav dispatcher` as a process: it waits for the knowledge service, and Ctrl-C ends the wait with exit 0."""

from __future__ import annotations

import signal
import threading

from services.common.zconfig import free_port
from tests.system.procs import spawn, stop


def test_stops_on_sigint_while_waiting_for_knowledge() -> None:
    proc = spawn("dispatcher", "--listen", f"tcp/127.0.0.1:{free_port()}", "--namespace", "t_fleet_wait")
    waiting = threading.Event()
    lines: list[str] = []

    def read() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            lines.append(raw.decode(errors="replace"))
            if "waiting for the knowledge service" in lines[-1]:
                waiting.set()
                return

    threading.Thread(target=read, daemon=True).start()
    try:
        assert waiting.wait(60.0), "".join(lines)[-2000:]
        proc.send_signal(signal.SIGINT)
    finally:
        code, out = stop(proc)
    assert code == 0, "".join(lines) + out
