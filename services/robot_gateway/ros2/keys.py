"""rmw_zenoh's names on the Zenoh bus, per its docs/design.md (pure: strings and bytes).

* topics and services: `<domain>/<fully qualified name without the leading '/'>/<dds type>/<hash>`,
  the type as DDS names it (`geometry_msgs::msg::dds_::PoseStamped_`; a service is named by its
  response type without `Response_`: `nav2_msgs::action::dds_::NavigateToPose_SendGoal_`);
* an action `<name>` is three services `<name>/_action/{send_goal,cancel_goal,get_result}` and two
  topics `<name>/_action/{feedback,status}`;
* liveliness tokens (what `ros2 node list` / `ros2 topic list` read):
  `@ros2_lv/<domain>/<session id>/<node id>/<entity id>/<NN|MP|MS|SS|SC>/<enclave>/<namespace>/<node>`
  and, for all but nodes, `/<qualified name>/<dds type>/<hash>/<qos>`, with every `/` in a name as `%`;
* a 33-byte attachment on every sample, request and reply: int64 sequence number, int64 source
  timestamp (ns), the GID's length (16, one LEB128 byte) and the 16-byte GID.

zenoh-bridge-ros2dds (a DDS robot behind the bridge) uses the bare name, prefixed by the bridge's
`namespace` setting if it has one, with no type, hash or attachment.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import struct

from .cdr import type_hash
from .config import Convention, Ros2Config, Ros2Error

__all__ = ["dds_type_name", "fqn", "topic_key", "action_name", "Qos", "Entity", "liveliness_token", "node_token",
           "attachment", "parse_attachment", "gid_for", "type_of_key", "ADMIN_SPACE"]

ADMIN_SPACE = "@ros2_lv"


def dds_type_name(typename: str) -> str:
    """`geometry_msgs/msg/PoseStamped` -> `geometry_msgs::msg::dds_::PoseStamped_` (srv and action alike)."""
    parts = typename.split("/")
    if len(parts) != 3 or not all(parts):
        raise Ros2Error(f"not a ROS 2 type name (pkg/msg/Type): {typename!r}")
    pkg, kind, name = parts
    return f"{pkg}::{kind}::dds_::{name}_"


def fqn(name: str, namespace: str) -> str:
    """The fully qualified name, with its leading '/': absolute names ignore the namespace."""
    if name.startswith("/"):
        return "/" + name.strip("/")
    return "/" + "/".join(x for x in (namespace.strip("/"), name.strip("/")) if x)


def topic_key(name: str, typename: str, cfg: Ros2Config) -> str:
    """The key a topic's samples (or a service's queries) travel on under the configured convention."""
    full = fqn(name, cfg.namespace)[1:]
    if cfg.convention is Convention.BRIDGE:
        return "/".join(x for x in (cfg.bridge_namespace.strip("/"), full) if x)
    return f"{cfg.domain}/{full}/{dds_type_name(typename)}/{type_hash(typename, cfg.distro)}"


def action_name(action: str, part: str) -> str:
    return f"{action.rstrip('/')}/_action/{part}"


def type_of_key(key: str) -> str | None:
    """`0/amcl_pose/geometry_msgs::msg::dds_::PoseWithCovarianceStamped_/RIHS01_...` -> the ROS type."""
    for chunk in key.split("/"):
        if "::dds_::" in chunk:
            pkg, kind, _dds, name = chunk.split("::")
            return f"{pkg}/{kind}/{name.rstrip('_')}"
    return None


class Kind(enum.StrEnum):
    NODE = "NN"
    PUBLISHER = "MP"
    SUBSCRIPTION = "MS"
    SERVICE = "SS"
    CLIENT = "SC"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Qos:
    """The QoS as rmw_zenoh's qos_to_keyexpr writes it: a setting equal to rmw_zenoh's default
    (reliable, volatile, keep last) is left empty; the depth is written."""

    depth: int = 10
    transient_local: bool = False
    best_effort: bool = False

    def keyexpr(self) -> str:
        rel = "2" if self.best_effort else ""  # RMW_QOS_POLICY_RELIABILITY_BEST_EFFORT
        dur = "1" if self.transient_local else ""  # RMW_QOS_POLICY_DURABILITY_TRANSIENT_LOCAL
        return f"{rel}:{dur}:,{self.depth}:,:,:,,"


def _mangle(name: str) -> str:
    return name.replace("/", "%") or "%"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Entity:
    kind: Kind
    name: str  # the topic or service name as given (relative to the namespace, or absolute)
    typename: str
    qos: Qos = Qos()


def node_token(cfg: Ros2Config, session_id: str, node_id: int) -> str:
    ns = _mangle(cfg.namespace.rstrip("/"))
    return f"{ADMIN_SPACE}/{cfg.domain}/{session_id}/{node_id}/{node_id}/{Kind.NODE}/%/{ns}/{cfg.node}"


def liveliness_token(cfg: Ros2Config, session_id: str, node_id: int, entity_id: int, e: Entity) -> str:
    ns = _mangle(cfg.namespace.rstrip("/"))
    return (f"{ADMIN_SPACE}/{cfg.domain}/{session_id}/{node_id}/{entity_id}/{e.kind}/%/{ns}/{cfg.node}/"
            f"{_mangle(fqn(e.name, cfg.namespace))}/{dds_type_name(e.typename)}/{type_hash(e.typename, cfg.distro)}/"
            f"{e.qos.keyexpr()}")


def gid_for(name: str) -> bytes:
    """A stable 16-byte GID. rmw_zenoh derives its own from a hash of the entity's liveliness key;
    peers only compare GIDs (a reply carries the client's back), so any stable 16 bytes serve."""
    return hashlib.blake2b(name.encode(), digest_size=16).digest()


def attachment(sequence: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    if len(gid) != 16:
        raise Ros2Error(f"a GID has 16 bytes, not {len(gid)}")
    return struct.pack("<qqB", sequence, source_timestamp_ns, 16) + gid


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    if len(data) != 33 or data[16] != 16:
        raise Ros2Error(f"not an rmw_zenoh attachment ({len(data)} bytes)")
    seq, ts = struct.unpack_from("<qq", data)
    return seq, ts, bytes(data[17:])
