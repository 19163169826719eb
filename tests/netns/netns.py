"""A star network of namespaces for multi-host tests: one router namespace, one veth link to every
other host. Every process starts inside its namespace (`ip netns exec`); the root namespace never
contacts a namespace address. `close()` stops processes by pid and deletes the namespaces."""

from __future__ import annotations

import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

__all__ = ["Net", "Proc", "netns_available"]


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=20)


def netns_available() -> str | None:
    """None if `ip netns` works here, else why not."""
    if shutil.which("ip") is None:
        return "iproute2 (ip) is not installed"
    name = f"tnprobe{os.getpid()}"
    try:
        _ip("netns", "add", name)
    except (subprocess.CalledProcessError, OSError) as exc:
        err = exc.stderr.decode(errors="replace").strip() if isinstance(exc, subprocess.CalledProcessError) else exc
        return f"ip netns is not permitted here ({err}); run as root with CAP_SYS_ADMIN and CAP_NET_ADMIN"
    _ip("netns", "del", name)
    return None


class Proc:
    """A process in a namespace whose stdout lines are collected (JSON lines parsed) as they come."""

    def __init__(self, name: str, argv: list[str]) -> None:
        self.name = name
        self.popen = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self.lines: list[str] = []
        self.events: queue.Queue[dict[str, Any]] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for raw in self.popen.stdout:
            line = raw.decode(errors="replace").rstrip()
            self.lines.append(line)
            if line.startswith("{"):
                try:
                    self.events.put(json.loads(line))
                except json.JSONDecodeError:
                    pass

    def expect(self, pred: Callable[[dict[str, Any]], bool], timeout: float) -> dict[str, Any]:
        """The next JSON line for which `pred` holds (earlier ones are dropped)."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"{self.name}: no matching line in {timeout} s; last lines:\n"
                                   + "\n".join(self.lines[-15:]))
            try:
                ev = self.events.get(timeout=min(left, 0.5))
            except queue.Empty:
                ev = None
            if ev is None:
                if self.popen.poll() is not None:
                    self._reader.join(5)  # the last lines may still be in the pipe
                    if not self.events.empty():
                        continue
                    raise RuntimeError(f"{self.name} exited {self.popen.returncode}:\n" + "\n".join(self.lines[-20:]))
                continue
            if pred(ev):
                return ev

    def collect(self, timeout: float) -> list[dict[str, Any]]:
        """Wait for the process to end; all its JSON lines not yet consumed."""
        self.popen.wait(timeout)
        self._reader.join(5)
        out = []
        while not self.events.empty():
            out.append(self.events.get())
        return out

    def kill9(self) -> None:
        self.popen.send_signal(signal.SIGKILL)
        self.popen.wait(10)

    def stop(self, timeout: float = 15.0) -> int:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            return self.popen.wait()


class Net:
    def __init__(self, hosts: list[str], *, subnet: str = "10.231") -> None:
        tag = f"t{os.getpid() % 10000}"
        self.tag = tag
        self.router_ns = f"{tag}_router"
        self.hosts = hosts
        self.ns = {h: f"{tag}_{h}" for h in hosts}
        self.subnet = subnet
        self.procs: list[Proc] = []
        self._made: list[str] = []

    def _dev(self, i: int, side: str) -> str:
        return f"{self.tag}v{i}{side}"

    def router_endpoint(self, host: str, port: int = 7447) -> str:
        """How `host` reaches the router: the router's address on their link."""
        return f"tcp/{self.subnet}.{self.hosts.index(host) + 1}.1:{port}"

    def up(self) -> None:
        _ip("netns", "add", self.router_ns)
        self._made.append(self.router_ns)
        _ip("-n", self.router_ns, "link", "set", "lo", "up")
        for i, h in enumerate(self.hosts, 1):
            ns = self.ns[h]
            _ip("netns", "add", ns)
            self._made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
            a, b = self._dev(i, "r"), self._dev(i, "h")
            _ip("link", "add", a, "type", "veth", "peer", "name", b)
            _ip("link", "set", a, "netns", self.router_ns)
            _ip("link", "set", b, "netns", ns)
            _ip("-n", self.router_ns, "addr", "add", f"{self.subnet}.{i}.1/24", "dev", a)
            _ip("-n", ns, "addr", "add", f"{self.subnet}.{i}.2/24", "dev", b)
            _ip("-n", self.router_ns, "link", "set", a, "up")
            _ip("-n", ns, "link", "set", b, "up")

    def link(self, host: str, up: bool) -> None:
        i = self.hosts.index(host) + 1
        _ip("-n", self.ns[host], "link", "set", self._dev(i, "h"), "up" if up else "down")

    def run(self, host: str | None, name: str, *argv: str) -> Proc:
        """`python argv...` inside `host`'s namespace (None: the router's)."""
        ns = self.router_ns if host is None else self.ns[host]
        env_py = [sys.executable, *argv]
        p = Proc(name, ["ip", "netns", "exec", ns, *env_py])
        self.procs.append(p)
        return p

    def close(self) -> dict[str, int]:
        codes = {}
        for p in reversed(self.procs):
            codes[p.name] = p.stop()
        for ns in reversed(self._made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=20, check=False)
        return codes
