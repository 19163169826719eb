"""Typed settings of the ROS 2 driver, and the config file that gives them per robot (docs/ros2.md).

A file (TOML, or JSON with the same structure) has a `[defaults]` table for every robot, a
`[robots.<name>]` table per robot that overrides it, and an `[rmf]` table for the site's Open-RMF
door and lift topics. A robot not in the file gets the defaults with the namespace `/<robot>`.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import tomllib
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

from schemas.errors import ErrorCode, TosmError

__all__ = ["Convention", "Ros2Config", "RmfConfig", "Ros2Site", "Ros2Error", "load_site", "site_from_dict",
           "POSE_STAMPED", "POSE_COV_STAMPED", "ODOMETRY", "DISTROS"]

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POSE_COV_STAMPED = "geometry_msgs/msg/PoseWithCovarianceStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
DISTROS = ("humble", "iron", "jazzy", "kilted")


def _empty() -> Mapping[str, str]:
    return MappingProxyType({})


class Ros2Error(TosmError, ValueError):
    code = ErrorCode.BAD_REQUEST


class Convention(enum.StrEnum):
    RMW_ZENOH = "rmw_zenoh"
    BRIDGE = "zenoh-bridge-ros2dds"


@dataclasses.dataclass(frozen=True, kw_only=True)
class RmfConfig:
    """Open-RMF door and lift topics (absolute: one door/lift supervisor per site) and name maps.

    `doors`/`lifts` map our place names to RMF's (default: the same name); `floors` maps our floor
    numbers to RMF level names (default `L<n>`)."""

    enabled: bool = True
    door_requests: str = "/adapter_door_requests"
    door_states: str = "/door_states"
    lift_requests: str = "/adapter_lift_requests"
    lift_states: str = "/lift_states"
    timeout: float = 60.0  # seconds to wait for a door to open or a lift to arrive
    doors: Mapping[str, str] = dataclasses.field(default_factory=_empty)
    lifts: Mapping[str, str] = dataclasses.field(default_factory=_empty)
    floors: Mapping[str, str] = dataclasses.field(default_factory=_empty)

    def __post_init__(self) -> None:
        if self.timeout <= 0:
            raise Ros2Error(f"rmf.timeout must be positive, not {self.timeout}")

    def door(self, name: str) -> str:
        return self.doors.get(name, name)

    def lift(self, name: str) -> str:
        return self.lifts.get(name, name)

    def level(self, floor: int | str | None) -> str:
        key = str(floor)
        return self.floors.get(key, f"L{key}")

    def floor_of(self, level: str) -> str:
        """Our floor number for an RMF level name ("" if unknown)."""
        back = {v: k for k, v in self.floors.items()}
        if level in back:
            return back[level]
        return level[1:] if level[:1] == "L" and level[1:].lstrip("-").isdigit() else ""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Ros2Config:
    convention: Convention = Convention.RMW_ZENOH
    domain: int = 0  # ROS_DOMAIN_ID (rmw_zenoh only)
    namespace: str = ""  # the robot's ROS namespace, e.g. "/robot1"
    bridge_namespace: str = ""  # zenoh-bridge-ros2dds `namespace` option
    distro: str = "jazzy"
    node: str = "tosmnav_gateway"  # the node name our entities show under in `ros2 node list`
    action: str = "navigate_to_pose"  # Nav2's NavigateToPose action server
    pose_topic: str = "amcl_pose"
    pose_type: str = POSE_COV_STAMPED  # or ODOMETRY with pose_topic "odom"
    frame_id: str = "map"
    floor_frames: Mapping[str, str] = dataclasses.field(default_factory=_empty)  # floor number -> frame id (a map per floor)
    pose_wait: float = 30.0  # seconds between "still no pose" messages; the wait itself has no end
    rmf: RmfConfig = dataclasses.field(default_factory=RmfConfig)

    def __post_init__(self) -> None:
        if self.distro not in DISTROS:
            raise Ros2Error(f"ROS 2 distro {self.distro!r} is not supported; use one of {', '.join(DISTROS)}")
        if self.pose_type not in (POSE_COV_STAMPED, ODOMETRY, POSE_STAMPED):
            raise Ros2Error(f"pose type {self.pose_type!r}: use {POSE_COV_STAMPED}, {ODOMETRY} or {POSE_STAMPED}")
        if not 0 <= self.domain <= 232:
            raise Ros2Error(f"ROS_DOMAIN_ID {self.domain} is outside 0..232")
        if self.namespace and not self.namespace.startswith("/"):
            raise Ros2Error(f"a ROS namespace starts with '/': {self.namespace!r}")
        if not self.node or "/" in self.node:
            raise Ros2Error(f"a node name has no '/' and is not empty: {self.node!r}")

    def frame(self, floor: int | None) -> str:
        return self.floor_frames.get(str(floor), self.frame_id) if floor is not None else self.frame_id


@dataclasses.dataclass(frozen=True, kw_only=True)
class Ros2Site:
    defaults: Ros2Config = dataclasses.field(default_factory=Ros2Config)
    robots: Mapping[str, Ros2Config] = dataclasses.field(default_factory=lambda: MappingProxyType({}))

    def for_robot(self, robot: str) -> Ros2Config:
        return self.robots.get(robot) or dataclasses.replace(self.defaults, namespace=f"/{robot}")


_ROBOT_KEYS = {f.name for f in dataclasses.fields(Ros2Config)} - {"rmf"}
_RMF_KEYS = {f.name for f in dataclasses.fields(RmfConfig)}


def _strmap(where: str, v: Any) -> Mapping[str, str]:
    if not isinstance(v, dict):
        raise Ros2Error(f"{where}: a table of names, not {type(v).__name__}")
    return MappingProxyType({str(k): str(x) for k, x in v.items()})


def _robot(where: str, table: Any, base: Ros2Config, rmf: RmfConfig) -> Ros2Config:
    if not isinstance(table, dict):
        raise Ros2Error(f"{where}: a table, not {type(table).__name__}")
    bad = sorted(set(table) - _ROBOT_KEYS)
    if bad:
        raise Ros2Error(f"{where}: unknown setting {', '.join(bad)}; known: {', '.join(sorted(_ROBOT_KEYS))}")
    kw: dict[str, Any] = dict(table)
    if "convention" in kw:
        try:
            kw["convention"] = Convention(kw["convention"])
        except ValueError:
            raise Ros2Error(f"{where}.convention: {kw['convention']!r}; use "
                            f"{' or '.join(c.value for c in Convention)}") from None
    if "floor_frames" in kw:
        kw["floor_frames"] = _strmap(f"{where}.floor_frames", kw["floor_frames"])
    for k, typ in (("domain", int), ("pose_wait", (int, float))):
        if k in kw and (not isinstance(kw[k], typ) or isinstance(kw[k], bool)):
            raise Ros2Error(f"{where}.{k}: a number, not {kw[k]!r}")
    try:
        return dataclasses.replace(base, rmf=rmf, **kw)
    except Ros2Error as exc:
        raise Ros2Error(f"{where}: {exc.message}") from None


def site_from_dict(data: Any, where: str = "ros2 config") -> Ros2Site:
    if not isinstance(data, dict):
        raise Ros2Error(f"{where}: the top level is a table with defaults, robots and rmf")
    bad = sorted(set(data) - {"defaults", "robots", "rmf"})
    if bad:
        raise Ros2Error(f"{where}: unknown section {', '.join(bad)}; known: defaults, robots, rmf")
    rmf_t = data.get("rmf", {})
    if not isinstance(rmf_t, dict) or set(rmf_t) - _RMF_KEYS:
        extra = sorted(set(rmf_t) - _RMF_KEYS) if isinstance(rmf_t, dict) else ["(not a table)"]
        raise Ros2Error(f"{where}: [rmf] has unknown setting {', '.join(extra)}; known: {', '.join(sorted(_RMF_KEYS))}")
    rkw: dict[str, Any] = dict(rmf_t)
    for k in ("doors", "lifts", "floors"):
        if k in rkw:
            rkw[k] = _strmap(f"{where}: rmf.{k}", rkw[k])
    rmf = RmfConfig(**rkw)
    defaults = _robot(f"{where}: defaults", data.get("defaults", {}), Ros2Config(), rmf)
    robots = data.get("robots", {})
    if not isinstance(robots, dict):
        raise Ros2Error(f"{where}: [robots] is a table of robot tables")
    out = {}
    for name, table in robots.items():
        base = dataclasses.replace(defaults, namespace=f"/{name}")
        out[str(name)] = _robot(f"{where}: robots.{name}", table, base, rmf)
    return Ros2Site(defaults=defaults, robots=MappingProxyType(out))


def load_site(path: str | Path) -> Ros2Site:
    """Read a .toml or .json ROS 2 config file; Ros2Error naming the file and the fix if it is wrong."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise Ros2Error(f"cannot read the ROS 2 config {p}: {exc.strerror}") from None
    try:
        if p.suffix == ".toml":
            data: Any = tomllib.loads(text)
        elif p.suffix == ".json":
            data = json.loads(text)
        else:
            raise Ros2Error(f"{p}: a ROS 2 config is a .toml or .json file")
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise Ros2Error(f"{p}: not valid {p.suffix[1:].upper()}: {exc}") from None
    return site_from_dict(data, str(p))
