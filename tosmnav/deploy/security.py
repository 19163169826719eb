"""Secure Zenoh configurations of a site: TLS on every link, clients authenticated by certificate
(mTLS) or by user/password, and an access-control list on the router. Pure: returns dicts that
`render()` turns into JSON5 files (what `tosmnav deploy-configs` writes into deploy/zenoh/secure/).

Who may do what (enforced by the router, default deny):
* writers of the map — `perception`, `gateway`, `admin` — query `<ns>/knowledge/update`; only
  `admin` may also query `<ns>/knowledge/sparql-update` (SPARQL text never passes the read key);
* any authenticated client queries `<ns>/knowledge/sparql`, `<ns>/planner/plan` (and the robot's
  replica, `<ns>/planner/plan/<robot>`) and `<ns>/fleet/tasks`, follows `<ns>/fleet/events/**` and sees who is alive (`<ns>/alive/**`, for
  `tosmnav status`);
* `operator` (and `admin`) may also submit, cancel and allocate fleet tasks (`<ns>/fleet/submit`,
  `<ns>/fleet/cancel`, `<ns>/fleet/allocate`);
* the dispatcher serves `<ns>/fleet/**`, asks the planner, the knowledge service and the gateways'
  task keys, and follows the gateways' events, states and liveliness;
* a knowledge read replica (`knowledge-replica`) serves `<ns>/knowledge/replica/<instance>/...`, asks the
  primary's `snapshot` (what it loads and catches up from), `sparql`, `ondemand/<robot>` and `info`
  (its forwards) and follows
  `<ns>/knowledge/events`; it may not write the map, announce a revision or serve the primary's keys;
  every authenticated client may read a replica as it reads the primary's `sparql`;
* the services get exactly the keys they serve, publish and subscribe; planner replicas declare
  `<ns>/planner/plan/<robot>` for the robots they own, forward the shared key there and follow each
  other's tokens on `<ns>/planner/replica/**`;
* another site's router (CN `router`) is trusted: it enforces its own clients' ACL;
* nothing else gets in: a session without a certificate or password is refused at the handshake.

Services must be Zenoh *clients* of the router in a secure site: peers would open direct links to
each other by gossip and bypass the router's ACL.
"""

from __future__ import annotations

import dataclasses
import enum
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .certs import IDENTITIES, ROUTER_NAME

__all__ = ["Auth", "CertPaths", "acl", "router_config", "client_config", "render", "WRITERS", "READ_KEYS",
           "READ_TOPICS", "OPERATE_KEYS"]


class Auth(enum.StrEnum):
    MTLS = "mtls"  # a client certificate signed by the site CA; the ACL subject is its CN
    USRPWD = "usrpwd"  # TLS (server certificate only) plus user/password; the subject is the user


WRITERS: tuple[str, ...] = ("perception", "gateway", "admin")
#: `planner/plan/*` is the same plan asked of the robot's planner replica (routing by robot)
#: `knowledge/replica/*/...` are the same reads asked of a knowledge read replica (the map is readable
#: by SPARQL anyway, so a replica's on-demand databases tell a reader nothing new)
READ_KEYS: tuple[str, ...] = ("knowledge/sparql", "knowledge/revision", "knowledge/replica/*/sparql", "knowledge/replica/*/ondemand/*",
                              "knowledge/replica/*/status", "planner/plan", "planner/plan/*", "fleet/tasks")
READ_TOPICS: tuple[str, ...] = ("fleet/events/**", "knowledge/replica/*/events")
#: what an operator may ask besides reading: the fleet's writes
OPERATE_KEYS: tuple[str, ...] = ("fleet/submit", "fleet/cancel", "fleet/allocate")


@dataclasses.dataclass(frozen=True, kw_only=True)
class CertPaths:
    """Where a machine keeps the site's certificates (the layout `tosmnav certs` writes)."""

    directory: Path

    def _p(self, name: str) -> str:
        return str(self.directory / name)

    @property
    def ca(self) -> str:
        return self._p("ca.pem")

    def cert(self, name: str) -> str:
        return self._p(f"{name}.pem")

    def key(self, name: str) -> str:
        return self._p(f"{name}.key")

    @property
    def credentials(self) -> str:
        return self._p("credentials.txt")


# ------------------------------------------------------------------------------------ ACL rules
_LIVE_READ = ["declare_liveliness_subscriber", "liveliness_query"]


def _rule(rid: str, flows: Sequence[str], messages: Sequence[str], keys: Sequence[str]) -> dict[str, Any]:
    return {"id": rid, "permission": "allow", "flows": list(flows), "messages": list(messages),
            "key_exprs": sorted(set(keys))}


