"""The one Zenoh config builder of tosmnav.

Layers, later wins: built-in defaults -> a config file (JSON5, e.g. from deploy/) -> flags (mode,
listen, connect) -> `--cfg KEY:VALUE` overrides (VALUE is JSON5). Multicast scouting is off unless a
layer turns it on: tests, CI and loopback sites never put traffic on the host's network.

Safe by default: a peer or router that no layer tells where to listen listens on loopback only
(`tcp/127.0.0.1:0`; zenoh's own default is every interface), so nothing of a site is reachable from
another host unless `--listen`, a config file or `--cfg listen/...` opens it (deploy/README.md).
"""

from __future__ import annotations

import collections
import dataclasses
import json
import re
import threading
from pathlib import Path
from typing import Any

__all__ = ["ZenohSettings", "ConfigError", "parse_override", "build_config", "free_port", "free_endpoint",
           "LOOPBACK_LISTEN"]

LOOPBACK_LISTEN = "tcp/127.0.0.1:0"  # where a peer or router listens when nothing says where


class ConfigError(ValueError):
    """A configuration a person must fix; the message says what and where."""


MODES = ("peer", "client", "router")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ZenohSettings:
    mode: str = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config_file: Path | None = None
    overrides: tuple[tuple[str, str], ...] = ()  # (key path, JSON5 value)
    multicast: bool = False
    lease_ms: int | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"zenoh mode {self.mode!r} is not one of {', '.join(MODES)}")
        for ep in (*self.listen, *self.connect):
            if "/" not in ep:
                raise ConfigError(f"endpoint {ep!r} must look like tcp/127.0.0.1:7447")

    def with_(self, **changes: Any) -> ZenohSettings:
        return dataclasses.replace(self, **changes)

    def entries(self) -> list[tuple[str, str]]:
        """The (key path, JSON5 value) pairs this layer inserts, in order."""
        out: list[tuple[str, str]] = [("mode", json.dumps(self.mode))]
        out.append(("scouting/multicast/enabled", json.dumps(self.multicast)))
        if self.listen:
            out.append(("listen/endpoints", json.dumps(list(self.listen))))
        if self.connect:
            out.append(("connect/endpoints", json.dumps(list(self.connect))))
        if self.lease_ms is not None:
            out.append(("transport/link/tx/lease", json.dumps(self.lease_ms)))
        out.extend(self.overrides)
        return out


def parse_override(text: str) -> tuple[str, str]:
    """`KEY:VALUE` (as zenoh's own examples take it) -> (key, JSON5 value)."""
    key, sep, value = text.partition(":")
    if not sep or not key or not value:
        raise ConfigError(f"--cfg {text!r}: expected KEY:VALUE, e.g. transport/link/tx/lease:2000")
    return key.strip(), value.strip()


def _reason(zenoh_error: str) -> str:
    """The sentence of a zenoh config error, without its parser's drawing and Rust location."""
    said = re.search(r"= (expected[^\\\"]+)", zenoh_error) or re.search(r'msg: "([^"\\]+)"', zenoh_error)
    return f"not JSON5 ({said.group(1).strip()})" if said else zenoh_error.split(" at /")[0]


def build_config(settings: ZenohSettings) -> Any:
    """A `zenoh.Config` for these settings (the only place that turns settings into zenoh's type)."""
    import zenoh

    if settings.config_file is not None:
        path = Path(settings.config_file)
        if not path.is_file():
            raise ConfigError(f"zenoh config file {path} does not exist")
        try:
            conf = zenoh.Config.from_file(str(path))
        except zenoh.ZError as exc:
            raise ConfigError(f"zenoh config file {path}: {exc}") from None
        # A file that says nothing about multicast keeps ours off.
        file_text = path.read_text()
        entries = settings.entries()
        if "multicast" in file_text:
            entries = [e for e in entries if e[0] != "scouting/multicast/enabled"]
        if '"mode"' in file_text or "mode:" in file_text:
            entries = [e for e in entries if e[0] != "mode" or settings.mode != "peer"]
    else:
        conf = zenoh.Config()
        entries = settings.entries()
        file_text = ""
    told = bool(settings.listen) or "listen" in file_text or any(k.startswith("listen") for k, _ in settings.overrides)
    if settings.mode != "client" and not told:
        entries = [("listen/endpoints", json.dumps([LOOPBACK_LISTEN])), *entries]
    for key, value in entries:
        try:
            conf.insert_json5(key, value)
        except zenoh.ZError as exc:
            raise ConfigError(f"zenoh config {key}={value}: {_reason(str(exc))}") from None
    return conf


_HANDED: collections.deque[int] = collections.deque(maxlen=256)  # the ports free_port gave out last
_HANDED_LOCK = threading.Lock()


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nothing listens on now (the OS picks it), for a loopback site, a test or a benchmark.
    Not one of the last 256 it gave out: the OS may offer a port again until whoever got it binds it,
    and a site whose router and console were given the same port would fail to start."""
    import socket

    with _HANDED_LOCK:
        for _ in range(64):
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
                s.bind((host, 0))
                port = int(s.getsockname()[1])
            if port not in _HANDED:
                _HANDED.append(port)
                return port
    raise OSError(f"no free TCP port on {host} that was not just given out (64 tries)")


def free_endpoint(host: str = "127.0.0.1") -> str:
    """`tcp/<host>:<free port>`: a Zenoh endpoint to listen on."""
    return f"tcp/{host}:{free_port(host)}"
