"""Start a loopback site (knowledge, planner replicas, gateway) as processes for the benchmarks, and
stop them by pid. Multicast off; every process a peer of the knowledge service's listener."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

from schemas import Keys
from services.common.zconfig import free_endpoint
from tosmnav.processes import ProcessGroup, wait_for_services

__all__ = ["Site", "has_command"]


def has_command(name: str) -> bool:
    from tosmnav.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return name in sub.choices  # type: ignore[operator]


class Site:
    """`with Site(planners=2, gateway=True) as site:` — site.procs maps names to Popen."""

    def __init__(self, *, planners: int = 1, gateway: bool = False, store: Path | None = None,
                 namespace: str = "tosm", log_dir: Path | None = None,
                 knowledge_args: tuple[str, ...] = ()) -> None:
        self.endpoint = free_endpoint()
        self.knowledge_args = knowledge_args
        self.keys = Keys(namespace)
        self.planners = planners
        self.gateway = gateway
        self.store = store
        self.group = ProcessGroup(log_dir=log_dir, keep_output=False)
        self.procs = self.group.procs
        self.exit_codes: dict[str, int] = {}
        self.session: Any = None

    def _spawn(self, name: str, *argv: str) -> None:
        self.group.spawn(name, *argv, "--namespace", self.keys.namespace)

    def __enter__(self) -> Site:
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
        self._spawn("knowledge", "knowledge", "--listen", self.endpoint, *store, *self.knowledge_args)
        for i in range(self.planners):
            self._spawn(f"planner{i + 1}", "planner", "--connect", self.endpoint)
        if self.gateway:
            self._spawn("gateway", "gateway", "--connect", self.endpoint, "--speedup", "0")
        session = session_factory(self.endpoint)
        want = {"knowledge": 1, "planner": self.planners, "gateway": 1 if self.gateway else 0}
        wait_for_services(session, self.keys, want, 90.0, self.check_alive)
        return session

    def check_alive(self) -> list[str]:
        """The processes' names, sorted; TosmError naming the first that died."""
        return self.group.check_alive()

    def stop(self) -> dict[str, int]:
        return self.group.stop(timeout=20.0)