def _grants(who: str, ns: str, *, serve: Sequence[str] = (), ask: Sequence[str] = (), publish: Sequence[str] = (),
            subscribe: Sequence[str] = (), alive: str | None = None) -> list[dict[str, Any]]:
    """The rules that let `who` serve queryables, ask them, publish and subscribe, seen from the router."""
    k = [f"{ns}/{x}" for x in serve]
    a = [f"{ns}/{x}" for x in ask]
    p = [f"{ns}/{x}" for x in publish]
    s = [f"{ns}/{x}" for x in subscribe]
    out: list[dict[str, Any]] = []
    if k:
        out += [_rule(f"{who}_serve_in", ["ingress"], ["declare_queryable", "reply"], k),
                _rule(f"{who}_serve_out", ["egress"], ["query"], k)]
    if a:
        out += [_rule(f"{who}_ask_in", ["ingress"], ["query"], a),
                _rule(f"{who}_ask_out", ["egress"], ["reply"], a)]
    if p:
        out.append(_rule(f"{who}_publish", ["ingress"], ["put", "delete"], p))
    if s:
        out += [_rule(f"{who}_subscribe_in", ["ingress"], ["declare_subscriber"], s),
                _rule(f"{who}_subscribe_out", ["egress"], ["put", "delete"], s)]
    if alive is not None:
        out.append(_rule(f"{who}_alive", ["ingress"], ["liveliness_token"], [f"{ns}/alive/{alive}/**"]))
    return out


def _replicas(ns: str) -> list[dict[str, Any]]:
    """Planner replicas: each declares its token under `planner/replica/` and follows the others'
    (ownership of the robots is hashed over the live ones)."""
    k = [f"{ns}/planner/replica/**"]
    return [_rule("planner_replica_token", ["ingress"], ["liveliness_token"], k),
            _rule("planner_replica_in", ["ingress"], _LIVE_READ, k),
            _rule("planner_replica_out", ["egress"], ["liveliness_token", "reply"], k)]


def _service_rules(ns: str) -> dict[str, list[dict[str, Any]]]:
    tap = "_tap/**"
    return {
        "knowledge": _grants("knowledge", ns, serve=["knowledge/**", "info/knowledge/**"],
                             publish=["knowledge/events", tap], alive="knowledge"),
        # a read replica serves reads on its own keys and follows the primary (snapshot, deltas, the
        # forward of a read it has not caught up with); it may neither write the map (`knowledge/update`,
        # `knowledge/sparql-update`), nor announce a revision (`knowledge/events`), nor serve the primary's keys
        "knowledge-replica": _grants("knowledge_replica", ns,
                                     serve=["knowledge/replica/*/sparql", "knowledge/replica/*/ondemand/*",
                                            "knowledge/replica/*/update", "knowledge/replica/*/sparql-update",
                                            "knowledge/replica/*/status", "info/knowledge-replica/**"],
                                     ask=["knowledge/sparql", "knowledge/snapshot", "knowledge/ondemand/*",
                                          "info/knowledge/**"],
                                     publish=["knowledge/replica/*/events", tap], subscribe=["knowledge/events"],
                                     alive="knowledge-replica"),
        "planner": [*_grants("planner", ns, serve=["planner/plan", "planner/plan/*", "info/planner/**"],
                             ask=["knowledge/ondemand/**", "knowledge/revision", "planner/plan/*"], publish=["planner/intent/**", tap],
                             subscribe=["knowledge/events"], alive="planner"),
                    *_replicas(ns)],
        "perception": _grants("perception", ns, serve=["perception/**", "info/perception/**"],
                              ask=["knowledge/update", "knowledge/ondemand/**", "knowledge/revision"],
                              publish=["perception/**", tap], subscribe=["sensors/**", "robot/**", "knowledge/events"],
                              alive="perception"),
        "gateway": _grants("gateway", ns, serve=["robot/**", "world/**", "info/gateway/**"],
                           ask=["knowledge/update", "knowledge/ondemand/**", "knowledge/revision", "planner/plan", "planner/plan/*",
                                "knowledge/sparql"],
                           publish=["robot/**", "world/**", "sensors/**", tap],
                           subscribe=["planner/intent/**", "knowledge/events", "perception/**", "world/**"],
                           alive="gateway"),
        "dispatcher": _grants("dispatcher", ns, serve=["fleet/**", "info/dispatcher/**"],
                              ask=["planner/plan", "planner/plan/*", "knowledge/sparql", "knowledge/ondemand/**", "knowledge/revision", "robot/*/task",
                                   "robot/*/cancel", "info/gateway/**"],
                              publish=["fleet/events/**", tap],
                              subscribe=["knowledge/events", "robot/*/events", "robot/*/state"], alive="dispatcher"),
        "operator": _grants("operator", ns, ask=list(OPERATE_KEYS)),
        "admin": [_rule("admin_all", ["ingress", "egress"],
                        ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                         "liveliness_token", *_LIVE_READ], [f"{ns}/**"])],
    }


