"""The site layout: which tosmnav processes run on which machine (`tosmnav site --layout FILE`).

A layout is a TOML file (format in deploy/README.md, examples in deploy/layouts/). Pure: parsing
gives typed, validated records; `ProcessSpec.argv()` is the exact `tosmnav ...` command line a
machine runs for a process (the supervisor, systemd units and the namespace test all use it).

    namespace = "tosm"
    [defaults]                       # every non-router process, unless it says otherwise
    mode = "client"
    connect = ["tcp/10.0.0.1:7447"]
    config = "/etc/tosmnav/zenoh/{identity}.json5"   # optional; {name} {service} {identity} {host}
    [[process]]
    name = "router"   host = "server"   service = "router"   listen = ["tcp/0.0.0.0:7447"]
    [[process]]
    name = "knowledge"   host = "server"   service = "knowledge"   args = ["--store", "/var/lib/tosmnav/kb"]
"""

from __future__ import annotations

import dataclasses
import enum
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, overload

from schemas import ErrorCode, TosmError
from schemas.keys import valid_chunk

__all__ = ["LayoutError", "Restart", "ProcessSpec", "Layout", "parse_layout", "load_layout", "SERVICES"]

#: Long-running tosmnav commands a layout may start.
SERVICES: tuple[str, ...] = ("router", "knowledge", "planner", "gateway", "perception", "record")
_MODES = ("peer", "client", "router")
_RECONNECT = ("connect/exit_on_failure:false", "connect/timeout_ms:-1")


class LayoutError(TosmError):
    code = ErrorCode.BAD_REQUEST


class Restart(enum.StrEnum):
    NO = "no"
    ON_FAILURE = "on-failure"  # a non-zero exit or a signal: start it again (kill -9 included)


