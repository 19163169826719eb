"""Start a loopback site (knowledge, planner replicas, gateway) as processes for the benchmarks, and
stop them by pid. Multicast off; every process a peer of the knowledge service's listener."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from schemas import Keys
from services.common.zconfig import free_endpoint

__all__ = ["Site", "has_command"]


def has_command(name: str) -> bool:
    from tosmnav.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return name in sub.choices  # type: ignore[operator]


class Site:
    """`with Site(planners=2, gateway=True) as site:` — site.procs maps names to Popen."""

    def __init__(self, *, planners: int = 1, gateway: bool = False, store: Path | None = None,
                 namespace: str = "tosm", log_dir: Path | None = None) -> None:
        self.endpoint = free_endpoint()
        self.keys = Keys(namespace)
        self.planners = planners
        self.gateway = gateway
        self.store = store
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.exit_codes: dict[str, int] = {}
        self.session: Any = None

    def _spawn(self, name: str, *argv: str) -> None:
        out: Any = subprocess.DEVNULL
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out = open(self.log_dir / f"{name}.log", "wb")  # noqa: SIM115 - lives with the child
        self.procs[name] = subprocess.Popen([sys.executable, "-m", "tosmnav", *argv, "--namespace",
                                             self.keys.namespace], stdout=out, stderr=out)

    def __enter__(self) -> Site:
        import contextlib

        from services.common.lifecycle import open_session
        from services.common.zconfig import ZenohSettings

        self._stack = contextlib.ExitStack()
        self._stack.callback(self._record_stop)
        try:
            self.session = self.start(lambda ep: self._stack.enter_context(
                open_session(ZenohSettings(mode="peer", connect=(ep,)))))
        except BaseException:
            self._stack.close()
            raise
        return self

    def _record_stop(self) -> None:
        self.exit_codes = self.stop()

    def __exit__(self, *exc: object) -> None:
        self._stack.close()

    def start(self, session_factory: Any) -> Any:
        store = ["--store", str(self.store)] if self.store else []
        self._spawn("knowledge", "knowledge", "--listen", self.endpoint, *store)
        for i in range(self.planners):
            self._spawn(f"planner{i + 1}", "planner", "--connect", self.endpoint)
        if self.gateway:
            self._spawn("gateway", "gateway", "--connect", self.endpoint, "--speedup", "0")
        session = session_factory(self.endpoint)
        want = {"knowledge": 1, "planner": self.planners, "gateway": 1 if self.gateway else 0}
        self.wait_services(session, want)
        return session

    def wait_services(self, session: Any, want: dict[str, int], timeout: float = 90.0) -> None:
        import zenoh

        done = threading.Event()
        seen: dict[str, set[str]] = {}
        lock = threading.Lock()

        def on_token(sample: Any) -> None:
            parts = str(sample.key_expr).split("/")
            with lock:
                if sample.kind == zenoh.SampleKind.PUT:
                    seen.setdefault(parts[-2], set()).add(parts[-1])
                else:
                    seen.get(parts[-2], set()).discard(parts[-1])
                if all(len(seen.get(k, ())) >= n for k, n in want.items()):
                    done.set()

        sub = session.liveliness().declare_subscriber(self.keys.alive_all, on_token, history=True)
        try:
            deadline = time.monotonic() + timeout
            while not done.wait(0.25):
                self.check_alive()
                if time.monotonic() > deadline:
                    raise TimeoutError(f"services not up: want {want}, seen {seen}")
        finally:
            sub.undeclare()

    def check_alive(self) -> list[str]:
        dead = [f"{n} (exit {p.returncode})" for n, p in self.procs.items() if p.poll() is not None]
        if dead:
            raise RuntimeError("process(es) died: " + ", ".join(dead))
        return sorted(self.procs)

    def stop(self) -> dict[str, int]:
        codes = {}
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for n, p in self.procs.items():
            try:
                codes[n] = p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
                codes[n] = p.wait()
        return codes