def acl(namespace: str, auth: Auth, identities: Sequence[str] = IDENTITIES) -> dict[str, Any]:
    """The router's `access_control` section for a site under `namespace`."""
    ns = namespace
    per = _service_rules(ns)
    read = _grants("reader", ns, ask=list(READ_KEYS), subscribe=list(READ_TOPICS))
    read += [_rule("reader_alive_in", ["ingress"], _LIVE_READ, [f"{ns}/alive/**"]),
             _rule("reader_alive_out", ["egress"], ["liveliness_token", "reply"], [f"{ns}/alive/**"])]
    field = "cert_common_names" if auth is Auth.MTLS else "usernames"
    subjects = [{"id": n, field: [n]} for n in identities]
    if auth is Auth.MTLS:
        subjects.append({"id": ROUTER_NAME, field: [ROUTER_NAME]})
    trusted = [_rule("router_trusted", ["ingress", "egress"],
                     ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                      "liveliness_token", *_LIVE_READ], [f"{ns}/**"])] if auth is Auth.MTLS else []
    rules = [*read, *trusted]
    policies: list[dict[str, Any]] = [{"id": "authenticated_read", "rules": [r["id"] for r in read],
                                       "subjects": [s["id"] for s in subjects]}]
    for name in identities:
        mine = per.get(name, [])
        if mine:
            rules += mine
            policies.append({"id": f"{name}_policy", "rules": [r["id"] for r in mine], "subjects": [name]})
    if trusted:
        policies.append({"id": "router_policy", "rules": ["router_trusted"], "subjects": [ROUTER_NAME]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


# ------------------------------------------------------------------------------------ configs
def router_config(certs: CertPaths, *, listen: Sequence[str], auth: Auth, namespace: str = "tosm",
                  connect: Sequence[str] = (), identities: Sequence[str] = IDENTITIES) -> dict[str, Any]:
    """A site router: TLS listener(s), client authentication, ACL; `connect` reaches other sites' routers."""
    tls: dict[str, Any] = {"listen_certificate": certs.cert(ROUTER_NAME), "listen_private_key": certs.key(ROUTER_NAME),
                           "root_ca_certificate": certs.ca}
    conf: dict[str, Any] = {
        "mode": "router",
        "listen": {"endpoints": list(listen)},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": True}},
        "timestamping": {"enabled": True},
        "transport": {"link": {"tls": tls}},
        "access_control": acl(namespace, auth, identities),
    }
    if auth is Auth.MTLS:
        tls.update(enable_mtls=True, connect_certificate=certs.cert(ROUTER_NAME),
                   connect_private_key=certs.key(ROUTER_NAME))
    else:
        conf["transport"]["auth"] = {"usrpwd": {"dictionary_file": certs.credentials}}
    if connect:
        conf["connect"] = {"endpoints": list(connect), "timeout_ms": -1, "exit_on_failure": False}
    return conf


def client_config(certs: CertPaths, identity: str, *, connect: Sequence[str], auth: Auth,
                  password: str | None = None) -> dict[str, Any]:
    """A service, robot or user's client of the site router, authenticated as `identity`.

    With `Auth.USRPWD` the password goes into the file (keep it mode 0600) unless it is None, in
    which case the caller inserts `transport/auth/usrpwd/password` itself."""
    tls: dict[str, Any] = {"root_ca_certificate": certs.ca}
    conf: dict[str, Any] = {
        "mode": "client",
        "connect": {"endpoints": list(connect), "timeout_ms": -1, "exit_on_failure": False},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": tls}},
    }
    if auth is Auth.MTLS:
        tls.update(enable_mtls=True, connect_certificate=certs.cert(identity), connect_private_key=certs.key(identity))
    else:
        usr: dict[str, Any] = {"user": identity}
        if password is not None:
            usr["password"] = password
        conf["transport"]["auth"] = {"usrpwd": usr}
    return conf


def render(conf: dict[str, Any], comment: str = "") -> str:
    """JSON5 text (JSON is JSON5) with a leading comment."""
    head = "".join(f"// {line}\n" for line in comment.splitlines()) if comment else ""
    return head + json.dumps(conf, indent=2) + "\n"