def _strs(where: str, name: str, value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise LayoutError(f"{where}: {name} must be a list of strings, got {value!r}")
    return tuple(value)


@overload
def _str(where: str, name: str, value: Any, default: str) -> str: ...
@overload
def _str(where: str, name: str, value: Any, default: None = None) -> str | None: ...
def _str(where: str, name: str, value: Any, default: str | None = None) -> str | None:
    if value is None:
        return default
    if not isinstance(value, str) or not value:
        raise LayoutError(f"{where}: {name} must be a non-empty string, got {value!r}")
    return value


@dataclasses.dataclass(frozen=True, kw_only=True)
class ProcessSpec:
    name: str
    host: str
    service: str
    mode: str
    identity: str  # who it is to the router's ACL (a certificate CN or user); default: the service
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config: str | None = None
    cfg: tuple[str, ...] = ()
    args: tuple[str, ...] = ()
    restart: Restart = Restart.ON_FAILURE
    namespace: str = "tosm"

    def argv(self) -> list[str]:
        """`tosmnav` arguments (without the program) that run this process."""
        out = [self.service, "--mode", self.mode, "--namespace", self.namespace]
        for ep in self.listen:
            out += ["--listen", ep]
        for ep in self.connect:
            out += ["--connect", ep]
        if self.config is not None:
            out += ["--config", self.config]
        for c in self.cfg:
            out += ["--cfg", c]
        return [*out, *self.args]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Layout:
    namespace: str
    processes: tuple[ProcessSpec, ...]

    @property
    def hosts(self) -> tuple[str, ...]:
        return tuple(sorted({p.host for p in self.processes}))

    def for_host(self, host: str) -> tuple[ProcessSpec, ...]:
        """The processes of one machine, routers first (`all`: every process, for one-machine sites)."""
        mine = self.processes if host == "all" else tuple(p for p in self.processes if p.host == host)
        if not mine:
            raise LayoutError(f"the layout has no process for host {host!r}; its hosts are: {', '.join(self.hosts)}",
                              ErrorCode.NOT_FOUND)
        return tuple(sorted(mine, key=lambda p: (p.service != "router", self.processes.index(p))))

    def get(self, name: str) -> ProcessSpec:
        for p in self.processes:
            if p.name == name:
                return p
        raise LayoutError(f"no process named {name!r} in the layout", ErrorCode.NOT_FOUND)


def _expand(template: str | None, fields: Mapping[str, str]) -> str | None:
    if template is None:
        return None
    try:
        return template.format(**fields)
    except (KeyError, IndexError, ValueError) as exc:
        raise LayoutError(f"config {template!r}: only {{name}} {{service}} {{identity}} {{host}} may be "
                          f"substituted ({exc})") from None


def _process(i: int, raw: Any, defaults: Mapping[str, Any], namespace: str) -> ProcessSpec:
    where = f"process #{i + 1}"
    if not isinstance(raw, dict):
        raise LayoutError(f"{where} must be a table ([[process]])")
    unknown = set(raw) - {"name", "host", "service", "mode", "identity", "listen", "connect", "config", "cfg",
                          "args", "restart"}
    if unknown:
        raise LayoutError(f"{where}: unknown field(s) {', '.join(sorted(unknown))}")
    service = _str(where, "service", raw.get("service"))
    if service not in SERVICES:
        raise LayoutError(f"{where}: service {service!r} is not one of {', '.join(SERVICES)}")
    name = _str(where, "name", raw.get("name"), service) or service
    where = f"process {name!r}"
    host = _str(where, "host", raw.get("host"))
    if host is None or not valid_chunk(host) or host == "all":
        raise LayoutError(f"{where}: host must be a machine name of [A-Za-z0-9_.-] (not 'all'), got {host!r}")
    router = service == "router"
    base: Mapping[str, Any] = {} if router else defaults
    mode = _str(where, "mode", raw.get("mode", base.get("mode")), "router" if router else "peer") or "peer"
    if mode not in _MODES or (router and mode != "router"):
        raise LayoutError(f"{where}: mode {mode!r} is not one of {', '.join(_MODES)} (a router's mode is router)")
    identity = _str(where, "identity", raw.get("identity"), "router" if router else service) or service
    listen = _strs(where, "listen", raw.get("listen", base.get("listen")))
    connect = _strs(where, "connect", raw.get("connect", base.get("connect")))
    if not router and not listen and not connect:
        raise LayoutError(f"{where}: a {service} needs connect (the site router) or listen endpoints; "
                          "set [defaults] connect")
    for ep in (*listen, *connect):
        if "/" not in ep:
            raise LayoutError(f"{where}: endpoint {ep!r} must look like tcp/10.0.0.1:7447 or tls/site-router:7447")
    fields = {"name": name, "service": service, "identity": identity, "host": host}
    config = _expand(_str(where, "config", raw.get("config", base.get("config"))), fields)
    cfg = _strs(where, "cfg", raw.get("cfg", base.get("cfg")))
    if mode != "router" and connect:
        cfg = (*_RECONNECT, *cfg)  # wait for the router and reconnect, instead of exiting
    restart = _str(where, "restart", raw.get("restart", base.get("restart")), Restart.ON_FAILURE.value)
    try:
        restart_v = Restart(restart)
    except ValueError:
        raise LayoutError(f"{where}: restart {restart!r} is not one of {', '.join(r.value for r in Restart)}") from None
    return ProcessSpec(name=name, host=host, service=service, mode=mode, identity=identity, listen=listen,
                       connect=connect, config=config, cfg=cfg, args=_strs(where, "args", raw.get("args")),
                       restart=restart_v, namespace=namespace)


def parse_layout(data: Mapping[str, Any]) -> Layout:
    """A layout from its parsed TOML (a mapping); every mistake raises LayoutError saying where."""
    unknown = set(data) - {"namespace", "defaults", "process"}
    if unknown:
        raise LayoutError(f"unknown top-level field(s) {', '.join(sorted(unknown))}; expected namespace, "
                          "[defaults], [[process]]")
    namespace = _str("layout", "namespace", data.get("namespace"), "tosm") or "tosm"
    if not all(valid_chunk(p) for p in namespace.split("/")):
        raise LayoutError(f"namespace {namespace!r} must be '/'-separated chunks of [A-Za-z0-9_.-]")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise LayoutError("[defaults] must be a table")
    bad = set(defaults) - {"mode", "listen", "connect", "config", "cfg", "restart"}
    if bad:
        raise LayoutError(f"[defaults]: unknown field(s) {', '.join(sorted(bad))}")
    raw = data.get("process", [])
    if not isinstance(raw, list) or not raw:
        raise LayoutError("a layout needs at least one [[process]]")
    procs = tuple(_process(i, r, defaults, namespace) for i, r in enumerate(raw))
    names = [p.name for p in procs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise LayoutError(f"process names must be unique; repeated: {', '.join(dup)} (give replicas a name)")
    return Layout(namespace=namespace, processes=procs)


def load_layout(path: Path) -> Layout:
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LayoutError(f"layout file {path} does not exist", ErrorCode.NOT_FOUND) from None
    except tomllib.TOMLDecodeError as exc:
        raise LayoutError(f"layout file {path} is not valid TOML: {exc}") from None
    return parse_layout(data)
